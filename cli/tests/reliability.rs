//! A run that blows up, is stopped or is interrupted keeps what it finished
//! and can be continued (`run --resume`) to the very results of a run that
//! was never stopped.

mod bin;
use bin::{text, towspread_with as towspread};

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The results with their wall times removed (all else must match exactly).
fn results_without_timings(dir: &Path) -> serde_json::Value {
    let s = summary(dir);
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.remove("seconds");
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut r = s["results"].clone();
    strip(&mut r);
    r
}

/// `complete` of a folder's summary.json, if it has one.
fn summary_or_none(dir: &Path) -> Option<bool> {
    dir.join("summary.json")
        .exists()
        .then(|| summary(dir)["complete"] == true)
}

const SMALL: [&str; 10] = [
    "--set",
    "model.particles=60",
    "--set",
    "setup.heights_mm=[5, 10, 20]",
    "--set",
    "output.plots=false",
    "--set",
    "output.vtk=false",
    "--set",
    "output.fields=false",
];

#[test]
fn a_diverging_run_names_height_iteration_quantity_and_fix_and_keeps_earlier_heights() {
    let tmp = tempfile::tempdir().unwrap();
    // Contacts far too soft for the load from h = 10 mm on: the overlap
    // guard trips there (h = 5 mm still relaxes fine).
    let mut args = vec!["run", "--quiet", "--out", "res"];
    args.extend(SMALL);
    args.extend(["--set", "solver.stiffness_n_per_m=1000"]);
    let o = towspread(&args, tmp.path(), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    for needle in [
        "height 10 mm",
        "diverged at iteration",
        "overlap reached",
        "of a radius (limit 0.5)",
        "solver.stiffness_n_per_m",
        "solver.time_step_fraction",
    ] {
        assert!(err.contains(needle), "message lacks `{needle}`: {err}");
    }
    let out = tmp.path().join("res");
    let s = summary(&out);
    assert_eq!(s["complete"], false);
    let results = s["results"].as_array().unwrap();
    assert_eq!(results.len(), 1, "{results:?}");
    assert_eq!(results[0]["h_mm"], 5.0);
    assert_eq!(results[0]["converged"], true);
    let particles = std::fs::read_to_string(out.join("h_5mm/particles.csv")).unwrap();
    assert_eq!(particles.lines().count(), 61);
    assert!(
        particles
            .lines()
            .skip(1)
            .all(|l| l.split(',').all(|v| v.parse::<f64>().unwrap().is_finite()))
    );
    assert!(!out.join("h_10mm/particles.csv").exists());
    let spread = std::fs::read_to_string(out.join("spread.csv")).unwrap();
    assert_eq!(spread.lines().count(), 2);
}

#[test]
fn a_stopped_run_resumes_to_the_uninterrupted_results_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let mut whole = vec!["run", "--quiet", "--out", "whole"];
    whole.extend(SMALL);
    let o = towspread(&whole, tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));

    let mut part = vec!["run", "--quiet", "--out", "part"];
    part.extend(SMALL);
    let o = towspread(&part, tmp.path(), &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "2")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(
        text(&o).contains("towspread run --resume part"),
        "{}",
        text(&o)
    );
    let p = tmp.path().join("part");
    let s = summary(&p);
    assert_eq!(s["complete"], false);
    assert_eq!(s["results"].as_array().unwrap().len(), 2);
    assert!(!p.join("h_20mm").exists());

    // --resume takes everything from the folder: no case, no --set.
    let o = towspread(
        &["run", "--resume", "part", "--set", "model.particles=70"],
        tmp.path(),
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let o = towspread(&["run", "--resume", "part"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("resuming after 2 of 3 heights"),
        "{}",
        text(&o)
    );
    assert_eq!(summary(&p)["complete"], true);
    let (a, b) = (
        results_without_timings(&tmp.path().join("whole")),
        results_without_timings(&p),
    );
    assert_eq!(a.as_array().unwrap().len(), 3);
    assert_eq!(a, b, "resumed results differ");
    assert_eq!(
        summary(&p)["case"],
        summary(&tmp.path().join("whole"))["case"]
    );
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("whole/h_20mm/particles.csv")).unwrap(),
        std::fs::read_to_string(p.join("h_20mm/particles.csv")).unwrap()
    );
    // A complete folder has nothing left to do.
    let o = towspread(&["run", "--resume", "part"], tmp.path(), &[]);
    assert!(o.status.success() && text(&o).contains("already complete"));
    // A folder that is not a run is refused.
    let o = towspread(&["run", "--resume", "."], tmp.path(), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("not a resumable run folder"));
}

#[test]
fn a_stopped_sweep_resumes_its_unfinished_values_only() {
    let tmp = tempfile::tempdir().unwrap();
    let case = "name = \"sweep\"\n[setup]\nclamp_distance_mm = 96.2\nbar_radius_mm = 3.0\n\
        heights_mm = [5, 10, 20]\nweight_g = 200\n[model]\nparticles = 60\n\
        [output]\nplots = false\nvtk = false\nfields = false\n\
        [sweep]\n\"model.seed\" = [1, 2, 3]\n";
    std::fs::write(tmp.path().join("sweep.toml"), case).unwrap();
    let o = towspread(
        &["run", "sweep.toml", "--quiet", "--out", "whole"],
        tmp.path(),
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = towspread(
        &["run", "sweep.toml", "--quiet", "--out", "part"],
        tmp.path(),
        &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "2")],
    );
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(text(&o).contains("--resume part"), "{}", text(&o));
    let p = tmp.path().join("part");
    assert!(!p.join("sweep.csv").exists());
    let unfinished = (1..=3)
        .filter(|seed| summary_or_none(&p.join(format!("model.seed={seed}"))) != Some(true))
        .count();
    assert!(unfinished > 0, "the stop left every value finished");
    let o = towspread(&["run", "--resume", "part", "--quiet"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    for seed in 1..=3 {
        let label = format!("model.seed={seed}");
        let (a, b) = (
            results_without_timings(&tmp.path().join("whole").join(&label)),
            results_without_timings(&p.join(&label)),
        );
        assert_eq!(a.as_array().unwrap().len(), 3);
        assert_eq!(a, b, "{label}");
    }
    // Resuming again runs nothing and rewrites the same table from the checkpoints.
    let before = std::fs::metadata(p.join("model.seed=1/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    let o = towspread(&["run", "--resume", "part", "--quiet"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let after = std::fs::metadata(p.join("model.seed=1/summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "a finished value was run again");
    let rows = |d: &Path| {
        std::fs::read_to_string(d.join("sweep.csv"))
            .unwrap()
            .lines()
            .count()
    };
    assert_eq!(rows(&p), rows(&tmp.path().join("whole")));
}

/// Start a run that never converges (every stage runs its 400k iterations,
/// about a second), send `signal` once its first height is done, and
/// return the folder and the run's output.
fn interrupted_run(signal: &str) -> (tempfile::TempDir, Output) {
    let tmp = tempfile::tempdir().unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_towspread"))
        .args([
            "run",
            "--quiet",
            "--out",
            "res",
            "--set",
            "model.particles=60",
            "--set",
            "setup.heights_mm=[5, 10, 20, 30]",
            "--set",
            "solver.force_tolerance=1e-14",
            "--set",
            "solver.max_steps=400000",
            "--set",
            "output.plots=false",
            "--set",
            "output.vtk=false",
            "--set",
            "output.fields=false",
        ])
        .current_dir(tmp.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = tmp.path().join("res");
    let t0 = Instant::now();
    while !out.join("summary.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no height finished"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let killed = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t1 = Instant::now();
    let o = child.wait_with_output().unwrap();
    assert!(
        t1.elapsed() < Duration::from_secs(30),
        "stopped at the next check"
    );
    (tmp, o)
}

/// SIGINT (Ctrl-C) while a height runs: exit 130, the finished heights and
/// the checkpoint on disk, a hint how to resume; resuming finishes the run.
#[test]
fn ctrl_c_stops_cleanly_and_the_run_resumes() {
    let (tmp, o) = interrupted_run("-INT");
    let out = tmp.path().join("res");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("interrupted"), "{err}");
    assert!(err.contains("towspread run --resume"), "{err}");
    let s = summary(&out);
    assert_eq!(s["complete"], false);
    let done = s["results"].as_array().unwrap().len();
    assert!((1..4).contains(&done), "{done} heights done");
    assert!(out.join("checkpoint.bin").is_file());
    let o = towspread(&["run", "--resume", "res", "--quiet"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(s["complete"], true);
    assert_eq!(s["results"].as_array().unwrap().len(), 4);
}

/// SIGTERM (a batch system ending the job) is handled as Ctrl-C is.
#[test]
fn sigterm_stops_cleanly_too() {
    let (tmp, o) = interrupted_run("-TERM");
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    assert!(text(&o).contains("towspread run --resume"), "{}", text(&o));
    let s = summary(&tmp.path().join("res"));
    assert_eq!(s["complete"], false);
    assert!(!s["results"].as_array().unwrap().is_empty());
}

/// `run --initial FILE.csv` starts from the file's disks (their count and
/// radii, by row), and a bad file is refused before anything is written.
#[test]
fn a_run_starts_from_a_given_configuration() {
    let tmp = tempfile::tempdir().unwrap();
    // A polydisperse configuration of 50 disks the default case would never draw.
    let mut csv = String::from("x_mm,y_mm,radius_um\n");
    for k in 0..50 {
        let (row, col) = (k / 10, k % 10);
        let r = 20.0 + (k % 7) as f64;
        let x = (col as f64 - 4.5) * 0.06 + if row % 2 == 1 { 0.03 } else { 0.0 };
        let y = 0.03 + row as f64 * 0.052;
        csv.push_str(&format!("{x},{y},{r}\n"));
    }
    std::fs::write(tmp.path().join("start.csv"), &csv).unwrap();
    let mut args = vec!["run", "--quiet", "--out", "res", "--initial", "start.csv"];
    args.extend(SMALL);
    let o = towspread(&args, tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let out = tmp.path().join("res");
    let s = summary(&out);
    assert_eq!(s["case"]["model"]["particles"], 50);
    assert_eq!(s["results"].as_array().unwrap().len(), 3);
    let radii = |t: &str| -> Vec<f64> {
        let mut lines = t.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = header.iter().position(|h| *h == "radius_um").unwrap();
        lines
            .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
            .collect()
    };
    let got = radii(&std::fs::read_to_string(out.join("h_20mm/particles.csv")).unwrap());
    let want = radii(&csv);
    assert_eq!(got.len(), 50);
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-9 * w, "radius {g} vs {w}");
    }
    assert!(out.join("initial.csv").is_file(), "kept for --resume");

    std::fs::write(tmp.path().join("bad.csv"), "x_mm,radius_um\n0,20\n").unwrap();
    let o = towspread(
        &["run", "--out", "no", "--initial", "bad.csv"],
        tmp.path(),
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("y_mm"), "{}", text(&o));
    assert!(!tmp.path().join("no").exists());
}

/// A damaged checkpoint is refused (exit 2, naming the file) and the folder
/// is left as it was.
#[test]
fn a_damaged_checkpoint_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let mut part = vec!["run", "--quiet", "--out", "part"];
    part.extend(SMALL);
    let o = towspread(&part, tmp.path(), &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "1")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let p = tmp.path().join("part");
    let bytes = std::fs::read(p.join("checkpoint.bin")).unwrap();
    std::fs::write(p.join("checkpoint.bin"), &bytes[..bytes.len() / 2]).unwrap();
    let before = std::fs::read_to_string(p.join("summary.json")).unwrap();
    let o = towspread(&["run", "--resume", "part"], tmp.path(), &[]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("checkpoint.bin: the checkpoint is truncated"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read_to_string(p.join("summary.json")).unwrap(),
        before
    );
}

/// Damped dynamics carries velocities from height to height, and the strain
/// tension, cohesion (F_a), bar friction and bundle clamp carry state too:
/// stopped after the first height and resumed, the run still ends in the
/// same bits; so does a damped run finished by FIRE (`solver.fire_finish`).
#[test]
fn a_damped_run_with_every_model_term_resumes_bit_for_bit() {
    let every_term: &[&str] = &[
        "--set",
        "solver.method=damped",
        "--set",
        "model.tension=strain",
        "--set",
        "model.cohesion=0.5",
        "--set",
        "model.wall_friction=0.2",
        "--set",
        "model.clamp=bundle",
    ];
    // Damped dynamics finished by FIRE (no bar friction there).
    let finished: &[&str] = &[
        "--set",
        "solver.method=damped",
        "--set",
        "solver.fire_finish=1e-3",
        "--set",
        "model.tension=strain",
        "--set",
        "model.cohesion=0.5",
        "--set",
        "model.clamp=bundle",
    ];
    for terms in [every_term, finished] {
        let tmp = tempfile::tempdir().unwrap();
        let mut whole = vec!["run", "--quiet", "--out", "whole"];
        whole.extend(SMALL);
        whole.extend(terms);
        let o = towspread(&whole, tmp.path(), &[]);
        assert!(o.status.success(), "{}", text(&o));
        let mut part = vec!["run", "--quiet", "--out", "part"];
        part.extend(SMALL);
        part.extend(terms);
        let o = towspread(&part, tmp.path(), &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "1")]);
        assert_eq!(o.status.code(), Some(130), "{}", text(&o));
        assert_eq!(
            summary(&tmp.path().join("part"))["results"]
                .as_array()
                .unwrap()
                .len(),
            1
        );
        let o = towspread(&["run", "--resume", "part", "--quiet"], tmp.path(), &[]);
        assert!(o.status.success(), "{}", text(&o));
        let a = results_without_timings(&tmp.path().join("whole"));
        assert_eq!(a.as_array().unwrap().len(), 3);
        assert_eq!(a, results_without_timings(&tmp.path().join("part")));
        assert_eq!(
            std::fs::read_to_string(tmp.path().join("whole/h_20mm/particles.csv")).unwrap(),
            std::fs::read_to_string(tmp.path().join("part/h_20mm/particles.csv")).unwrap()
        );
    }
}

#[path = "../../tests/common/mod.rs"]
mod common;

/// A time step past the stability limit of the stiffest contacts (Δt/t_c
/// beyond the validated 0.2, set through the library): velocity Verlet
/// creates energy, and the energy watch stops the run within a few
/// thousand steps, naming the quantity and the fix, where the overlap
/// guard alone needs 10 to 100 times longer (measured: 29 184 steps at
/// Δt = 0.5 t_c, 792 576 at 0.4 t_c) or never trips.
#[test]
fn an_unstable_time_step_is_caught_by_the_growing_energy() {
    for (fraction, tension) in [(0.5, "constant"), (0.4, "constant"), (0.5, "strain")] {
        let mut spec = common::small_case(&[
            "model.particles=60",
            "solver.method=damped",
            &format!("model.tension=\"{tension}\""),
        ])
        .spec();
        spec.solver.numerics.time_step_fraction = fraction;
        let mut sim = towspread::simulation::Simulation::new(spec).unwrap();
        let err = sim.run().unwrap_err();
        let towspread::simulation::SimulationError::Diverged { stage, source } = &err else {
            panic!("{fraction}, {tension}: not a divergence: {err}");
        };
        assert_eq!(stage, "settling", "{err}");
        assert!(
            source.iteration <= 10_000,
            "{fraction}, {tension}: caught late: {err}"
        );
        for needle in [
            "the energy is growing",
            "checks in a row",
            "solver.time_step_fraction",
        ] {
            assert!(err.to_string().contains(needle), "lacks `{needle}`: {err}");
        }
    }
    // The same case at the validated time step runs through.
    let mut sim = towspread::simulation::Simulation::new(
        common::small_case(&["model.particles=60", "solver.method=damped"]).spec(),
    )
    .unwrap();
    let r = sim.run().unwrap();
    assert!(
        r[0].converged && r[0].energy_peak < 0.05,
        "{:?}",
        r[0].energy_peak
    );
}

/// `--measurements` given to the first run is kept in the folder
/// (`measurements.csv`) and used again by `run --resume`.
#[test]
fn a_resumed_run_compares_with_the_measurements_of_the_first_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../data/thesis_desized_zc96.csv"
    );
    let mut part = vec!["run", "--quiet", "--out", "part", "--measurements", data];
    part.extend(SMALL);
    let o = towspread(&part, tmp.path(), &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "1")]);
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let p = tmp.path().join("part");
    assert_eq!(
        std::fs::read(p.join("measurements.csv")).unwrap(),
        std::fs::read(data).unwrap()
    );
    let o = towspread(&["run", "--resume", "part"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&p);
    assert_eq!(s["complete"], true);
    let rows = s["measurements"]["rows"].as_array().expect("a comparison");
    assert!(!rows.is_empty(), "{s}");
}
