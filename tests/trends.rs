//! The thesis's trends (docs/model.md §8) on cheap versions of the shipped cases
//! (200 particles, FIRE unless stated): each asserts a margin well inside
//! the measured effect (the full-size numbers are in docs/validation.md).

use towspread::case::Case;
use towspread::simulation::Simulation;

/// Spreads (mm) per height of the default case with these overrides.
fn spreads(sets: &[&str]) -> Vec<f64> {
    let mut all: Vec<String> = vec![
        "model.particles=200".into(),
        "output.history=false".into(),
        "output.fields=false".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    let case = Case::default_case(&all).unwrap();
    let mut sim = Simulation::new(case.spec()).unwrap();
    let results = sim.run().unwrap();
    assert!(results.iter().all(|r| r.converged), "{sets:?} converged");
    results.iter().map(|r| r.spread_mm).collect()
}

fn assert_more(a: &[f64], b: &[f64], margin: f64, what: &str) {
    for (x, y) in a.iter().zip(b) {
        assert!(x > &(y * (1.0 + margin)), "{what}: {a:?} vs {b:?}");
    }
}

#[test]
fn constant_tension_ignores_the_clamp_distance_strain_tension_does_not() {
    let h = "setup.heights_mm=[20]";
    let near = spreads(&[h, "setup.clamp_distance_mm=35"]);
    let far = spreads(&[h, "setup.clamp_distance_mm=96.2"]);
    // At 200 particles one column of the pile is 1.35 % of the spread, and
    // the path to a metastable pile moves it by a column or two (docs/model.md
    // §6): 3 % allows two, far below the strain model's ≥ 10 %.
    assert!(
        (near[0] - far[0]).abs() / far[0] < 0.03,
        "constant: {near:?} vs {far:?}"
    );
    let h = "setup.heights_mm=[10, 20]";
    let near = spreads(&[h, "model.tension=strain", "setup.clamp_distance_mm=35"]);
    let far = spreads(&[h, "model.tension=strain", "setup.clamp_distance_mm=96.2"]);
    assert_more(&near, &far, 0.10, "strain: z_c = 35 spreads more than 96.2");
}

#[test]
fn bundle_clamps_add_an_offset_and_randomized_clamps_remove_it() {
    let h = "setup.heights_mm=[10, 20]";
    let point = spreads(&[h]);
    let bundle = spreads(&[h, "model.clamp=bundle"]);
    let random = spreads(&[h, "model.clamp=randomized"]);
    assert_more(&bundle, &point, 0.03, "bundle > point");
    assert_more(&bundle, &random, 0.03, "bundle > randomized");
}

#[test]
fn twist_lowers_the_spread() {
    let h = "setup.heights_mm=[10]";
    let none = spreads(&[h, "model.clamp=twisted", "model.twist_deg=0"]);
    let twisted = spreads(&[h, "model.clamp=twisted", "model.twist_deg=150"]);
    assert_more(&none, &twisted, 0.08, "φ = 0 spreads more than φ = 150°");
    // A twisted clamp with φ = 0 is the bundle clamp, bit for bit.
    assert_eq!(none, spreads(&[h, "model.clamp=bundle"]));
}

#[test]
fn a_wide_bidisperse_tow_spreads_more_than_a_monodisperse_one() {
    let h = "setup.heights_mm=[10, 20]";
    let bi = spreads(&[h, "tow.distribution=bidisperse", "tow.size_ratio=0.9"]);
    let mono = spreads(&[h]);
    assert_more(&bi, &mono, 0.05, "R_s = 0.9 > monodisperse");
}

#[test]
fn cohesion_lowers_the_spread_and_zero_cohesion_changes_nothing() {
    // One relaxer for every s: damped dynamics, which "auto" picks for a
    // cohesive tow (measured: 2.679, 2.597 and 1.890 mm for s = 0, 1, 4).
    let (h, damped) = ("setup.heights_mm=[20]", "solver.method=damped");
    let none = spreads(&[h, damped]);
    assert_eq!(none, spreads(&[h, damped, "model.cohesion=0"]));
    let some = spreads(&[h, damped, "model.cohesion=1"]);
    let more = spreads(&[h, damped, "model.cohesion=4"]);
    assert_more(&none, &some, 0.015, "s = 0 > s = 1");
    assert_more(&some, &more, 0.15, "s = 1 > s = 4");
}

#[test]
fn bar_friction_lowers_the_spread() {
    // The thesis's protocol (§4.3.6) with damped dynamics; virtual damping kept.
    let common = [
        "setup.heights_mm=[5, 10]",
        "solver.method=damped",
        "solver.settle_height_mm=3",
    ];
    let mut with = common.to_vec();
    with.push("model.wall_friction=0.1");
    assert_more(&spreads(&common), &spreads(&with), 0.10, "μ = 0 > μ = 0.1");
}
