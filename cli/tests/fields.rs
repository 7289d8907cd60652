//! `run` writes the continuum fields: `fields.csv` and `cg.csv` per height
//! and their statistics in `summary.json` (the fields themselves are
//! tested in the library's tests/fields.rs).

use towspread::math::Real;

fn towspread(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_towspread"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("runs towspread")
}

/// `run` writes `fields.csv` and `cg.csv` per height and the statistics in
/// `summary.json`; missing values are empty CSV fields (never NaN) and the
/// CSV agrees with the library; `output.fields = false` turns it all off.
#[test]
fn run_writes_the_field_files() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("res");
    let base = [
        "run",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "model.particles=60",
        "--set",
        "setup.heights_mm=[5, 10]",
    ];
    let o = towspread(&base, tmp.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("h_10mm/fields.csv")).unwrap();
    assert!(!text.to_lowercase().contains("nan") && !text.contains("inf"));
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(header.len(), 19);
    assert_eq!(&header[..3], ["id", "x_mm", "y_mm"]);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), 60);
    let (mut ok, mut missing) = (0, 0);
    for r in &rows {
        let p = &r[col("p_mpa")];
        if &r[col("cell")] == "ok" {
            ok += 1;
            let s1: Real = r[col("s1_mpa")].parse().unwrap();
            let s2: Real = r[col("s2_mpa")].parse().unwrap();
            let p: Real = p.parse().unwrap();
            assert!((p + 0.5 * (s1 + s2)).abs() < 1e-5 * p.abs().max(1e-6));
            let nu: Real = r[col("nu")].parse().unwrap();
            assert!(nu > 0.5 && nu < 1.0, "ν = {nu}");
        } else {
            missing += 1;
            assert!(p.is_empty() && r[col("nu")].is_empty() && r[col("cell_area_um2")].is_empty());
        }
    }
    assert!(ok > 10 && missing > 5, "{ok} ok, {missing} missing");
    let cg = std::fs::read_to_string(out.join("h_5mm/cg.csv")).unwrap();
    assert!(cg.starts_with("x_mm,y_mm,nu,sxx_mpa,syy_mpa,txy_mpa,s1_mpa,s2_mpa,p_mpa\n"));
    assert!(cg.lines().count() > 1000 && !cg.to_lowercase().contains("nan"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for r in summary["results"].as_array().unwrap() {
        let f = &r["fields"];
        if r["h_mm"] == 10.0 {
            assert_eq!(f["cells_ok"].as_u64().unwrap() as usize, ok);
        }
        for key in [
            "pressure_mean_mpa",
            "pressure_max_mpa",
            "pressure_cv",
            "seconds",
        ] {
            assert!(f[key].as_f64().unwrap() > 0.0, "{key}: {f}");
        }
        assert!(f["max_pressure_at"]["x_mm"].is_number());
        assert!(f["bar_check"]["ratio"].as_f64().unwrap() > 0.5);
        let hist = &f["force_distribution"];
        let counted: u64 = hist["counts"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_u64().unwrap())
            .sum::<u64>()
            + hist["above"].as_u64().unwrap();
        assert_eq!(counted, hist["contacts"].as_u64().unwrap());
    }

    // Off.
    let out2 = tmp.path().join("off");
    let mut args = base.to_vec();
    args[3] = out2.to_str().unwrap();
    args.extend(["--set", "output.fields=false"]);
    let o = towspread(&args, tmp.path());
    assert!(o.status.success());
    assert!(!out2.join("h_5mm/fields.csv").exists() && !out2.join("h_5mm/cg.csv").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("summary.json")).unwrap()).unwrap();
    for r in summary["results"].as_array().unwrap() {
        assert!(r.get("fields").is_none(), "no field statistics when off");
    }
    assert_eq!(summary["case"]["output"]["fields"], false);
}
