//! Fitting a key to measured spreads: synthetic measurements made with a
//! known cohesion factor are fitted back to it within the fit's own
//! uncertainty (the ensemble's scatter through the spreads' slope).

mod common;

use towspread::io::measurements::Measurement;
use towspread::runner::fit::{FitSpec, fit};
use towspread::runner::{Outcome, Silent, Study};

#[test]
fn a_fit_recovers_the_cohesion_that_made_the_measurements() {
    let tmp = tempfile::tempdir().unwrap();
    // A sized tow's protocol (damped dynamics), polydisperse, 8 seeds.
    let case = common::small_case(&[
        "model.particles=60",
        "tow.distribution=\"normal\"",
        "solver.method=\"damped\"",
        "output.plots=false",
        "output.vtk=false",
        "output.fields=false",
        "ensemble.seeds=8",
    ]);
    let made = case
        .with_value("model.cohesion", toml::Value::Float(2.5), "synthetic")
        .unwrap();
    let Outcome::Ensemble(truth) = Study::new(made, tmp.path().join("truth"))
        .run(&Silent)
        .unwrap()
    else {
        panic!("an ensemble");
    };
    let points: Vec<Measurement> = truth
        .heights
        .iter()
        .map(|h| Measurement {
            h_mm: h.h_mm,
            spread_mm: h.spread_mm.mean,
            sd_mm: Some(h.spread_mm.sd),
            label: None,
        })
        .collect();
    let spec = FitSpec {
        key: "model.cohesion".into(),
        range: (0.0, 5.0),
        tolerance: 0.05,
        max_evaluations: 15,
    };
    let out = tmp.path().join("fit");
    let f = fit(&case, &points, &spec, &out, &Silent, &|_| {}).unwrap();
    let sigma = f.uncertainty.expect("an ensemble gives an uncertainty");
    eprintln!(
        "fitted {} ± {sigma} in {} evaluations",
        f.value,
        f.evaluations.len()
    );
    assert!(sigma > 0.0 && sigma < 0.5, "σ = {sigma}");
    assert!(
        (f.value - 2.5).abs() <= 2.0 * sigma + spec.tolerance,
        "fitted {} ± {sigma}",
        f.value
    );
    assert!(f.evaluations.len() <= 15 && f.evaluations.len() >= 4);
    // The fit is the best evaluation, and its residuals are its spreads.
    assert!(f.evaluations.iter().all(|e| e.objective >= f.objective));
    assert_eq!(f.residuals.len(), points.len());
    for (r, p) in f.residuals.iter().zip(&points) {
        assert!((r.residual_mm - (r.model_mm - p.spread_mm)).abs() < 1e-15);
    }
    for file in ["fit.csv", "fit.json", "eval_0/ensemble.csv"] {
        assert!(out.join(file).is_file(), "{file}");
    }
    let csv = std::fs::read_to_string(out.join("fit.csv")).unwrap();
    assert_eq!(csv.lines().count(), f.evaluations.len() + 1);
    // Bad ranges are refused before anything runs.
    for (range, tolerance) in [((5.0, 0.0), 0.05), ((0.0, 5.0), 0.0), ((-1.0, 5.0), 0.05)] {
        let spec = FitSpec {
            range,
            tolerance,
            ..spec.clone()
        };
        let err = fit(
            &case,
            &points,
            &spec,
            &tmp.path().join("bad"),
            &Silent,
            &|_| {},
        );
        assert!(err.is_err(), "{range:?} {tolerance}");
    }
    assert!(!tmp.path().join("bad").exists());
}
