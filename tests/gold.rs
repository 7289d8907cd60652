//! Regression gold files: small cases whose final state (positions, net
//! static forces, tensions, contacts per particle, in filament order) is
//! stored in `tests/gold/<name>.csv` and compared to tight tolerances.
//!
//! Tolerances (a run is deterministic to the bit on one machine, whatever
//! the thread count; these leave room for another compiler or CPU only):
//! - positions: |Δx|, |Δy| ≤ 1e-9 · ⟨a⟩ (mean particle radius);
//! - radii and tensions: relative 1e-12 and 1e-9;
//! - net forces: |ΔF| ≤ 1e-6 · the mean external load per particle (a
//!   position change of 1e-9 ⟨a⟩ moves a contact force by k · 1e-9 ⟨a⟩,
//!   about 1e-6 of that load at the stiffness the solver picks);
//! - contact counts: equal.
//!
//! After a deliberate change of the physics, regenerate them with
//!
//! ```text
//! GOLD_UPDATE=1 cargo test --release --test gold
//! ```
//!
//! and commit the new files with the reason in the message.

use std::path::PathBuf;

use towspread::case::Case;
use towspread::simulation::Simulation;

struct Gold {
    name: &'static str,
    sets: &'static [&'static str],
}

const GOLDS: [Gold; 4] = [
    Gold {
        name: "constant_point_n60",
        sets: &[
            "model.particles=60",
            "setup.heights_mm=[10]",
            "solver.method=fire",
        ],
    },
    Gold {
        name: "constant_point_n60_one_stage",
        sets: &[
            "model.particles=60",
            "setup.heights_mm=[10]",
            "solver.method=fire",
            "solver.fire_soft_start=1",
        ],
    },
    Gold {
        name: "strain_bundle_n80",
        sets: &[
            "model.particles=80",
            "setup.heights_mm=[10]",
            "solver.method=fire",
            "model.tension=strain",
            "model.extra_length_mm=300",
            "model.clamp=bundle",
        ],
    },
    Gold {
        name: "bidisperse_cohesion_n100",
        sets: &[
            "model.particles=100",
            "setup.heights_mm=[20]",
            "solver.method=fire",
            "tow.distribution=bidisperse",
            "tow.size_ratio=0.8",
            "tow.small_fraction=0.4",
            "model.cohesion=0.5",
        ],
    },
];

const HEADER: &str = "x_m,y_m,radius_m,fx_n,fy_n,tension_n,contacts";

/// Run a gold case; the rows (in filament order) and (⟨a⟩, reference load).
fn run(g: &Gold) -> (Vec<[f64; 7]>, f64, f64, String) {
    let sets: Vec<String> = g.sets.iter().map(|s| s.to_string()).collect();
    let case = Case::default_case(&sets).unwrap();
    let mut sim = Simulation::new(case.spec()).unwrap();
    let results = sim.run().unwrap();
    let last = results.last().unwrap();
    assert!(last.converged, "{}: the gold case must converge", g.name);
    let h = *sim.spec.heights.last().unwrap();
    let rows: Vec<[f64; 7]> = sim
        .records(h)
        .unwrap()
        .iter()
        .map(|r| {
            [
                r.x,
                r.y,
                r.radius,
                r.fx,
                r.fy,
                r.tension,
                f64::from(r.contacts),
            ]
        })
        .collect();
    let mean_radius = rows.iter().map(|r| r[2]).sum::<f64>() / rows.len() as f64;
    let comment = format!(
        "# {}: --set {}; {} iterations, spread {} mm",
        g.name,
        g.sets.join(" --set "),
        last.iterations,
        last.spread_mm
    );
    (rows, mean_radius, last.balance.mean_load_n, comment)
}

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/gold")
        .join(format!("{name}.csv"))
}

fn read(name: &str) -> Vec<[f64; 7]> {
    let p = path(name);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; create it with GOLD_UPDATE=1 cargo test --release --test gold",
            p.display()
        )
    });
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(lines.next(), Some(HEADER), "{}", p.display());
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            v.try_into().unwrap()
        })
        .collect()
}

#[test]
fn final_states_match_the_gold_files() {
    let update = std::env::var_os("GOLD_UPDATE").is_some();
    for g in &GOLDS {
        let (rows, mean_radius, load, comment) = run(g);
        if update {
            // Rust prints the shortest decimal that parses back to the same f64.
            let mut text = format!("{comment}\n{HEADER}\n");
            for r in &rows {
                let cells: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
                text.push_str(&cells.join(","));
                text.push('\n');
            }
            std::fs::create_dir_all(path(g.name).parent().unwrap()).unwrap();
            std::fs::write(path(g.name), text).unwrap();
            eprintln!("wrote {}", path(g.name).display());
            continue;
        }
        let gold = read(g.name);
        if let Err(e) = compare(g.name, &rows, &gold, mean_radius, load) {
            panic!("{e}");
        }
    }
}

/// |a − b| ≤ tol (false for NaN).
fn within(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Ok if `rows` match `gold` to the tolerances of the module comment.
fn compare(
    name: &str,
    rows: &[[f64; 7]],
    gold: &[[f64; 7]],
    mean_radius: f64,
    load: f64,
) -> Result<(), String> {
    if rows.len() != gold.len() {
        return Err(format!(
            "{name}: {} particles, gold {}",
            rows.len(),
            gold.len()
        ));
    }
    for (i, (r, w)) in rows.iter().zip(gold).enumerate() {
        let what = |c: &str| Err(format!("{name} particle {i} {c}: {r:?} vs gold {w:?}"));
        if (0..2).any(|c| !within(r[c], w[c], 1e-9 * mean_radius)) {
            return what("position");
        }
        if !within(r[2], w[2], 1e-12 * w[2]) {
            return what("radius");
        }
        if (3..5).any(|c| !within(r[c], w[c], 1e-6 * load)) {
            return what("force");
        }
        if !within(r[5], w[5], 1e-9 * w[5].abs().max(1e-30)) {
            return what("tension");
        }
        if r[6] != w[6] {
            return what("contacts");
        }
    }
    Ok(())
}

/// The comparison is not vacuous: the gold state passes against itself,
/// and one coordinate nudged by 1e-8 ⟨a⟩, or one force by 1e-5 of the
/// load, fails it.
#[test]
fn the_tolerances_catch_a_small_change() {
    for g in &GOLDS {
        let gold = read(g.name);
        assert!(gold.len() >= 60);
        assert!(
            gold.iter()
                .all(|r| r.iter().all(|v| v.is_finite()) && r[1] > 0.0)
        );
        let mean_radius = gold.iter().map(|r| r[2]).sum::<f64>() / gold.len() as f64;
        let load = 1e-2;
        assert!(compare(g.name, &gold, &gold, mean_radius, load).is_ok());
        let mut nudged = gold.clone();
        nudged[7][0] += 1e-8 * mean_radius;
        assert!(compare(g.name, &nudged, &gold, mean_radius, load).is_err());
        let mut nudged = gold.clone();
        nudged[3][4] += 1e-5 * load;
        assert!(compare(g.name, &nudged, &gold, mean_radius, load).is_err());
        let mut nudged = gold.clone();
        nudged[5][6] += 1.0;
        assert!(compare(g.name, &nudged, &gold, mean_radius, load).is_err());
    }
}
