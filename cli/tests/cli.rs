//! The command line as a user meets it: good runs write the documented
//! files; bad input exits non-zero with a message naming the key, the value
//! and what is allowed, and writes nothing.

mod bin;
use bin::towspread;

use std::path::{Path, PathBuf};
use std::process::Command;

const GOOD: &str = r#"
name = "cli test"
[setup]
clamp_distance_mm = 96.2
bar_radius_mm = 3.0
heights_mm = [5, 10]
weight_g = 200
[model]
particles = 60
[solver]
method = "fire"
"#;

fn write_case(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `towspread run CASE --out OUT`, from `dir`.
fn run_case(dir: &Path, case: &Path, out: &Path) -> std::process::Output {
    towspread(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir,
    )
}

/// `solver.method = "auto"` names its pick and reason on the terminal and
/// in summary.json; an explicit FIRE with cohesion runs, with a warning.
#[test]
fn auto_names_its_relaxer_and_an_explicit_fire_with_cohesion_is_warned_about() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |method: &str, name: &str| {
        let text = GOOD
            .replace("method = \"fire\"", &format!("method = \"{method}\""))
            .replace("particles = 60", "particles = 60\ncohesion = 1")
            .replace("heights_mm = [5, 10]", "heights_mm = [5]");
        let case = write_case(tmp.path(), &format!("{name}.toml"), &text);
        let out = tmp.path().join(name);
        let o = run_case(tmp.path(), &case, &out);
        let (stdout, stderr) = (
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        );
        assert!(o.status.success(), "{stdout}\n{stderr}");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        (stdout, stderr, summary["protocol"]["choice"].clone())
    };
    let (stdout, stderr, choice) = run("auto", "auto");
    assert!(
        stdout.contains("relaxer: auto: damped dynamics, since model.cohesion = 1"),
        "{stdout}"
    );
    assert!(!stderr.contains("warning"), "{stderr}");
    assert_eq!(choice["requested"], "auto");
    assert_eq!(choice["method"], "damped");
    assert!(choice.get("warning").is_none(), "{choice}");

    let (_, stderr, choice) = run("fire", "fire");
    assert!(
        stderr.contains("warning: solver.method = \"fire\" with model.cohesion = 1"),
        "{stderr}"
    );
    assert_eq!(choice["method"], "fire");
    assert!(choice["warning"].as_str().unwrap().contains("\"auto\""));
}

#[test]
fn a_run_writes_summary_spread_and_particles() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "good.toml", GOOD);
    let out = tmp.path().join("res");
    let o = run_case(tmp.path(), &case, &out);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("spread mm") && stdout.contains("10.00"),
        "{stdout}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["complete"], true);
    assert_eq!(summary["case"]["model"]["particles"], 60);
    assert_eq!(summary["protocol"]["solver"], "fire");
    for key in ["stiffness", "time_step", "restitution", "contact_time"] {
        assert!(
            summary["protocol"]["numerics"][key].as_f64().unwrap() > 0.0,
            "{key}"
        );
    }
    let results = summary["results"].as_array().unwrap();
    assert_eq!(results.len(), 2);
    for key in [
        "h_mm",
        "beta_deg",
        "spread_mm",
        "spread95_mm",
        "thickness_mm",
        "contacts",
        "iterations",
        "max_residual",
        "max_overlap",
        "seconds",
        "wilson_mm",
    ] {
        assert!(
            results[1][key].is_number(),
            "results[1].{key} missing: {}",
            results[1]
        );
    }
    assert_eq!(results[0]["h_mm"], 5.0);
    assert!((results[1]["wilson_mm"].as_f64().unwrap() - 2.3633).abs() < 1e-3);
    let spread = std::fs::read_to_string(out.join("spread.csv")).unwrap();
    assert_eq!(spread.lines().count(), 3);
    assert!(spread.starts_with("h_mm,beta_deg,spread_mm,spread95_mm"));
    let particles = std::fs::read_to_string(out.join("h_10mm/particles.csv")).unwrap();
    let mut lines = particles.lines();
    assert_eq!(
        lines.next().unwrap(),
        "x_mm,y_mm,radius_um,fx_n,fy_n,tension_n,contacts"
    );
    assert_eq!(lines.count(), 60);
    assert!(out.join("h_5mm/history.csv").exists());
    // No temporary files left behind.
    for e in std::fs::read_dir(&out).unwrap() {
        assert!(!e.unwrap().file_name().to_string_lossy().contains(".tmp"));
    }

    // `forces` on the equilibrium: one row per input row, parts add to the total,
    // contact forces cancel, and the net force is the (small) residual.
    let forces = tmp.path().join("f.csv");
    let o = towspread(
        &[
            "forces",
            case.to_str().unwrap(),
            "--positions",
            out.join("h_10mm/particles.csv").to_str().unwrap(),
            "--height-mm",
            "10",
            "--out",
            forces.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&forces).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "fx_contact_n,fy_contact_n,fx_wall_n,fy_wall_n,fx_tension_n,fy_tension_n,fx_total_n,fy_total_n"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 60);
    let (mut cx, mut cy, mut wall, mut ty, mut scale) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let pcsv: Vec<Vec<f64>> = particles
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    for (r, p) in rows.iter().zip(&pcsv) {
        assert!((r[0] + r[2] + r[4] - r[6]).abs() <= 1e-12 + 1e-9 * r[4].abs());
        assert!((r[1] + r[3] + r[5] - r[7]).abs() <= 1e-9 * r[5].abs() + 1e-12);
        // Same net force as the run reported (positions round-trip through 10 digits).
        assert!(
            (r[7] - p[4]).abs() < 1e-3 * r[5].abs(),
            "fy {} vs {}",
            r[7],
            p[4]
        );
        cx += r[0];
        cy += r[1];
        scale += r[0].abs() + r[1].abs();
        wall += r[3];
        ty += r[5];
    }
    // Printed to 10 significant digits: they cancel to that precision.
    assert!(
        cx.abs() < 1e-9 * scale && cy.abs() < 1e-9 * scale,
        "contact forces cancel: {cx} {cy} (scale {scale})"
    );
    assert!(
        (wall + ty).abs() < 1e-3 * wall,
        "bar reaction {wall} vs tension {ty}"
    );
}

#[test]
fn check_and_wilson_print_the_derived_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let o = towspread(
        &[
            "wilson",
            "--area-mm2",
            "0.11",
            "--height-mm",
            "5",
            "10",
            "20",
            "30",
        ],
        tmp.path(),
    );
    let s = String::from_utf8_lossy(&o.stdout);
    for w in ["1.8758", "2.3633", "2.9776", "3.4085"] {
        assert!(s.contains(w), "{s}");
    }
    let o = towspread(&["check"], tmp.path());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(
        s.contains("5.9537") && s.contains("stiffness") && s.contains("time step"),
        "{s}"
    );
    assert!(
        std::fs::read_dir(tmp.path()).unwrap().next().is_none(),
        "check writes nothing"
    );
}

/// Each bad input: (what, file text or None for a missing file, extra args,
/// substrings the message must contain).
type BadInput<'a> = (&'a str, Option<String>, Vec<&'a str>, Vec<&'a str>);

#[test]
fn bad_input_is_refused_with_a_named_key_and_no_output() {
    let replace = |from: &str, to: &str| {
        assert!(GOOD.contains(from));
        Some(GOOD.replacen(from, to, 1))
    };
    let cases: Vec<BadInput> = vec![
        (
            "missing file",
            None,
            vec![],
            vec!["cannot read case file", "missing.toml"],
        ),
        (
            "malformed toml",
            Some("[setup\nclamp".into()),
            vec![],
            vec!["case.toml"],
        ),
        (
            "unknown key",
            replace("weight_g = 200", "weight_g = 200\nwieght_g = 3"),
            vec![],
            vec!["unknown field", "wieght_g"],
        ),
        (
            "unknown table",
            Some(format!("{GOOD}\n[extra]\na = 1\n")),
            vec![],
            vec!["unknown field", "extra"],
        ),
        (
            "unknown --set key",
            Some(GOOD.into()),
            vec!["--set", "model.partcles=5"],
            vec!["partcles"],
        ),
        (
            "wrong type",
            replace("particles = 60", "particles = \"many\""),
            vec![],
            vec!["particles", "many"],
        ),
        (
            "missing required key",
            replace("weight_g = 200", ""),
            vec![],
            vec!["missing field", "weight_g"],
        ),
        (
            "negative radius",
            replace("bar_radius_mm = 3.0", "bar_radius_mm = -3.0"),
            vec![],
            vec!["setup.bar_radius_mm", "-3", "positive"],
        ),
        (
            "zero radius",
            replace("bar_radius_mm = 3.0", "bar_radius_mm = 0"),
            vec![],
            vec!["setup.bar_radius_mm", "0"],
        ),
        (
            "zero height",
            replace("heights_mm = [5, 10]", "heights_mm = [0, 10]"),
            vec![],
            vec!["setup.heights_mm[0]", "0"],
        ),
        (
            "negative height",
            replace("heights_mm = [5, 10]", "heights_mm = [5, -10]"),
            vec![],
            vec!["setup.heights_mm[1]", "-10"],
        ),
        (
            "no heights",
            replace("heights_mm = [5, 10]", "heights_mm = []"),
            vec![],
            vec!["setup.heights_mm", "at least one"],
        ),
        (
            "heights not increasing",
            replace("heights_mm = [5, 10]", "heights_mm = [10, 5]"),
            vec![],
            vec!["setup.heights_mm", "[10.0, 5.0]", "increasing"],
        ),
        (
            "zero weight",
            replace("weight_g = 200", "weight_g = 0"),
            vec![],
            vec!["setup.weight_g", "0"],
        ),
        (
            "negative weight",
            replace("weight_g = 200", "weight_g = -200"),
            vec![],
            vec!["setup.weight_g", "-200"],
        ),
        (
            "zero particles",
            replace("particles = 60", "particles = 0"),
            vec![],
            vec!["model.particles", "0"],
        ),
        (
            "negative particles",
            replace("particles = 60", "particles = -5"),
            vec![],
            vec!["particles", "-5"],
        ),
        (
            "more particles than filaments",
            replace("particles = 60", "particles = 5000"),
            vec![],
            vec!["model.particles", "5000", "tow.filaments"],
        ),
        (
            "bar larger than clamp distance",
            replace("bar_radius_mm = 3.0", "bar_radius_mm = 100.0"),
            vec![],
            vec!["setup.bar_radius_mm", "100", "clamp_distance"],
        ),
        (
            "nan",
            replace("clamp_distance_mm = 96.2", "clamp_distance_mm = nan"),
            vec![],
            vec!["setup.clamp_distance_mm", "NaN"],
        ),
        (
            "infinite",
            replace("weight_g = 200", "weight_g = inf"),
            vec![],
            vec!["setup.weight_g", "inf"],
        ),
        (
            "nan by --set",
            Some(GOOD.into()),
            vec!["--set", "solver.max_overlap=nan"],
            vec!["solver.max_overlap", "NaN"],
        ),
        (
            "zero diameter",
            Some(format!("{GOOD}\n[tow]\ndiameter_um = 0\n")),
            vec![],
            vec!["tow.diameter_um", "0"],
        ),
        (
            "unknown solver",
            replace("method = \"fire\"", "method = \"newton\""),
            vec![],
            vec!["newton", "damped", "fire"],
        ),
        (
            "unreadable file (a folder)",
            Some(GOOD.into()),
            vec!["--set", "name=x"],
            vec!["cannot read case file"],
        ),
        (
            "negative modulus",
            Some(format!("{GOOD}\n[tow]\nmodulus_gpa = -230\n")),
            vec![],
            vec!["tow.modulus_gpa", "-230", "positive"],
        ),
        (
            "sd not below the mean diameter",
            Some(format!(
                "{GOOD}\n[tow]\ndistribution = \"normal\"\ndiameter_sd_um = 7.5\n"
            )),
            vec![],
            vec!["tow.diameter_sd_um", "7.5", "below tow.diameter_um = 6.99"],
        ),
        (
            "sd too small for the equivalent bidisperse system",
            Some(format!(
                "{GOOD}\n[tow]\ndistribution = \"equivalent_bidisperse\"\ndiameter_sd_um = 1e-300\n"
            )),
            vec![],
            vec!["tow.diameter_sd_um", "1e-300", "equivalent_bidisperse"],
        ),
        (
            "size ratio above 1",
            Some(format!("{GOOD}\n[tow]\nsize_ratio = 1.5\n")),
            vec![],
            vec!["tow.size_ratio", "1.5", "(0, 1]"],
        ),
        (
            "size ratio zero",
            Some(format!("{GOOD}\n[tow]\nsize_ratio = 0\n")),
            vec![],
            vec!["tow.size_ratio", "0", "(0, 1]"],
        ),
        (
            "small fraction above 1",
            Some(format!("{GOOD}\n[tow]\nsmall_fraction = 1.2\n")),
            vec![],
            vec!["tow.small_fraction", "1.2", "[0, 1]"],
        ),
        (
            "small fraction negative",
            Some(GOOD.into()),
            vec!["--set", "tow.small_fraction=-0.1"],
            vec!["tow.small_fraction", "-0.1", "[0, 1]"],
        ),
        (
            "negative cohesion",
            replace("particles = 60", "particles = 60\ncohesion = -1"),
            vec![],
            vec!["model.cohesion", "-1", "≥ 0"],
        ),
        (
            "negative bar friction",
            replace("particles = 60", "particles = 60\nwall_friction = -0.3"),
            vec![],
            vec!["model.wall_friction", "-0.3", "≥ 0"],
        ),
        (
            "time step fraction too large",
            Some(GOOD.into()),
            vec!["--set", "solver.time_step_fraction=0.5"],
            vec!["solver.time_step_fraction", "0.5", "(0, 0.2]"],
        ),
        (
            "soft start below one",
            Some(GOOD.into()),
            vec!["--set", "solver.fire_soft_start=0.5"],
            vec!["solver.fire_soft_start", "0.5", "[1, 64]"],
        ),
        (
            "FIRE finish at an energy ratio of one",
            Some(GOOD.into()),
            vec![
                "--set",
                "solver.method=\"damped\"",
                "--set",
                "solver.fire_finish=1",
            ],
            vec!["solver.fire_finish", "1", "[0, 1)"],
        ),
        (
            "FIRE finish with bar friction",
            Some(GOOD.into()),
            vec![
                "--set",
                "solver.method=\"damped\"",
                "--set",
                "solver.fire_finish=1e-3",
                "--set",
                "model.wall_friction=0.1",
            ],
            vec!["solver.fire_finish", "0.001", "model.wall_friction = 0.1"],
        ),
        (
            "height beyond 89 degrees",
            replace("heights_mm = [5, 10]", "heights_mm = [5, 10000]"),
            vec![],
            vec!["setup.heights_mm", "10000"],
        ),
    ];
    for (what, text, extra, needles) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let case = if what.starts_with("unreadable") {
            let d = tmp.path().join("case.toml");
            std::fs::create_dir(&d).unwrap();
            d
        } else if let Some(t) = &text {
            write_case(tmp.path(), "case.toml", t)
        } else {
            tmp.path().join("missing.toml")
        };
        let out = tmp.path().join("out");
        let mut args = vec![
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra.iter());
        let o = towspread(&args, tmp.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: exit code, stderr: {err}");
        for n in needles {
            assert!(err.contains(n), "{what}: message lacks `{n}`: {err}");
        }
        assert!(!out.exists(), "{what}: wrote output");
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(left.len() <= 1, "{what}: stray files {left:?}");
    }
}

#[test]
fn an_output_directory_that_is_a_file_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "good.toml", GOOD);
    let out = tmp.path().join("taken");
    std::fs::write(&out, "x").unwrap();
    let o = towspread(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a directory"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "x");
}

/// An output folder that cannot be created (its parent is a regular file,
/// which stops root too): a runtime error, exit 1, naming the folder.
#[test]
fn an_unwritable_output_directory_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "good.toml", GOOD);
    std::fs::write(tmp.path().join("file"), "x").unwrap();
    let out = tmp.path().join("file").join("res");
    let o = towspread(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot create output directory") && err.contains("file/res"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(tmp.path().join("file")).unwrap(),
        "x"
    );
    let mut left: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["file", "good.toml"]);
}

/// With two threads and a pile of several chunks the helper team runs the
/// steps, and the report says where its time went (the team's clocks).
#[test]
fn bench_reports_the_helper_teams_share_of_a_step() {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_towspread"))
        .args([
            "bench",
            "--sizes",
            "3000",
            "--steps",
            "200",
            "--no-cases",
            "--json",
        ])
        .env("RAYON_NUM_THREADS", "2")
        .current_dir(tmp.path())
        .output()
        .expect("runs towspread");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["threads"], 2);
    let team = &report["throughput"][0]["team"];
    // 50 more steps, three regions each (drift, pairs, per particle),
    // two chunks a region.
    assert_eq!(team["steps"], 50);
    let timing = &team["timing"];
    assert_eq!(timing["regions"], 150, "{team}");
    let items = timing["leader_items"].as_u64().unwrap() + timing["helper_items"].as_u64().unwrap();
    assert_eq!(items, 300, "{team}");
    for f in ["wait_fraction", "serial_fraction"] {
        let v = team[f].as_f64().unwrap();
        assert!((0.0..1.0).contains(&v), "{f} = {v}");
    }
}

#[test]
fn bench_runs_exact_steps_and_exports_lammps_input() {
    let tmp = tempfile::tempdir().unwrap();
    let o = towspread(
        &[
            "bench",
            "--sizes",
            "120",
            "--steps",
            "37",
            "--repeat",
            "3",
            "--no-cases",
            "--json",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(report["throughput"][0]["particles"], 120);
    assert_eq!(report["throughput"][0]["steps"], 37);
    // Three timed runs of 37 steps: the reported rate is their median.
    let t = &report["throughput"][0];
    let mut each: Vec<f64> = t["repeats"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_f64().unwrap())
        .collect();
    assert_eq!(each.len(), 3);
    each.sort_by(f64::total_cmp);
    assert_eq!(t["particle_steps_per_second"].as_f64().unwrap(), each[1]);
    assert_eq!(
        t["best_particle_steps_per_second"].as_f64().unwrap(),
        each[2]
    );
    // The report names the vector extensions of the build (the test and
    // the binary are built with the same flags).
    let built_for = |e: &str| {
        report["vector_extensions"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x == e)
    };
    assert_eq!(built_for("sse2"), cfg!(target_feature = "sse2"));
    assert_eq!(built_for("avx2"), cfg!(target_feature = "avx2"));
    assert_eq!(built_for("avx512f"), cfg!(target_feature = "avx512f"));

    // One chunk (120 particles): no team, so no team profile.
    assert!(report["throughput"][0]["team"].is_null());

    let dir = tmp.path().join("lmp");
    let o = towspread(
        &[
            "bench",
            "--sizes",
            "120",
            "--export-lammps",
            dir.to_str().unwrap(),
            "--check-steps",
            "50",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "tow_120.data",
        "tow_120.params",
        "check_120.data",
        "check_120_positions.csv",
        "check_120.toml",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let data = std::fs::read_to_string(dir.join("tow_120.data")).unwrap();
    assert!(data.contains("\n120 atoms\n") && data.contains("Atoms # sphere"));
}

/// The Voronoi fields colour the cross-section and reach the ParaView file;
/// asking for a field with the fields off is refused.
#[test]
fn fields_colour_the_pictures_and_reach_paraview() {
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "good.toml", GOOD);
    let out = tmp.path().join("res");
    let o = towspread(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--set",
            "output.colour_by=p_mpa",
            "--set",
            "setup.heights_mm=[10]",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let svg = std::fs::read_to_string(out.join("h_10mm/cross_section.svg")).unwrap();
    assert!(svg.contains("p (MPa)"), "colour bar names the pressure");
    for map in ["p_mpa", "nu", "sxx_mpa", "syy_mpa", "txy_mpa"] {
        let svg = std::fs::read_to_string(out.join(format!("h_10mm/field_{map}.svg"))).unwrap();
        assert_eq!(
            svg.matches("<circle").count(),
            60,
            "field map {map}: a disk per filament"
        );
    }
    // Principal-stress crosses: two bars per particle with a valid cell.
    let fields = std::fs::read_to_string(out.join("h_10mm/fields.csv")).unwrap();
    let valid = fields
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(7) == Some("ok"))
        .count();
    let svg = std::fs::read_to_string(out.join("h_10mm/field_principal.svg")).unwrap();
    assert!(valid > 20, "{valid} cells");
    assert!(
        svg.matches("<polyline").count() >= 2 * valid,
        "two bars per valid cell"
    );
    let vtp = std::fs::read_to_string(out.join("h_10mm/particles.vtp")).unwrap();
    for name in ["p_mpa", "nu", "sxx_mpa", "syy_mpa", "txy_mpa"] {
        assert!(
            vtp.contains(&format!("Name=\"{name}\"")),
            "{name} in the VTK file"
        );
    }
    let o = towspread(
        &[
            "run",
            case.to_str().unwrap(),
            "--out",
            tmp.path().join("no").to_str().unwrap(),
            "--set",
            "output.colour_by=p_mpa",
            "--set",
            "output.fields=false",
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("output.colour_by"));
}

/// `towspread run | head -1`: the closed pipe ends the run quietly (the
/// default SIGPIPE disposition, as any Unix tool), not with a panic.
#[cfg(unix)]
#[test]
fn a_closed_pipe_ends_a_run_without_a_panic() {
    use std::io::{BufRead, BufReader};
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let tmp = tempfile::tempdir().unwrap();
    let case = write_case(tmp.path(), "good.toml", GOOD);
    let mut child = Command::new(env!("CARGO_BIN_EXE_towspread"))
        .args(["run", case.to_str().unwrap(), "--out", "res"])
        .args(["--set", "output.plots=false", "--set", "output.vtk=false"])
        .current_dir(tmp.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("towspread:"), "{first}");
    // The reader is gone: the next line printed meets a closed pipe.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?}", out.status);
}

/// `towspread bench`'s final-model study is the shipped table 4.3 case
/// files, value for value (so its times are the study's).
#[test]
fn the_benchmarked_final_model_study_is_the_shipped_cases() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases");
    let mut shipped = Vec::new();
    for file in [
        "table4_3_final_zc96.toml",
        "table4_3_final_zc35.toml",
        "table4_3_sized.toml",
    ] {
        let sets = vec!["model.particles=3000".to_string()];
        let case = towspread::case::Case::from_file(&root.join(file), &sets).unwrap();
        for v in case.variants().unwrap() {
            shipped.push(v.case.spec());
        }
    }
    let built_in: Vec<_> = towspread::bench::final_model_study(3000)
        .into_iter()
        .map(|(_, sets)| towspread::case::Case::default_case(&sets).unwrap().spec())
        .collect();
    assert_eq!(shipped.len(), 5);
    for b in &built_in {
        assert!(
            shipped.iter().any(|s| {
                let mut s = s.clone();
                s.solver.history_every = b.solver.history_every;
                &s == b
            }),
            "{b:?} is not a shipped case"
        );
    }
}
