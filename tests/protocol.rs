//! The protocol as data (docs/model.md §6.8): a run is a list of stages,
//! each with its height, damping, weight and stopping rule.

mod common;

use common::small_case;
use towspread::simulation::{Protocol, Simulation, Stage};

#[test]
fn the_default_protocol_settles_then_runs_every_height_in_order() {
    let case = small_case(&["setup.heights_mm=[5,10,20]"]);
    let spec = case.spec();
    let protocol = Protocol::settle_then_heights(&spec);
    let labels: Vec<&str> = protocol.stages.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        ["settling", "height 5 mm", "height 10 mm", "height 20 mm"]
    );
    let settle = &protocol.stages[0];
    assert!(!settle.reported);
    assert_eq!(settle.height, spec.solver.settle_height);
    assert_eq!(settle.damping, spec.solver.settle_virtual_damping);
    for (stage, &h) in protocol.reported().zip(&spec.heights) {
        assert_eq!(stage.height, h);
        assert_eq!(stage.damping, spec.solver.virtual_damping);
        assert_eq!((stage.weights, stage.tolerance), ([1.0; 2], None));
    }
    assert_eq!(protocol.reported().count(), 3);
    // Simulation::run is that protocol, stage by stage.
    let mut by_stages = Simulation::new(spec.clone()).unwrap();
    let mut whole = Simulation::new(spec).unwrap();
    let settled = by_stages.run_stage(&protocol.stages[0]).unwrap();
    let stages: Vec<_> = protocol
        .reported()
        .map(|s| by_stages.run_stage(s).unwrap())
        .collect();
    let run = whole.run().unwrap();
    assert_eq!(whole.settled.as_ref().unwrap().spread_mm, settled.spread_mm);
    for (a, b) in stages.iter().zip(&run) {
        assert_eq!(a.spread_mm, b.spread_mm);
        assert_eq!(a.iterations, b.iterations);
    }
    assert_eq!(by_stages.particles, whole.particles);
}

/// A stage with a tolerance of its own stops there: a tighter residual
/// takes more iterations and ends below it.
#[test]
fn a_stage_stops_at_its_own_tolerance() {
    let case = small_case(&["solver.force_tolerance=1e-3"]);
    let stage = |tolerance| Stage {
        label: "h = 10 mm".into(),
        height: 10e-3,
        damping: 1.0,
        weights: [1.0; 2],
        tolerance,
        reported: true,
        slide_speed: 0.0,
    };
    let mut results = Vec::new();
    for tolerance in [None, Some(1e-5)] {
        let mut sim = Simulation::new(case.spec()).unwrap();
        sim.settle().unwrap();
        results.push(sim.run_stage(&stage(tolerance)).unwrap());
    }
    let (own, tight) = (&results[0], &results[1]);
    assert!(own.converged && tight.converged);
    assert!(
        own.stop_measure < 1e-3 && own.stop_measure > 1e-5,
        "{}",
        own.stop_measure
    );
    assert!(tight.stop_measure < 1e-5, "{}", tight.stop_measure);
    assert!(tight.iterations > own.iterations);
}

/// The spread does not depend on the dead weight (thesis §3: 200 to 600 g
/// spread alike): a stage three times heavier presses the tow on the bar
/// three times harder and spreads it within a few per cent the same.
#[test]
fn a_heavier_stage_presses_harder_and_spreads_alike() {
    let case = small_case(&["model.particles=200"]);
    let mut results = Vec::new();
    for weight_factor in [1.0, 3.0] {
        let mut sim = Simulation::new(case.spec()).unwrap();
        sim.settle().unwrap();
        let r = sim
            .run_stage(&Stage {
                label: format!("{weight_factor} x weight"),
                height: 10e-3,
                damping: 1.0,
                weights: [weight_factor; 2],
                tolerance: None,
                reported: true,
                slide_speed: 0.0,
            })
            .unwrap();
        assert!(
            (sim.total_tension() - weight_factor * 0.2 * 9.81).abs() < 1e-12,
            "{}",
            sim.total_tension()
        );
        results.push(r);
    }
    let (light, heavy) = (&results[0], &results[1]);
    let pressed = heavy.balance.bar_reaction_n / light.balance.bar_reaction_n;
    assert!((pressed - 3.0).abs() < 0.03, "bar reaction ratio {pressed}");
    let spread = heavy.spread_mm / light.spread_mm;
    assert!((spread - 1.0).abs() < 0.05, "spread ratio {spread}");
}

/// Unequal weights (docs/model.md §6.8): the mean sets the tension, and
/// each side pulls with its share. With twisted clamps (a filament held at
/// different points on the two sides) the stage ends in force balance as
/// the breakdown counts it, which holds only if the force pass and the
/// breakdown pull each side alike (the unequal share of the lateral pull
/// is a few per cent of the load per particle, above the 2·10⁻³ bound);
/// the bar carries the vertical pull of the mean weight.
#[test]
fn unequal_weights_pull_each_side_with_its_share() {
    let case = small_case(&[
        "model.particles=200",
        "model.clamp=\"twisted\"",
        "model.twist_deg=20",
    ]);
    let run = |weights: [f64; 2]| {
        let mut sim = Simulation::new(case.spec()).unwrap();
        sim.settle().unwrap();
        let r = sim
            .run_stage(&Stage {
                label: format!("{weights:?}"),
                height: 10e-3,
                damping: 1.0,
                weights,
                tolerance: None,
                reported: true,
                slide_speed: 0.0,
            })
            .unwrap();
        let mean = 0.5 * (weights[0] + weights[1]);
        assert!((sim.total_tension() - mean * 0.2 * 9.81).abs() < 1e-12);
        r
    };
    let equal = run([1.0, 1.0]);
    for weights in [[1.6, 0.4], [0.4, 1.6], [3.0, 1.0]] {
        let r = run(weights);
        assert!(
            r.converged && r.balance.max_residual < 2e-3,
            "{weights:?}: {:?}",
            r.balance
        );
        let mean = 0.5 * (weights[0] + weights[1]);
        let pressed = r.balance.bar_reaction_n / equal.balance.bar_reaction_n / mean;
        assert!(
            (pressed - 1.0).abs() < 0.02,
            "{weights:?}: bar reaction ratio {pressed}"
        );
    }
}

/// A stage whose weight is not positive and finite is refused before it runs.
#[test]
fn a_stage_without_weight_is_refused() {
    let case = small_case(&[]);
    let mut sim = Simulation::new(case.spec()).unwrap();
    let err = sim
        .run_stage(&Stage {
            label: "pulled off".into(),
            height: 10e-3,
            damping: 1.0,
            weights: [0.0, 1.0],
            tolerance: None,
            reported: true,
            slide_speed: 0.0,
        })
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("pulled off") && err.contains("weight 0"),
        "{err}"
    );
}

/// Tension cycles (docs/model.md §6.8): at every height the relaxation,
/// then per cycle one side pulled, the other, and both released; the
/// height's result is the last release, and it records every stage.
#[test]
fn tension_cycles_are_stages_of_every_height() {
    let case = small_case(&[
        "setup.heights_mm=[5, 10]",
        "protocol.cycles=2",
        "protocol.amplitude=0.5",
        "protocol.first=\"right\"",
    ]);
    let spec = case.spec();
    let protocol = Protocol::settle_then_heights(&spec);
    assert_eq!(protocol.stages.len(), 1 + 2 * 7);
    assert_eq!(protocol.reported().count(), 2);
    let second = protocol.height_stages(1);
    let labels: Vec<&str> = second.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "height 10 mm",
            "height 10 mm, cycle 1: right pulled",
            "height 10 mm, cycle 1: left pulled",
            "height 10 mm, cycle 1: released",
            "height 10 mm, cycle 2: right pulled",
            "height 10 mm, cycle 2: left pulled",
            "height 10 mm, cycle 2: released",
        ]
    );
    let weights: Vec<[f64; 2]> = second.iter().map(|s| s.weights).collect();
    assert_eq!(weights[1], [1.0, 1.5]);
    assert_eq!(weights[2], [1.5, 1.0]);
    assert_eq!(weights[3], [1.0, 1.0]);
    assert!(second.iter().all(|s| s.height == 10e-3));
    assert_eq!(second.iter().filter(|s| s.reported).count(), 1);
    assert!(second.last().unwrap().reported);
    let mut sim = Simulation::new(spec).unwrap();
    let run = sim.run().unwrap();
    for r in &run {
        assert_eq!(r.stages.len(), 7);
        let last = r.stages.last().unwrap();
        assert_eq!(last.spread_mm, r.spread_mm);
        assert_eq!(
            r.iterations,
            r.stages.iter().map(|s| s.iterations).sum::<u64>()
        );
        assert!(r.stages.iter().all(|s| s.converged), "{:?}", r.stages);
    }
    // Without cycles a height is one stage and records none.
    let mut plain = Simulation::new(small_case(&[]).spec()).unwrap();
    assert!(plain.run().unwrap()[0].stages.is_empty());
}

#[test]
fn bad_cycles_are_refused_naming_the_key() {
    for (set, key) in [
        ("protocol.cycles=101", "protocol.cycles"),
        ("protocol.amplitude=0", "protocol.amplitude"),
        ("protocol.amplitude=5", "protocol.amplitude"),
        ("protocol.first=\"up\"", "first"),
        ("protocol.rounds=2", "rounds"),
    ] {
        let err = towspread::case::Case::default_case(&[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{set}: {err}");
    }
}

/// The trap `solver.method = "auto"` closes (docs/model.md §6): the final
/// model (high stiffness, here at 200 particles) with s = 4 spreads 70–95 %
/// of the same case without cohesion at h = 10 mm under the default
/// relaxer (the thesis's sized tow is 75–79 %; measured 91 %), where FIRE
/// glues it at about half (measured 51 %).
#[test]
fn auto_spreads_a_cohesive_final_model_like_the_sized_tow() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let spread = |sets: &[&str]| {
        let mut all: Vec<String> = [
            "model.particles=200",
            "model.extra_length_mm=0",
            "setup.heights_mm=[5,10]",
            "output.history=false",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        all.extend(sets.iter().map(|s| s.to_string()));
        let mut case =
            towspread::case::Case::from_file(&root.join("table4_3_final_zc96.toml"), &all).unwrap();
        case.sweep = None;
        let mut sim = Simulation::new(case.spec()).unwrap();
        let run = sim.run().unwrap();
        assert!(run.iter().all(|r| r.converged), "{sets:?} converged");
        (run[1].spread_mm, case.solver_choice().method)
    };
    use towspread::simulation::Method;
    let (desized, relaxer) = spread(&[]);
    assert_eq!(relaxer, Method::Fire);
    let (sized, relaxer) = spread(&["model.cohesion=4"]);
    assert_eq!(relaxer, Method::Damped);
    let ratio = sized / desized;
    assert!(
        (0.70..=0.95).contains(&ratio),
        "auto: {sized} / {desized} = {ratio}"
    );
    let (glued, _) = spread(&["model.cohesion=4", "solver.method=fire"]);
    assert!(glued / desized < 0.7, "FIRE: {glued} / {desized}");
}

/// Every case shipped in `cases/` reads and passes the case checks as it is.
#[test]
fn every_shipped_case_is_valid() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    let mut count = 0;
    for entry in std::fs::read_dir(&root).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            towspread::case::Case::from_file(&path, &[])
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            count += 1;
        }
    }
    assert!(count >= 15, "{count} cases");
}
