//! Shared by the integration tests: the small equilibrium case they build on.

use towspread::case::Case;

/// The default case cut down to 100 particles at h = 10 mm, no history, a
/// tight FIRE tolerance (1e-4), with further `--set` overrides.
#[allow(dead_code)]
pub fn small_case(extra: &[&str]) -> Case {
    let mut sets: Vec<String> = vec![
        "model.particles=100".into(),
        "setup.heights_mm=[10]".into(),
        "output.history=false".into(),
        "solver.force_tolerance=1e-4".into(),
        // The engine's tests pin FIRE; "auto" has tests of its own.
        "solver.method=fire".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    Case::default_case(&sets).unwrap()
}

/// Run `f` on a thread pool of its own with `threads` threads.
#[allow(dead_code)]
pub fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// A relaxation's context for the tests: the residual's reference load
/// `reference_load` (N), a domain of ±`domain` m, the guard's usual limits,
/// no history, progress or stop flag.
#[allow(dead_code)]
pub fn relax_context(reference_load: f64, domain: f64) -> towspread::solver::RelaxContext {
    towspread::solver::RelaxContext::quiet(
        reference_load,
        towspread::solver::Guard::standard(domain, 1000),
    )
}

/// The results with their wall times removed (all else must match exactly).
#[allow(dead_code)]
pub fn untimed(
    results: &[towspread::simulation::HeightResult],
) -> Vec<towspread::simulation::HeightResult> {
    results
        .iter()
        .cloned()
        .map(|mut r| {
            r.seconds = 0.0;
            if let Some(f) = &mut r.fields {
                f.seconds = 0.0;
            }
            r
        })
        .collect()
}
