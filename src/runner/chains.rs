//! A height of the 3D chain model (docs/chains.md §8): the chains are
//! built along the 2D tow's particles (each particle's place over the bar
//! and its own notches), relaxed by FIRE, and their cross-section at the
//! top of the bar (along a line of bars: at the main bar's apex,
//! docs/lines.md) is put into the 2D simulation, so that the 2D result,
//! fields, pictures and ParaView files come out of it unchanged. The 2D
//! state itself is kept for the next height.

use std::time::Instant;

use crate::case::{Case, ChainBending, ChainContacts, ChainMixing, ChainStart, ChainTension};
use crate::force::law::Cohesion;
use crate::force::tangential::CundallStrack;
use crate::geometry::BarGeometry;
use crate::geometry::line::Line;
use crate::math::{MM, Real};
use crate::models::chains::ChainTow;
use crate::models::chains::build::{ChainPath, Grading, TowSpec};
use crate::simulation::{
    HeightResult, SimState, Simulation, SimulationError, Stage, StageSpread, TensionKind,
};
use crate::solver::{Fire, RelaxOutcome, Relaxer};

/// τ of the mass scaling (docs/chains.md §2.3), s: the relaxation's time
/// unit. FIRE runs at the fixed step τ/2 (its growth off).
pub const MASS_TIME: Real = 1e-6;

/// One height of the chain model.
pub struct ChainHeight {
    /// The relaxed chains.
    pub tow: ChainTow,
    /// The height's result: the 2D measures of the cross-section at the
    /// top of the bar, with the chains' relaxation and own numbers.
    pub result: HeightResult,
    /// The 2D simulation's own state, to continue from at the next height
    /// (the simulation holds the chains' cross-section until then).
    pub tow2d: SimState,
}

/// The chain tow of `case` at `geometry` (SI units from `sim`'s spec).
pub fn tow_spec(case: &Case, sim: &Simulation, geometry: BarGeometry) -> TowSpec {
    let (spec, keys) = (&sim.spec, &case.chains);
    let r_sin_beta = geometry.bar_radius * geometry.beta.sin();
    let mut tow = TowSpec {
        geometry,
        line: Line::from_bar(&geometry),
        chains: sim.particles.len(),
        filaments: spec.material.filaments,
        filament_radius: spec.material.filament_radius,
        modulus: spec.material.modulus,
        tension: spec.weight * crate::math::G,
        hanging_length: (spec.tension == TensionKind::Strain).then_some(spec.extra_length),
        elastic_segments: keys.tension == ChainTension::Elastic,
        spacing: keys.spacing,
        bending: 0.0,
        cross_section: spec.material.cross_section,
        max_overlap: spec.solver.numerics.max_overlap,
        grading: Grading {
            fine: keys.fine_segment_mm * MM,
            coarse: keys.coarse_segment_mm * MM,
            growth: keys.growth,
            margin: keys.fine_margin_mm * MM,
        },
        quadrature: keys.quadrature,
        contact_zone: match keys.contacts {
            ChainContacts::Wrap => Some(r_sin_beta + keys.contact_margin_mm * MM),
            ChainContacts::Everywhere => None,
        },
        twist: case.twist_rate_per_m(),
    };
    if keys.bending == ChainBending::Filaments {
        tow.bending = tow.filament_bending();
    }
    tow
}

/// The bar of `line` that the tow wraps most (the first of equals),
/// with the thin tow's wraps round every bar, and that bar as the
/// thesis's rig of its radius and wrap 2β with the notches `clamp_distance`
/// off (h = (z_c − R sin β) tan β): the geometry of the 2D measures.
pub fn main_bar(
    line: &Line,
    clamp_distance: Real,
) -> Result<(usize, Vec<Real>, BarGeometry), SimulationError> {
    let wraps = line.bare().wraps();
    let main = (0..wraps.len())
        .rev()
        .max_by(|&a, &b| wraps[a].total_cmp(&wraps[b]))
        .expect("a line has a bar");
    let (r, beta) = (line.bars[main].radius, 0.5 * wraps[main]);
    let h = (clamp_distance - r * beta.sin()) * beta.tan();
    Ok((main, wraps, BarGeometry::new(clamp_distance, r, h)?))
}

/// The chains' stages of a height whose protocol stages are `stages`
/// (docs/chains.md §8): their labels (after `name`) and the speed at
/// which the tow slides over the bar towards +z in each, m/s. A height
/// of one stage slides at its own speed (the sliding bar); with tension
/// cycles the bar is still in the relaxation and the releases, and a
/// pull slides the tow towards the heavier side at the protocol's speed.
pub fn chain_stages(name: &str, stages: &[Stage]) -> Vec<(String, Real)> {
    if let [only] = stages {
        return vec![(name.to_string(), only.slide_speed)];
    }
    stages
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let label = match s.label.split_once(", ") {
                Some((_, cycle)) if k > 0 => format!("{name}, {cycle}"),
                _ => name.to_string(),
            };
            let [left, right] = s.weights;
            let speed = if right > left {
                s.slide_speed
            } else if left > right {
                -s.slide_speed
            } else {
                0.0
            };
            (label, speed)
        })
        .collect()
}

/// Run height `k` of `case` with the chain model: the 2D relaxation first
/// (with `chains.start = "tow2d"`), then the chains from its cross-section
/// (or from the round bundle), relaxed by FIRE to `solver.force_tolerance`
/// of the bar's push on a fine segment.
pub fn run_height(
    case: &Case,
    sim: &mut Simulation,
    k: usize,
) -> Result<ChainHeight, SimulationError> {
    let h = sim.spec.heights[k];
    let stage = format!("chains at h = {} mm", h / MM);
    let tow2d = match case.chains.start {
        ChainStart::Tow2d => Some(sim.run_height(k)?),
        ChainStart::Bundle => None,
    };
    let started = Instant::now();
    // The thesis's one bar, or a line of them measured at its main bar.
    let line = case.line(h / MM);
    let (main, wraps, geometry) = match &line {
        None => {
            let g = BarGeometry::new(sim.spec.clamp_distance, sim.spec.bar_radius, h)?;
            (0, vec![2.0 * g.beta], g)
        }
        Some(l) => main_bar(l, sim.spec.clamp_distance)?,
    };
    // The paths by particle id: over the bar where the 2D state (or the
    // bundle) has it, held in the notches at its clamp offsets.
    let p = &sim.particles;
    let n = p.len();
    let mut radii = vec![0.0; n];
    let mut paths = vec![
        ChainPath {
            x: 0.0,
            height: 0.0,
            left: [0.0; 2],
            right: [0.0; 2],
        };
        n
    ];
    for i in 0..n {
        radii[p.id[i] as usize] = p.radius[i];
    }
    let bundle = (case.chains.start == ChainStart::Bundle).then(|| crate::tow::hex_bundle(&radii));
    // A twisted tow's notches hold the bundle as it is; the helices turn
    // it (`TowSpec::twist`) instead of the 2D clamp rotation.
    let sites = bundle
        .as_deref()
        .filter(|_| case.twist_rate_per_m() != 0.0)
        .map(crate::force::tension::bundle_offsets);
    for i in 0..n {
        let id = p.id[i] as usize;
        let top = match &bundle {
            None => [p.x[i], p.y[i]],
            Some(b) => [b[id].x, b[id].y],
        };
        let (left, right) = if let Some(sites) = &sites {
            let site = [sites[id].x, sites[id].y];
            (site, site)
        } else {
            (
                [p.clamp_left_x[i], p.clamp_left_y[i]],
                [p.clamp_right_x[i], p.clamp_right_y[i]],
            )
        };
        paths[id] = ChainPath {
            x: top[0],
            height: top[1].max(p.radius[i]),
            left,
            right,
        };
    }
    let mut spec = tow_spec(case, sim, geometry);
    if let Some(l) = line {
        spec.line = l;
    }
    let mut tow = spec.build_paths(&paths, &radii);
    tow.watch_z = tow.law.bars[main].axis[1];
    // Cundall–Strack on the bar and between capsules: the tangential
    // spring and dashpot from each contact's normal ones.
    let fr = &sim.spec.friction;
    let tangential = |stiffness: Real, damping: Real, mu: Real| {
        CundallStrack::from_normal(stiffness, damping, fr.stiffness_ratio, fr.damping_ratio, mu)
    };
    for (bar, mu) in tow.law.bars.iter_mut().zip(case.bar_frictions()) {
        if mu > 0.0 {
            bar.friction = Some(tangential(bar.stiffness, bar.damping, mu));
        }
    }
    if fr.filaments > 0.0 {
        let law = &mut tow.law;
        law.contact_friction = Some(tangential(
            law.contact_stiffness,
            law.contact_damping,
            fr.filaments,
        ));
    }
    // The sizing's cohesion between capsules, its F_a refreshed by the
    // relaxer from zero.
    if sim.spec.cohesion > 0.0 {
        tow.law.cohesion = Some(Cohesion {
            factor: sim.spec.cohesion,
            reference_force: 0.0,
        });
    }
    tow.scale_masses(MASS_TIME);
    tow.mass_metric_mixing = case.chains.fire_mixing == ChainMixing::Mass;
    let s = &sim.spec.solver;
    let fire = Fire::with_defaults(0.5 * MASS_TIME, 1.0, s.force_tolerance, s.max_steps, 1.0);
    let ctx = sim.relax_context(spec.reference_load());
    // The height's stages: one relaxation, or with tension cycles the
    // relaxation on the still bar and every pull and release after it,
    // each from the state the one before left (friction included).
    let mut done: Option<RelaxOutcome> = None;
    let mut record = Vec::new();
    for (label, slide_speed) in chain_stages(&stage, sim.protocol.height_stages(k)) {
        for bar in &mut tow.law.bars {
            bar.slide_speed = slide_speed;
        }
        let mut outcome = Relaxer::Fire(fire.clone())
            .relax::<_, 3>(&mut tow, &ctx)
            .map_err(|source| SimulationError::Diverged {
                stage: label.clone(),
                source,
            })?;
        let before = done.as_ref().map_or(0, |d| d.iterations);
        if outcome.interrupted {
            return Err(SimulationError::Interrupted {
                stage: label,
                iteration: before + outcome.iterations,
            });
        }
        record.push(StageSpread {
            label,
            spread_mm: tow.spread_at(tow.watch_z) / MM,
            iterations: outcome.iterations,
            converged: outcome.converged,
        });
        for point in &mut outcome.history {
            point.iteration += before;
        }
        done = Some(match done {
            Some(d) => d.followed_by(outcome),
            None => outcome,
        });
    }
    let mut outcome = done.expect("a height has a stage");
    // A release converges at once where a pull stopped short: the height
    // converged only if every stage did.
    outcome.converged = record.iter().all(|s| s.converged);
    // The cross-section at the top of the (main) bar into the 2D
    // simulation, in the bar's frame.
    let saved = sim.state();
    let section = tow.bar_section(main);
    if section.len() != n {
        return Err(SimulationError::Protocol(format!(
            "{stage}: {} of {n} chains cross the apex of bar {main}",
            section.len()
        )));
    }
    let field = sim.field_over(&geometry, 0.0);
    {
        let p = &mut sim.particles;
        for i in 0..n {
            let d = &section[p.id[i] as usize];
            (p.x[i], p.y[i], p.vx[i], p.vy[i]) = (d.x, d.y, 0.0, 0.0);
            p.tension[i] = d.tension;
        }
    }
    let mut result = sim.measure(&field, &geometry, outcome, started);
    result.h_mm = h / MM;
    if record.len() > 1 {
        result.stages = record;
    }
    // The residual that stopped the chains (the 2D balance of their
    // cross-section stays in `balance`: the 2D forces at the 3D state).
    result.max_residual = result.stop_measure;
    let mut summary = tow.summary(
        case.chains.start.name(),
        geometry.bar_radius * geometry.beta.sin(),
        &wraps,
    );
    if let Some(r) = &tow2d {
        summary.tow2d_spread_mm = Some(r.spread_mm);
        summary.tow2d_iterations = Some(r.iterations);
        result.seconds += r.seconds;
    }
    result.chains = Some(summary);
    Ok(ChainHeight {
        tow,
        result,
        tow2d: saved,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A height's stages as the chains run them: one relaxation slides at
    /// the protocol's speed; with cycles the relaxation and the releases
    /// are still, and each pull slides the tow towards its side.
    #[test]
    fn tension_cycles_become_pulls_of_the_tow_over_the_bar() {
        let stages = |sets: &[&str]| {
            let mut all = vec!["model.kind=chains", "model.bar_friction=0.2"];
            all.extend(sets);
            let sets: Vec<String> = all.into_iter().map(String::from).collect();
            let case = Case::default_case(&sets).unwrap();
            let protocol = crate::simulation::Protocol::settle_then_heights(&case.spec());
            chain_stages("chains at h = 10 mm", protocol.height_stages(1))
        };
        let v = 0.1;
        assert_eq!(
            stages(&["protocol.slide_speed_mm_per_s=100"]),
            [("chains at h = 10 mm".to_string(), v)]
        );
        let label = |s: &str| format!("chains at h = 10 mm{s}");
        let one_cycle = [
            (label(""), 0.0),
            (label(", cycle 1: left pulled"), -v),
            (label(", cycle 1: right pulled"), v),
            (label(", cycle 1: released"), 0.0),
        ];
        assert_eq!(
            stages(&["protocol.slide_speed_mm_per_s=100", "protocol.cycles=1"]),
            one_cycle
        );
        let right_first = stages(&[
            "protocol.slide_speed_mm_per_s=100",
            "protocol.cycles=2",
            "protocol.first=right",
        ]);
        let speeds: Vec<Real> = right_first.iter().map(|s| s.1).collect();
        assert_eq!(speeds, [0.0, v, -v, 0.0, v, -v, 0.0]);
        assert_eq!(right_first[4].0, label(", cycle 2: right pulled"));
    }
}
