//! Ensembles: a case run with several seeds, one folder per seed, and per
//! height the members' mean, standard deviation, minimum and maximum in
//! `ensemble.csv` and `summary.json`; continued where it stopped; a sweep
//! of ensembles nests both.

mod common;

use towspread::case::Case;
use towspread::runner::{EnsembleOutcome, Outcome, RunError, Silent, Study};

/// Two heights, 60 particles (a monodisperse tow with point clamps: its
/// only random draw is the ensemble's jitter), no pictures.
fn case(extra: &[&str]) -> Case {
    let mut sets = vec![
        "model.particles=60",
        "setup.heights_mm=[5, 10]",
        "output.plots=false",
        "output.vtk=false",
        "output.fields=false",
    ];
    sets.extend_from_slice(extra);
    common::small_case(&sets)
}

fn ensemble(case: Case, out: &std::path::Path) -> EnsembleOutcome {
    match Study::new(case, out).run(&Silent).unwrap() {
        Outcome::Ensemble(e) => e,
        other => panic!("an ensemble: {other:?}"),
    }
}

/// The numbers of a CSV row by column name.
fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn an_ensemble_runs_every_seed_and_reports_their_statistics() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ens");
    let e = ensemble(case(&["ensemble.seeds=4", "model.seed=7"]), &out);
    assert_eq!((e.runs, e.members.len(), e.failures.len()), (4, 4, 0));
    let seeds: Vec<&str> = e.members.iter().map(|(s, _)| s.as_str()).collect();
    assert_eq!(seeds, ["7", "8", "9", "10"]);
    for s in &seeds {
        assert!(out.join(format!("seed={s}/spread.csv")).is_file(), "{s}");
    }
    assert_eq!(e.heights.len(), 2);
    let csv = std::fs::read_to_string(out.join("ensemble.csv")).unwrap();
    for (k, h) in e.heights.iter().enumerate() {
        let spreads: Vec<f64> = e.members.iter().map(|(_, r)| r[k].spread_mm).collect();
        let mean = spreads.iter().sum::<f64>() / 4.0;
        let sd = (spreads.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
        assert!((h.spread_mm.mean - mean).abs() < 1e-12);
        assert!((h.spread_mm.sd - sd).abs() < 1e-12);
        assert_eq!(
            h.spread_mm.min,
            spreads.iter().cloned().fold(f64::MAX, f64::min)
        );
        assert_eq!(
            h.spread_mm.max,
            spreads.iter().cloned().fold(f64::MIN, f64::max)
        );
        assert_eq!((h.members, h.converged), (4, 4));
        // The CSV holds the same numbers (six decimals).
        assert!((column(&csv, "spread_mean_mm")[k] - mean).abs() < 1e-6);
        assert!((column(&csv, "spread_sd_mm")[k] - sd).abs() < 1e-6);
        assert_eq!(column(&csv, "h_mm")[k], [5.0, 10.0][k]);
    }
    // The jitter makes even this tow an ensemble: the members differ.
    assert!(
        e.heights.iter().any(|h| h.spread_mm.sd > 0.0),
        "{:?}",
        e.heights
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true);
    assert_eq!(
        summary["ensemble"]["seeds"],
        serde_json::json!([7, 8, 9, 10])
    );
    assert_eq!(summary["ensemble"]["bundle_jitter"], 0.05);
    assert_eq!(
        summary["heights"][1]["spread_mm"]["mean"].as_f64().unwrap(),
        e.heights[1].spread_mm.mean
    );
    // Finished: continuing it runs nothing.
    assert_eq!(
        Study::resume(&out, None).unwrap().run(&Silent),
        Ok(Outcome::AlreadyComplete)
    );
}

/// Without the jitter, the seeds of a tow without random draws are the
/// same run: the jitter is what makes its ensemble.
#[test]
fn without_jitter_a_tow_without_random_draws_has_no_scatter() {
    let tmp = tempfile::tempdir().unwrap();
    let e = ensemble(
        case(&["ensemble.seeds=3", "model.bundle_jitter=0"]),
        &tmp.path().join("ens"),
    );
    for h in &e.heights {
        assert_eq!(h.spread_mm.sd, 0.0, "{h:?}");
        assert_eq!(h.spread_mm.min, h.spread_mm.max);
    }
    let (_, first) = &e.members[0];
    for (_, r) in &e.members {
        assert_eq!(r[1].iterations, first[1].iterations);
    }
}

/// An ensemble stopped after its first height continues to the very
/// statistics of one never stopped (no finished member is lost).
#[test]
fn a_stopped_ensemble_resumes_to_the_same_statistics() {
    let tmp = tempfile::tempdir().unwrap();
    let c = case(&["ensemble.seeds=3"]);
    let whole = ensemble(c.clone(), &tmp.path().join("whole"));
    let part = tmp.path().join("part");
    let stopped = Study::new(c, &part)
        .stop_after_heights(Some(1))
        .run(&Silent);
    assert!(
        matches!(stopped, Err(RunError::Interrupted(_))),
        "{stopped:?}"
    );
    assert!(!part.join("summary.json").exists());
    let resumed = match Study::resume(&part, None).unwrap().run(&Silent).unwrap() {
        Outcome::Ensemble(e) => e,
        other => panic!("an ensemble: {other:?}"),
    };
    assert_eq!(resumed.heights, whole.heights);
}

/// A sweep of an ensemble: one folder per value, in it one per seed and
/// the value's `ensemble.csv`; `sweep.csv` holds every value's statistics.
#[test]
fn a_sweep_of_an_ensemble_nests_both() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sweep");
    let mut c = case(&["ensemble.seeds=2"]);
    c.sweep = Some(toml::from_str("\"model.cohesion\" = [0, 1]").unwrap());
    let Outcome::Sweep(s) = Study::new(c, &out).run(&Silent).unwrap() else {
        panic!("a sweep");
    };
    assert_eq!((s.values, s.runs, s.failures.len()), (2, 4, 0));
    assert!(s.rows.is_empty());
    assert_eq!(s.ensembles.len(), 2);
    for value in ["0", "1"] {
        let dir = out.join(format!("model.cohesion={value}"));
        for seed in [1, 2] {
            assert!(dir.join(format!("seed={seed}/spread.csv")).is_file());
        }
        let csv = std::fs::read_to_string(dir.join("ensemble.csv")).unwrap();
        assert_eq!(csv.lines().count(), 3);
    }
    let table = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert!(table.starts_with("model.cohesion,h_mm,members,"), "{table}");
    assert_eq!(table.lines().count(), 5);
    let means = column(&table, "spread_mean_mm");
    for (k, (_, heights)) in s.ensembles.iter().enumerate() {
        for (j, h) in heights.iter().enumerate() {
            assert!((means[2 * k + j] - h.spread_mm.mean).abs() < 1e-6);
        }
    }
}

#[test]
fn bad_ensembles_are_refused_naming_the_key() {
    for (set, key) in [
        ("ensemble.seeds=0", "ensemble.seeds"),
        ("model.bundle_jitter=0.7", "model.bundle_jitter"),
        ("model.bundle_jitter=-0.1", "model.bundle_jitter"),
    ] {
        let err = Case::default_case(&[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{set}: {err}");
    }
    let err = Case::default_case(&["ensemble.members=3".to_string()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("members"), "{err}");
    let text = format!(
        "{}\n[ensemble]\nseeds = 2\n[sweep]\n\"model.seed\" = [1, 5]\n",
        towspread::case::DEFAULT_CASE
    );
    let err = Case::from_toml(&text, "test", &[]).unwrap_err().to_string();
    assert!(err.contains("the ensemble sets the seeds"), "{err}");
    let err = Case::default_case(&[
        "ensemble.seeds=3".to_string(),
        format!("model.seed={}", u64::MAX - 1),
    ])
    .unwrap_err()
    .to_string();
    assert!(err.contains("model.seed"), "{err}");
}

/// The jitter moves every disk (by at most the jitter times the largest
/// radius, on a bundle widened first), creates no overlap and leaves the
/// bundle resting on the bar.
#[test]
fn the_jittered_bundle_has_no_new_overlap() {
    use towspread::observables;
    use towspread::simulation::Simulation;
    let bundle = |jitter: &str, distribution: &str| {
        let c = case(&[jitter, distribution, "model.particles=300"]);
        let mut sim = Simulation::new(c.spec()).unwrap();
        sim.list.rebuild(&mut sim.particles);
        let p = &sim.particles;
        let bottom = (0..p.len())
            .map(|i| p.y[i] - p.radius[i])
            .fold(f64::MAX, f64::min);
        (
            observables::max_overlap(p, &sim.list),
            bottom,
            p.order_by_id()
                .iter()
                .map(|&i| (p.x[i], p.y[i]))
                .collect::<Vec<_>>(),
        )
    };
    for distribution in [
        "tow.distribution=\"monodisperse\"",
        "tow.distribution=\"normal\"",
    ] {
        let (exact, rest, at) = bundle("model.bundle_jitter=0", distribution);
        for jitter in ["model.bundle_jitter=0.05", "model.bundle_jitter=0.5"] {
            let (overlap, bottom, moved) = bundle(jitter, distribution);
            assert!(
                overlap <= exact.max(0.0) + 1e-12,
                "{jitter}: {overlap} vs {exact}"
            );
            assert!((bottom - rest).abs() < 1e-15, "{bottom} vs {rest}");
            assert!(
                at.iter().zip(&moved).all(|(a, b)| a != b),
                "{jitter}: every disk moved"
            );
        }
    }
}

/// With a report asked for, the ensemble's folder gets its own
/// `report.html` (the statistics, the picture, a link to each member's
/// report); `towspread report` rewrites it, and refuses measurements.
#[test]
fn an_ensemble_reports_its_statistics_and_members() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ens");
    let e = ensemble(
        case(&[
            "ensemble.seeds=2",
            "output.report=true",
            "output.plots=true",
            "output.plot_formats=[\"svg\"]",
        ]),
        &out,
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("towspread ensemble"), "{html}");
    assert!(html.contains("<svg"), "the picture is inline");
    for seed in ["seed=1", "seed=2"] {
        assert!(html.contains(&format!("{seed}/report.html")), "{seed}");
        assert!(out.join(seed).join("report.html").is_file());
    }
    let mean = format!("{:.4}", e.heights[0].spread_mm.mean);
    assert!(html.contains(&mean), "{mean}");
    std::fs::remove_file(out.join("report.html")).unwrap();
    let again = towspread::runner::rewrite_report(&out, None).unwrap();
    assert!(again.report.is_file());
    let measured = tmp.path().join("m.csv");
    std::fs::write(&measured, "h_mm,spread_mm,sd_mm\n10,1.9,0.1\n").unwrap();
    // The measurements compare with the ensemble's mean and its seed sd.
    let compared = towspread::runner::rewrite_report(&out, Some(&measured)).unwrap();
    let c = compared.comparison.expect("a comparison");
    let h = e
        .heights
        .iter()
        .find(|h| h.h_mm == 10.0)
        .expect("h = 10 mm");
    assert_eq!(c.rows[0].model_mm, Some(h.spread_mm.mean));
    assert_eq!(c.rows[0].model_sd_mm, Some(h.spread_mm.sd));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Comparison with measurements") && html.contains("model sd mm"));
    // A measurements file that cannot be read is refused, naming it.
    let e = towspread::runner::rewrite_report(&out, Some(&tmp.path().join("none.csv")))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.csv"), "{e}");
}
