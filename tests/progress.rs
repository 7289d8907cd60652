//! The solvers' progress hook: called every `every` iterations with the
//! current stopping measure, and changing nothing in the result.

use std::sync::{Arc, Mutex};

use towspread::case::Case;
use towspread::simulation::Simulation;
use towspread::solver::ProgressHook;

/// (spread mm, iterations) per stage, and the hook's (iteration, measure) calls.
type Observed = (Vec<(f64, u64)>, Vec<(u64, f64)>);

fn run(method: &str, hook_every: Option<u64>) -> Observed {
    let case = Case::default_case(&[
        "model.particles=40".into(),
        "setup.heights_mm=[5]".into(),
        format!("solver.method={method}"),
    ])
    .unwrap();
    let mut sim = Simulation::new(case.spec()).unwrap();
    let calls = Arc::new(Mutex::new(Vec::new()));
    if let Some(every) = hook_every {
        let c = calls.clone();
        sim.progress = Some(ProgressHook::new(every, move |it, m| {
            c.lock().unwrap().push((it, m))
        }));
    }
    let results = sim.run().unwrap();
    let calls = calls.lock().unwrap().clone();
    // The settling stage first, then the heights.
    let stages = std::iter::once(sim.settled.as_ref().unwrap())
        .chain(&results)
        .map(|r| (r.spread_mm, r.iterations))
        .collect();
    (stages, calls)
}

#[test]
fn progress_is_reported_and_changes_nothing() {
    for (method, what) in [("fire", "residual"), ("damped", "energy ratio")] {
        let (plain, none) = run(method, None);
        assert!(none.is_empty());
        let (hooked, calls) = run(method, Some(500));
        assert_eq!(plain, hooked, "{method}: the hook changed the result");
        // Settling plus one height: every call on a multiple of 500, in order
        // within a stage, the measure finite and positive.
        assert!(calls.len() >= 2, "{method}: {} calls", calls.len());
        for &(it, m) in &calls {
            assert_eq!(it % 500, 0, "{method}");
            assert!(m.is_finite() && m > 0.0, "{method}: {what} {m}");
        }
        // One call per 500 iterations of each stage (the converged one excepted).
        let expected: u64 = plain.iter().map(|r| r.1 / 500).sum();
        let n = calls.len() as u64;
        assert!(
            n <= expected && n + 2 >= expected,
            "{method}: {n} calls, {expected} expected"
        );
        // The iterations count on through a relaxation (FIRE's soft and
        // stiff stages are one count): they fall back once, at the height.
        let restarts = calls.windows(2).filter(|w| w[1].0 <= w[0].0).count();
        assert!(
            restarts <= 1,
            "{method}: the count restarted {restarts} times"
        );
        // The measure falls towards the tolerance (FIRE's residual jumps
        // when the contacts stiffen, then falls again).
        let first = calls.first().unwrap().1;
        let lowest = calls.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
        assert!(lowest < 0.5 * first, "{method}: {what} {first} → {lowest}");
    }
}
