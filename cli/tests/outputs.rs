//! What a user sees after a run: the pictures (SVG and PNG), the ParaView
//! files read back by an independent XML parser, the comparison with
//! measurements, and a self-contained report.html.

mod bin;
use bin::towspread;

use std::path::{Path, PathBuf};
use std::process::Output;

fn ok(o: &Output) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

const CASE: &str = r#"
name = "outputs test"
[setup]
clamp_distance_mm = 96.2
bar_radius_mm = 3.0
heights_mm = [5, 10]
weight_g = 200
[model]
particles = 60
"#;

const MEASURED: &str = "# test data\nh_mm,spread_mm,sd_mm,label\n10,1.89,0.05,untwisted\n7.5,1.2,,between\n40,3.0,0.1,outside\n";

struct Run {
    _tmp: tempfile::TempDir,
    root: PathBuf,
    out: PathBuf,
}

fn run_case(case: &str, extra: &[&str]) -> (Run, String) {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().to_path_buf();
    std::fs::write(root.join("case.toml"), case).unwrap();
    std::fs::write(root.join("measured.csv"), MEASURED).unwrap();
    let out = root.join("res");
    let mut args = vec!["run", "case.toml", "--out", "res"];
    args.extend(extra);
    let stdout = ok(&towspread(&args, &root));
    (
        Run {
            _tmp: tmp,
            root,
            out,
        },
        stdout,
    )
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn csv_column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = head.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(k).unwrap().parse().unwrap())
        .collect()
}

/// Attribute values of every `<tag …>` in an SVG, by attribute name.
fn svg_attr(svg: &str, tag: &str, attr: &str) -> Vec<f64> {
    let doc = roxmltree::Document::parse(svg).expect("well-formed SVG");
    doc.descendants()
        .filter(|n| n.has_tag_name(tag))
        .map(|n| n.attribute(attr).unwrap().parse().unwrap())
        .collect()
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    (
        u32::from_be_bytes(bytes[16..20].try_into().unwrap()),
        u32::from_be_bytes(bytes[20..24].try_into().unwrap()),
    )
}

#[test]
fn a_run_draws_pictures_writes_paraview_files_compares_and_reports() {
    let (r, stdout) = run_case(CASE, &["--measurements", "measured.csv", "--report"]);
    let out = &r.out;
    assert!(
        stdout.contains("mean absolute % error over 2 point(s)"),
        "{stdout}"
    );

    // Cross-section: one disk per filament, to scale, a colour bar, the width.
    let particles = read(&out.join("h_10mm/particles.csv"));
    let x = csv_column(&particles, "x_mm");
    let radius: Vec<f64> = csv_column(&particles, "radius_um")
        .iter()
        .map(|r| r * 1e-3)
        .collect();
    let svg = read(&out.join("h_10mm/cross_section.svg"));
    let cx = svg_attr(&svg, "circle", "cx");
    let rad = svg_attr(&svg, "circle", "r");
    assert_eq!(cx.len(), 60, "one circle per particle");
    let px_per_mm = (cx.iter().cloned().fold(f64::MIN, f64::max)
        - cx.iter().cloned().fold(f64::MAX, f64::min))
        / (x.iter().cloned().fold(f64::MIN, f64::max) - x.iter().cloned().fold(f64::MAX, f64::min));
    for r in &rad {
        assert!(
            (r - radius[0] * px_per_mm).abs() <= 1.0,
            "disk radius {r} px vs {} px to scale",
            radius[0] * px_per_mm
        );
    }
    assert!(rad[0] >= 3.0);
    assert!(svg.contains("tension (mN)"), "colour-bar label");
    assert!(svg.contains("spread w = "), "spread marked");
    assert!(svg.contains("spreader bar"), "the bar drawn");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    let w10 = summary["results"][1]["spread_mm"].as_f64().unwrap();
    assert!(svg.contains(&format!("spread w = {w10:.4} mm")), "{w10}");
    let (sw, sh) = (
        svg_attr(&svg, "svg", "width")[0] as u32,
        svg_attr(&svg, "svg", "height")[0] as u32,
    );
    let png = std::fs::read(out.join("h_10mm/cross_section.png")).unwrap();
    assert_eq!(png_size(&png), (sw, sh), "PNG the same picture as the SVG");
    assert!(png.len() > 5000);

    // History and spread pictures with their legends.
    for h in ["h_5mm", "h_10mm"] {
        let s = read(&out.join(h).join("history.svg"));
        assert!(
            s.contains("spread w")
                && s.contains("residual")
                && s.contains("tolerance on the residual"),
            "{h}"
        );
        assert!(
            svg_attr(&s, "polyline", "stroke-width").len() > 4,
            "{h}: lines drawn"
        );
        png_size(&std::fs::read(out.join(h).join("history.png")).unwrap());
    }
    let s = read(&out.join("spread_vs_h.svg"));
    for needle in [
        "Wilson w = (12 A h)^(1/3), A = 0.11 mm²",
        "model: DEM, fire solver, 60 particles",
        "measured (measured.csv), ± 1 sd",
        "height h (mm)",
        "spread width w (mm)",
    ] {
        assert!(s.contains(needle), "spread plot lacks {needle}");
    }
    png_size(&std::fs::read(out.join("spread_vs_h.png")).unwrap());

    // ParaView: read back by an independent parser.
    let vtp = read(&out.join("h_10mm/particles.vtp"));
    let doc = roxmltree::Document::parse(&vtp).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("type"), Some("PolyData"));
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(piece.attribute("NumberOfPoints"), Some("60"));
    assert_eq!(piece.attribute("NumberOfVerts"), Some("60"));
    let arrays: Vec<(String, usize, Vec<f64>)> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataArray"))
        .map(|n| {
            (
                n.attribute("Name").unwrap().to_string(),
                n.attribute("NumberOfComponents").unwrap().parse().unwrap(),
                n.text()
                    .unwrap_or("")
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect(),
            )
        })
        .collect();
    let get = |name: &str| {
        arrays
            .iter()
            .find(|a| a.0 == name)
            .unwrap_or_else(|| panic!("array {name} missing"))
    };
    let pos = get("position_mm");
    assert_eq!((pos.1, pos.2.len()), (3, 180));
    for (i, x) in x.iter().enumerate() {
        assert!((pos.2[3 * i] - x).abs() < 1e-8);
        assert_eq!(pos.2[3 * i + 2], 0.0);
    }
    let rv = get("radius");
    assert_eq!(rv.2.len(), 60);
    assert!((rv.2[0] - radius[0]).abs() < 1e-12);
    assert!((get("diameter").2[0] - 2.0 * radius[0]).abs() < 1e-12);
    let f = get("force");
    assert_eq!((f.1, f.2.len()), (3, 180));
    let fx = csv_column(&particles, "fx_n");
    assert!((f.2[3] - fx[1]).abs() <= 1e-9 * fx[1].abs().max(1e-12));
    let t = get("tension");
    assert_eq!(t.2.len(), 60);
    assert!(
        (t.2.iter().sum::<f64>() - 0.2 * 9.81).abs() < 1e-6,
        "tensions add to T"
    );
    let contacts = get("contacts");
    assert_eq!(contacts.2, csv_column(&particles, "contacts"));
    assert_eq!(get("id").2.len(), 60);
    assert!(
        arrays.iter().all(|a| a.0 != "velocity"),
        "no velocity column, no velocity array"
    );
    let offsets = get("offsets");
    assert_eq!(offsets.2.last(), Some(&60.0));
    let bar = read(&out.join("h_10mm/bar.vtp"));
    let doc = roxmltree::Document::parse(&bar).unwrap();
    let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(piece.attribute("NumberOfPoints"), Some("6"));
    assert_eq!(piece.attribute("NumberOfLines"), Some("1"));
    assert_eq!(piece.attribute("NumberOfPolys"), Some("1"));
    let pvd = read(&out.join("tow.pvd"));
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    let sets: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .collect();
    assert_eq!(sets.len(), 4);
    for s in &sets {
        assert!(out.join(s.attribute("file").unwrap()).exists());
    }
    assert_eq!(sets[2].attribute("timestep"), Some("10"));

    // The deviation table in summary.json.
    let m = &summary["measurements"];
    let rows = m["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0]["matched"], "exact");
    assert!((rows[0]["model_mm"].as_f64().unwrap() - w10).abs() < 1e-12);
    let dev = 100.0 * (w10 - 1.89) / 1.89;
    assert!((rows[0]["deviation_percent"].as_f64().unwrap() - dev).abs() < 1e-9);
    let w5 = summary["results"][0]["spread_mm"].as_f64().unwrap();
    assert_eq!(rows[1]["matched"], "interpolated");
    let interp = 0.5 * (w5 + w10);
    assert!((rows[1]["model_mm"].as_f64().unwrap() - interp).abs() < 1e-12);
    assert_eq!(rows[2]["matched"], "outside_model_heights");
    assert!(rows[2]["model_mm"].is_null());
    let mape = 0.5 * (dev.abs() + (100.0 * (interp - 1.2) / 1.2).abs());
    assert!((m["mean_absolute_percent_error"].as_f64().unwrap() - mape).abs() < 1e-9);
    let timing = &summary["timing"];
    assert!(timing["output_seconds"].as_f64().unwrap() > 0.0);
    assert!(timing["total_seconds"].as_f64().unwrap() > timing["output_seconds"].as_f64().unwrap());

    // The report: every picture, the comparison, and no external reference.
    let html = read(&out.join("report.html"));
    for id in [
        "fig-spread_vs_h",
        "fig-h_5mm-cross_section",
        "fig-h_5mm-history",
        "fig-h_10mm-cross_section",
        "fig-h_10mm-history",
        "fig-h_5mm-field_p_mpa",
        "fig-h_10mm-field_nu",
        "fig-h_10mm-field_txy_mpa",
        "fig-h_10mm-field_principal",
    ] {
        assert!(
            html.contains(&format!("<figure id=\"{id}\">")),
            "report lacks {id}"
        );
    }
    // Spread plot, and per height a cross-section, a history, 5 field maps
    // and the principal-stress map.
    assert_eq!(html.matches("<svg ").count(), 17, "every picture inline");
    // 2 × 7 × 60 filaments and the 2 model points of the spread plot.
    assert_eq!(html.matches("<circle").count(), 842);
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "external URL"
    );
    assert!(!html.contains("<script") && !html.contains("<link") && !html.contains("url("));
    for src in html.match_indices("src=\"") {
        assert!(html[src.0 + 5..].starts_with("data:"), "non-inline source");
    }
    for needle in [
        "Mean absolute percentage error over 2 compared point(s)",
        "untwisted",
        "interpolated",
        "outside model heights",
        "[setup]",
        "clamp_distance_mm = 96.2",
        "contact stiffness k",
        "Settling: spread",
        "pictures and ParaView files",
        &format!("{w10:.4}"),
    ] {
        assert!(html.contains(needle), "report lacks {needle}");
    }
}

#[test]
fn report_redraws_a_finished_run_and_adds_measurements() {
    let case = CASE.replace("particles = 60", "particles = 40")
        + "[output]\nplot_formats = [\"png\"]\ncolour_by = \"contacts\"\n";
    let (r, _) = run_case(&case, &["--quiet"]);
    let out = &r.out;
    assert!(!out.join("report.html").exists());
    assert!(!out.join("h_5mm/cross_section.svg").exists(), "png only");
    let png = std::fs::read(out.join("h_5mm/cross_section.png")).unwrap();
    png_size(&png);
    let before: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert!(before.get("measurements").is_none());

    let o = towspread(
        &["report", "res", "--measurements", "measured.csv"],
        &r.root,
    );
    let stdout = ok(&o);
    assert!(stdout.contains("report.html"), "{stdout}");
    let html = read(&out.join("report.html"));
    // PNG pictures embedded as data: the five redrawn ones and the twelve
    // field maps of the run (the report finds them; it redraws only from
    // particles.csv).
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 17);
    assert!(!html.contains("http://") && !html.contains("https://"));
    assert!(html.contains("Mean absolute percentage error"));
    let after: serde_json::Value = serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(after["measurements"]["compared"], 2);
    assert_eq!(after["results"], before["results"], "results untouched");

    // A report of a missing folder is bad input.
    let o = towspread(&["report", "nowhere"], &r.root);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("summary.json"));
}

#[test]
fn colour_by_any_particle_column_and_outputs_can_be_switched_off() {
    let case = CASE.replace("particles = 60", "particles = 40")
        + "[output]\ncolour_by = \"contacts\"\nvtk = false\nplot_formats = [\"svg\"]\n";
    let (r, _) = run_case(&case, &["--quiet"]);
    let svg = read(&r.out.join("h_10mm/cross_section.svg"));
    assert!(svg.contains("coloured by contacts"));
    assert_eq!(svg.matches("<circle").count(), 40);
    // Contacts differ between filaments: several colours are used.
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let fills: std::collections::BTreeSet<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .map(|n| n.attribute("fill").unwrap())
        .collect();
    assert!(fills.len() >= 2, "{fills:?}");
    assert!(!r.out.join("h_10mm/particles.vtp").exists());
    assert!(!r.out.join("tow.pvd").exists());
    assert!(!r.out.join("h_10mm/cross_section.png").exists());

    let case = CASE.to_string() + "[output]\nplots = false\nvtk = false\n";
    let (r, _) = run_case(&case, &["--quiet"]);
    let files: Vec<String> = walk(&r.out);
    assert!(
        files
            .iter()
            .all(|f| !f.ends_with(".svg") && !f.ends_with(".png") && !f.ends_with(".vtp")),
        "{files:?}"
    );
    assert!(files.iter().any(|f| f.ends_with("particles.csv")));
}

fn walk(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p.display().to_string());
        }
    }
    out
}

#[test]
fn bad_measurements_and_bad_output_keys_are_refused_before_anything_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("case.toml"), CASE).unwrap();
    let cases: [(&str, &[&str], &[&str]); 5] = [
        (
            "h_mm,spread_mm\n10,1.89\n",
            &[],
            &["bad.csv", "missing column", "sd_mm"],
        ),
        (
            "h_mm,spread_mm,sd_mm\n10,abc,\n",
            &[],
            &["bad.csv", "row 1", "spread_mm", "abc"],
        ),
        ("h_mm,spread_mm,sd_mm\n", &[], &["no rows"]),
        (
            MEASURED,
            &["--set", "output.colour_by=pressure"],
            &["output.colour_by", "pressure", "tension", "contacts"],
        ),
        (
            MEASURED,
            &["--set", "output.plot_formats=[\"gif\"]"],
            &["gif", "svg", "png"],
        ),
    ];
    for (file, extra, needles) in cases {
        std::fs::write(tmp.path().join("bad.csv"), file).unwrap();
        let mut args = vec![
            "run",
            "case.toml",
            "--out",
            "res",
            "--measurements",
            "bad.csv",
        ];
        args.extend(extra);
        let o = towspread(&args, tmp.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        for n in needles {
            assert!(err.contains(n), "message lacks `{n}`: {err}");
        }
        assert!(!tmp.path().join("res").exists(), "wrote output: {err}");
    }
}

#[test]
fn the_shipped_thesis_measurements_parse() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data");
    let m = towspread::io::measurements::read(&root.join("thesis_desized_zc96.csv")).unwrap();
    assert_eq!(m.len(), 1);
    assert_eq!((m[0].h_mm, m[0].spread_mm), (10.0, 1.89));
    let t = towspread::io::measurements::read(&root.join("thesis_twist_zc96.csv")).unwrap();
    let w: Vec<f64> = t.iter().map(|m| m.spread_mm).collect();
    assert_eq!(w, vec![1.89, 1.63, 1.14]);
    assert!(t.iter().all(|m| m.h_mm == 10.0 && m.label.is_some()));
}

/// A per-particle field that a later version adds to `particles.csv`
/// (here `pressure_pa`, and velocities) needs no new plotting or VTK code:
/// it colours the cross-section by name and appears as a ParaView array.
#[test]
fn a_new_particle_column_colours_the_picture_and_reaches_paraview() {
    use towspread::io::outputs::{HeightInfo, RunInfo, cross_section};
    use towspread::io::table::NumTable;
    use towspread::plot::{Formats, render};
    let text = "x_mm,y_mm,radius_um,fx_n,fy_n,tension_n,contacts,pressure_pa,vx_m_s,vy_m_s\n\
        -0.02,0.01,10,0,0,0.001,1,1.0e6,0.5,0\n\
        0,0.01,10,0,0,0.001,2,2.5e6,0,0\n\
        0.02,0.01,10,0,0,0.001,1,4.0e6,0,-0.25\n";
    let t = NumTable::parse(text, "test").unwrap();
    let run = RunInfo {
        case_name: "plug-in".into(),
        solver: "fire".into(),
        particles: 3,
        tolerance: None,
        area_mm2: 0.11,
        formats: Formats {
            svg: true,
            png: true,
        },
        plots: true,
        vtk: true,
        colour_by: "pressure".into(),
        field_maps: true,
    };
    let h = HeightInfo {
        h_mm: 10.0,
        beta_deg: 6.0,
        contact_length_mm: 0.6,
        spread_mm: 0.06,
        spread95_mm: 0.06,
        thickness_mm: 0.02,
        layers: 1.0,
    };
    let xs = cross_section(&t, &run, &h, "test").unwrap();
    assert!((xs.spread_mm() - 0.06).abs() < 1e-12);
    let pic = render(&xs, run.formats).unwrap();
    let svg = pic.svg.unwrap();
    assert!(svg.contains("pressure (MPa)"), "unit with prefix");
    assert!(svg.contains("coloured by pressure"));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let fills: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .map(|n| n.attribute("fill").unwrap())
        .collect();
    assert_eq!(fills.len(), 3);
    assert_eq!(fills[0], "#440154", "lowest value: the start of viridis");
    assert_eq!(fills[2], "#FDE725", "highest value: the end of viridis");
    png_size(&pic.png.unwrap());
    let vtp = towspread::io::vtk::particles_vtp(&t, "test").unwrap();
    let doc = roxmltree::Document::parse(&vtp).unwrap();
    let array = |name: &str| {
        doc.descendants()
            .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
            .unwrap_or_else(|| panic!("no {name}"))
    };
    let p: Vec<f64> = array("pressure_pa")
        .text()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(p, vec![1.0e6, 2.5e6, 4.0e6]);
    let v = array("velocity");
    assert_eq!(v.attribute("NumberOfComponents"), Some("3"));
    let v: Vec<f64> = v
        .text()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(v, vec![0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.25, 0.0]);
    // An unknown scalar is an error that lists the available ones.
    let bad = RunInfo {
        colour_by: "stress".into(),
        field_maps: true,
        ..run
    };
    let e = cross_section(&t, &bad, &h, "test").unwrap_err();
    assert!(
        e.contains("stress") && e.contains("pressure") && e.contains("tension"),
        "{e}"
    );
}

/// `run --seeds N`: the ensemble's table on the terminal, one folder per
/// seed, its statistics and its picture; a member count out of range is
/// refused (exit 2, nothing written).
#[test]
fn an_ensemble_from_the_command_line() {
    let (run, stdout) = run_case(CASE, &["--seeds", "3", "--quiet"]);
    assert!(stdout.contains("spread mm (mean ± sd)"), "{stdout}");
    let table: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.contains("mean ± sd"))
        .skip(1)
        .take_while(|l| !l.is_empty() && !l.starts_with("results"))
        .collect();
    assert_eq!(table.len(), 2, "{stdout}");
    assert!(
        table[0].trim_start().starts_with("5.00        3 "),
        "{stdout}"
    );
    for seed in 1..=3 {
        assert!(run.out.join(format!("seed={seed}/spread.csv")).is_file());
    }
    let csv = read(&run.out.join("ensemble.csv"));
    assert_eq!(csv_column(&csv, "members"), [3.0, 3.0]);
    let svg = read(&run.out.join("spread_vs_h.svg"));
    assert!(svg.contains("mean ± 1 sd of 3 seeds"));
    let o = towspread(
        &["run", "case.toml", "--out", "bad", "--seeds", "0"],
        &run.root,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        bin::text(&o).contains("ensemble.seeds"),
        "{}",
        bin::text(&o)
    );
    assert!(!run.root.join("bad").exists());
}

/// An ensemble compared with measurements: its mean and seed sd against
/// each measured point (terminal, `summary.json`, picture, report), the
/// same numbers again from `report DIR --measurements` on the folder.
#[test]
fn an_ensemble_is_compared_with_measurements_by_its_mean() {
    let (run, stdout) = run_case(
        CASE,
        &["--seeds", "3", "--quiet", "--measurements", "measured.csv"],
    );
    assert!(stdout.contains("model mean mm  model sd mm"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&read(&run.out.join("summary.json"))).unwrap();
    let m = &summary["measurements"];
    let rows = m["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3);
    // h = 10 is a model height: the ensemble's mean and sd there.
    let at10 = summary["heights"]
        .as_array()
        .unwrap()
        .iter()
        .find(|h| h["h_mm"] == 10.0)
        .unwrap();
    let (mean, sd) = (
        at10["spread_mm"]["mean"].as_f64().unwrap(),
        at10["spread_mm"]["sd"].as_f64().unwrap(),
    );
    assert_eq!(rows[0]["model_mm"].as_f64(), Some(mean));
    assert_eq!(rows[0]["model_sd_mm"].as_f64(), Some(sd));
    assert!((rows[0]["deviation_mm"].as_f64().unwrap() - (mean - 1.89)).abs() < 1e-12);
    if sd > 1e-4 * mean {
        let z = rows[0]["deviation_in_model_sd"].as_f64().unwrap();
        assert!((z - (mean - 1.89) / sd).abs() < 1e-9);
    }
    // h = 7.5 is interpolated, h = 40 lies outside.
    assert_eq!(rows[1]["matched"], "interpolated");
    assert!(rows[1]["model_sd_mm"].as_f64().is_some());
    assert_eq!(rows[2]["matched"], "outside_model_heights");
    assert!(m["model_quantity"].as_str().unwrap().contains("mean"));
    let svg = read(&run.out.join("spread_vs_h.svg"));
    assert!(
        svg.contains("measured (measured.csv)"),
        "the picture draws them"
    );
    // The report from the folder: the same comparison, the table in the page.
    std::fs::remove_file(run.out.join("spread_vs_h.svg")).unwrap();
    let again = ok(&towspread(
        &["report", "res", "--measurements", "measured.csv"],
        &run.root,
    ));
    assert!(again.contains("model mean mm"), "{again}");
    let after: serde_json::Value =
        serde_json::from_str(&read(&run.out.join("summary.json"))).unwrap();
    assert_eq!(
        after["measurements"]["rows"],
        summary["measurements"]["rows"]
    );
    let svg = read(&run.out.join("spread_vs_h.svg"));
    assert!(svg.contains("measured (measured.csv)") && svg.contains("mean ± 1 sd of 3 seeds"));
    let html = read(&run.out.join("report.html"));
    assert!(
        html.contains("model sd mm (seeds)") && html.contains("untwisted"),
        "report"
    );
}

/// `run --shard I/N` and `merge`: two shards of an ensemble joined give
/// its table; a bad shard is refused with exit 2.
#[test]
fn shards_from_the_command_line() {
    let (run, _) = run_case(CASE, &["--seeds", "3", "--quiet", "--shard", "1/2"]);
    let root = &run.root;
    let second = towspread(
        &[
            "run",
            "case.toml",
            "--seeds",
            "3",
            "--quiet",
            "--shard",
            "2/2",
            "--out",
            "res2",
        ],
        root,
    );
    let text = ok(&second);
    assert!(text.contains("seed=2"), "{text}");
    assert!(!run.out.join("ensemble.csv").exists());
    let merged = ok(&towspread(
        &["merge", "all", "res", "res2", "--quiet"],
        root,
    ));
    assert!(merged.contains("spread mm (mean ± sd)"), "{merged}");
    let csv = read(&root.join("all/ensemble.csv"));
    assert_eq!(csv_column(&csv, "members"), [3.0, 3.0]);
    for bad in [
        vec!["merge", "none", "res"],
        vec!["run", "case.toml", "--shard", "3/2", "--out", "x"],
    ] {
        let o = towspread(&bad, root);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", bin::text(&o));
    }
    assert!(!root.join("none").exists() && !root.join("x").exists());
}
