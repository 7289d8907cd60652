//! Monodisperse against bidisperse pressure fields (thesis §4.5, issue 6):
//! the coefficient of variation of the Voronoi pressure and the shear
//! stress over interior particles, for the thesis's monodisperse system,
//! its equivalent bidisperse system (R_s = 0.973, n_1 = 0.5) and
//! "bidisperse 2" (R_s = 0.9, n_1 = 0.5), same mean radius ⟨a⟩ (MODEL.md
//! §3). Size distributions are not in the case file yet, so the radii are
//! built here and passed in with `Simulation::with_state`, from the same
//! hexagonal starting bundle (spacing the largest diameter) through the
//! normal protocol.
//!
//! `cargo run --release --example fields_dispersity [-- N H_MM SEEDS]`
//! (defaults 500 particles, h = 5 mm, 3 seeds); prints a Markdown table.

use rand::SeedableRng;
use rand::seq::SliceRandom;

use towspread::case::Case;
use towspread::fields::{self, FieldSettings};
use towspread::math::Real;
use towspread::simulation::Simulation;
use towspread::tow::hex_bundle;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(500);
    let h_mm: Real = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(5.0);
    let seeds: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let case = Case::default_case(&[
        format!("model.particles={n}"),
        format!("setup.heights_mm=[{h_mm}]"),
        "output.history=false".into(),
        "solver.force_tolerance=1e-4".into(),
    ])?;
    let mean_radius = case.spec().material.particle_radius(n);
    println!(
        "{n} particles, h = {h_mm} mm, ⟨a⟩ = {:.3} µm, FIRE, force tolerance 1e-4\n",
        mean_radius * 1e6
    );
    println!(
        "| system | seed | spread mm | cells ok | ⟨ν⟩ | ⟨P⟩ MPa | max P MPa | CV(P) | CV(P/P_cg,3a) | ⟨\\|τ_xy\\|⟩ MPa | ⟨\\|τ_xy\\|⟩/⟨P⟩ | bar check | relax s | fields s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, ratio, fraction) in [
        ("monodisperse", 1.0, 0.5),
        ("equivalent bidisperse R_s = 0.973", 0.973, 0.5),
        ("bidisperse 2, R_s = 0.9", 0.9, 0.5),
    ] {
        let runs = if ratio == 1.0 { 1 } else { seeds };
        for seed in 1..=runs {
            // a_1 = R_s a_2, n_1 a_1 + (1 − n_1) a_2 = ⟨a⟩.
            let a2 = mean_radius / (fraction * ratio + 1.0 - fraction);
            let a1 = ratio * a2;
            let n1 = (fraction * n as Real).round() as usize;
            let mut radii: Vec<Real> = (0..n).map(|k| if k < n1 { a1 } else { a2 }).collect();
            radii.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
            let pos = hex_bundle(&radii);
            let state = (
                pos.iter().map(|p| p.x).collect(),
                pos.iter().map(|p| p.y).collect(),
                radii,
            );
            let mut sim = Simulation::with_state(case.spec(), Some(state))?;
            let r = sim.run()?.remove(0);
            let f = fields::of_simulation(&sim, h_mm * 1e-3, &FieldSettings::default())?;
            let s = &f.summary;
            // Particle-scale inhomogeneity with the tow-scale profile removed:
            // the spread of P_i / P_cg(r_i), P_cg coarse-grained over 3 radii.
            let smooth = fields::of_simulation(
                &sim,
                h_mm * 1e-3,
                &FieldSettings {
                    cg_width_radii: 3.0,
                    cg_spacing_radii: 1.0,
                    ..FieldSettings::default()
                },
            )?;
            let local: Vec<Real> = f
                .particles
                .iter()
                .filter_map(|q| {
                    let p = q.stress?.pressure();
                    let pc = smooth
                        .cg
                        .stress_at(towspread::math::Vec2::new(q.x, q.y))
                        .pressure();
                    (pc > 0.0).then_some(p / pc)
                })
                .collect();
            let lm = local.iter().sum::<Real>() / local.len() as Real;
            let local_cv =
                (local.iter().map(|v| (v - lm).powi(2)).sum::<Real>() / local.len() as Real).sqrt()
                    / lm;
            let fmt = |v: Option<Real>, d: usize| v.map_or("–".into(), |v| format!("{v:.d$}"));
            let shear_ratio = s
                .shear_mean_abs_mpa
                .zip(s.pressure_mean_mpa)
                .map(|(t, p)| t / p);
            println!(
                "| {name} | {} | {:.4} | {} | {} | {} | {} | {} | {:.3} | {} | {} | {} | {:.2} | {:.3} |",
                if ratio == 1.0 {
                    "–".to_string()
                } else {
                    seed.to_string()
                },
                r.spread_mm,
                s.cells_ok,
                fmt(s.volume_fraction_mean, 4),
                fmt(s.pressure_mean_mpa, 4),
                fmt(s.pressure_max_mpa, 4),
                fmt(s.pressure_cv, 3),
                local_cv,
                fmt(s.shear_mean_abs_mpa, 4),
                fmt(shear_ratio, 4),
                fmt(s.bar_check.ratio, 3),
                r.seconds,
                s.seconds
            );
        }
    }
    Ok(())
}
