//! A height of the 3D chain model (docs/chains.md §8): the chains are
//! built along the 2D tow's particles (each particle's place over the bar
//! and its own notches), relaxed by FIRE, and their cross-section at the
//! top of the bar is put into the 2D simulation, so that the 2D result,
//! fields, pictures and ParaView files come out of it unchanged. The 2D
//! state itself is kept for the next height.

use std::time::Instant;

use crate::case::{Case, ChainBending, ChainContacts, ChainMixing, ChainStart, ChainTension};
use crate::force::tangential::CundallStrack;
use crate::geometry::BarGeometry;
use crate::math::{MM, Real};
use crate::models::chains::ChainTow;
use crate::models::chains::build::{ChainPath, Grading, TowSpec};
use crate::simulation::{HeightResult, SimState, Simulation, SimulationError, TensionKind};
use crate::solver::{Fire, Relaxer};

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
    };
    if keys.bending == ChainBending::Filaments {
        tow.bending = tow.filament_bending();
    }
    tow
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
    let geometry = BarGeometry::new(sim.spec.clamp_distance, sim.spec.bar_radius, h)?;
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
    for i in 0..n {
        let id = p.id[i] as usize;
        let top = match &bundle {
            None => [p.x[i], p.y[i]],
            Some(b) => [b[id].x, b[id].y],
        };
        paths[id] = ChainPath {
            x: top[0],
            height: top[1].max(p.radius[i]),
            left: [p.clamp_left_x[i], p.clamp_left_y[i]],
            right: [p.clamp_right_x[i], p.clamp_right_y[i]],
        };
    }
    let spec = tow_spec(case, sim, geometry);
    let mut tow = spec.build_paths(&paths, &radii);
    // Cundall–Strack on the bar and between capsules: the tangential
    // spring and dashpot from each contact's normal ones.
    let fr = &sim.spec.friction;
    let tangential = |stiffness: Real, damping: Real, mu: Real| {
        CundallStrack::from_normal(stiffness, damping, fr.stiffness_ratio, fr.damping_ratio, mu)
    };
    if fr.bar > 0.0
        && let Some(bar) = tow.law.bar.as_mut()
    {
        bar.friction = Some(tangential(bar.stiffness, bar.damping, fr.bar));
        bar.slide_speed = fr.slide_speed;
    }
    if fr.filaments > 0.0 {
        let law = &mut tow.law;
        law.contact_friction = Some(tangential(
            law.contact_stiffness,
            law.contact_damping,
            fr.filaments,
        ));
    }
    tow.scale_masses(MASS_TIME);
    tow.mass_metric_mixing = case.chains.fire_mixing == ChainMixing::Mass;
    let s = &sim.spec.solver;
    let fire = Fire::with_defaults(0.5 * MASS_TIME, 1.0, s.force_tolerance, s.max_steps, 1.0);
    let ctx = sim.relax_context(spec.reference_load());
    let outcome = Relaxer::Fire(fire)
        .relax::<_, 3>(&mut tow, &ctx)
        .map_err(|source| SimulationError::Diverged {
            stage: stage.clone(),
            source,
        })?;
    if outcome.interrupted {
        return Err(SimulationError::Interrupted {
            stage,
            iteration: outcome.iterations,
        });
    }
    // The cross-section at the top of the bar into the 2D simulation.
    let saved = sim.state();
    let section = tow.section(0.0);
    if section.len() != n {
        return Err(SimulationError::Protocol(format!(
            "{stage}: {} of {n} chains cross the top of the bar",
            section.len()
        )));
    }
    let field = sim.field(h, 0.0)?;
    {
        let p = &mut sim.particles;
        for i in 0..n {
            let d = &section[p.id[i] as usize];
            (p.x[i], p.y[i], p.vx[i], p.vy[i]) = (d.x, d.y, 0.0, 0.0);
            p.tension[i] = d.tension;
        }
    }
    let mut result = sim.measure(&field, &geometry, outcome, started);
    // The residual that stopped the chains (the 2D balance of their
    // cross-section stays in `balance`: the 2D forces at the 3D state).
    result.max_residual = result.stop_measure;
    let mut summary = tow.summary(
        case.chains.start.name(),
        geometry.bar_radius * geometry.beta.sin(),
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
