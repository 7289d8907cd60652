//! The chain model run from a case file (`model.kind = "chains"`): its
//! files, its numbers against the 2D model and against the load, and a run
//! stopped after a height continuing to the results of one never stopped.

mod common;

use towspread::case::Case;
use towspread::io::checkpoint::Checkpoint;
use towspread::runner::{RunError, Runner};
use towspread::simulation::HeightResult;

/// 20 chains at h = 5 and 10 mm, strain tension with bundle clamps, over
/// the 2D equilibrium of each height; 100 µm segments over the bar.
fn case(extra: &[&str]) -> Case {
    let mut sets = vec![
        "model.kind=chains",
        "model.particles=20",
        "model.tension=strain",
        "model.clamp=bundle",
        "setup.heights_mm=[5, 10]",
        "solver.force_tolerance=1e-3",
        "chains.fine_segment_mm=0.1",
        "chains.sections_mm=[-20, 0.5]",
    ];
    sets.extend(extra);
    common::small_case(&sets)
}

/// The results of [`case`] with `extra`, run without plots, fields and
/// ParaView files.
fn run_quiet(extra: &[&str]) -> Vec<HeightResult> {
    let mut sets = vec![
        "output.plots=false",
        "output.fields=false",
        "output.vtk=false",
    ];
    sets.extend(extra);
    let tmp = tempfile::tempdir().unwrap();
    Runner::new(case(&sets), tmp.path(), None)
        .unwrap()
        .run()
        .unwrap()
}

/// One tension cycle at h = 10 mm over a rough bar (μ = 0.2), the pulls
/// at 100 mm/s, with `extra`.
fn one_cycle(extra: &[&str]) -> Vec<HeightResult> {
    let mut sets = vec![
        "setup.heights_mm=[10]",
        "model.bar_friction=0.2",
        "protocol.slide_speed_mm_per_s=100",
        "protocol.cycles=1",
        "chains.spacing=300",
    ];
    sets.extend(extra);
    run_quiet(&sets)
}

fn rows(path: &std::path::Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn a_chain_case_writes_its_files_and_ties_to_the_2d_model_and_the_load() {
    let tmp = tempfile::tempdir().unwrap();
    let results = Runner::new(case(&[]), tmp.path(), None)
        .unwrap()
        .run()
        .unwrap();
    let total_tension = 0.2 * 9.81;
    for r in &results {
        let c = r.chains.as_ref().expect("the chain model's numbers");
        assert_eq!((c.chains, c.start.as_str()), (20, "tow2d"));
        // The 2D measures are those of the chains' cross-section at the top.
        assert!((r.spread_mm - c.top_spread_mm).abs() < 1e-12, "{r:?}");
        // The strain law's tensions add up to the dead weight (the node
        // spacing carries the discrete bar's push along a chain: 3·10⁻⁴
        // of the tension measured, docs/chains.md §2.1).
        assert!(
            (c.tension_mean_n * 20.0 / total_tension - 1.0).abs() < 1e-3,
            "{c:?}"
        );
        // Frictionless: the clamps hold the weight on each side.
        for t in c.clamp_tension_n {
            assert!((t / total_tension - 1.0).abs() < 1e-3, "{c:?}");
        }
        // The bar carries the spans' pull, 2 T sin β, within the spread of
        // the chains' own wrap angles.
        let pull = 2.0 * total_tension * r.beta_deg.to_radians().sin();
        assert!(
            (c.bar_force_n / pull - 1.0).abs() < 0.03,
            "{} vs {pull}",
            c.bar_force_n
        );
        // Within 12 % of the 2D model it started from (−7 % measured at
        // h = 10 mm with 20 chains).
        let tow2d = c.tow2d_spread_mm.unwrap();
        assert!(
            (r.spread_mm / tow2d - 1.0).abs() < 0.12,
            "{} vs {tow2d}",
            r.spread_mm
        );
        assert!(r.converged, "{r:?}");

        let dir = tmp.path().join(format!("h_{}mm", r.h_mm));
        // The spread along z: every chain in every plane, widest at the top,
        // symmetric about it, the bundle's width at the side bars.
        let profile = rows(&dir.join("spread_along_z.csv"));
        assert!(profile.len() > 100 && profile.iter().all(|p| p[3] == 20.0));
        let top = profile.iter().find(|p| p[0] == 0.0).unwrap();
        assert!((top[1] - r.spread_mm).abs() < 1e-6);
        let widest = profile.iter().map(|p| p[1]).fold(0.0, f64::max);
        assert!(widest <= top[1] * 1.02, "{widest} vs {}", top[1]);
        let (first, last) = (&profile[0], profile.last().unwrap());
        assert!((first[0] + last[0]).abs() < 1e-9 && (first[1] / last[1] - 1.0).abs() < 0.01);
        assert!(first[1] < 0.5 * top[1], "{first:?}");
        // The sections: one row per filament bundle, the plane z = 0.5 mm
        // as wide as the profile says there.
        for name in ["section_z-20mm.csv", "section_z0.5mm.csv"] {
            assert_eq!(rows(&dir.join(name)).len(), 20, "{name}");
        }
        // The cross-section's 2D files, and the ParaView polylines.
        for name in [
            "particles.csv",
            "cross_section.svg",
            "fields.csv",
            "top_view.svg",
        ] {
            assert!(dir.join(name).is_file(), "{name}");
        }
        let vtp = std::fs::read_to_string(dir.join("chains.vtp")).unwrap();
        let segments = c.segments;
        assert!(
            vtp.contains(&format!("NumberOfLines=\"{segments}\"")),
            "segments"
        );
        assert!(vtp.contains("Name=\"tension\"") && vtp.contains("Name=\"curvature\""));
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["results"][1]["chains"]["chains"], 20);
    assert_eq!(summary["case"]["model"]["kind"], "chains");
}

#[test]
fn a_stopped_chain_run_resumes_to_the_results_of_an_unstopped_one() {
    let tmp = tempfile::tempdir().unwrap();
    let (whole, part) = (tmp.path().join("whole"), tmp.path().join("part"));
    let c = case(&[
        "output.plots=false",
        "output.vtk=false",
        "output.fields=false",
    ]);
    let expected = Runner::new(c.clone(), &whole, None).unwrap().run().unwrap();
    let stopped = Runner::new(c.clone(), &part, None)
        .unwrap()
        .stop_after_heights(Some(1))
        .run();
    assert!(
        matches!(stopped, Err(RunError::Interrupted(_))),
        "{stopped:?}"
    );
    // The checkpoint holds the 2D state the next height goes on from.
    let saved = Checkpoint::read(&part).unwrap().unwrap();
    assert_eq!(saved.results.len(), 1);
    let resumed = Runner::resume(c, &part, None).unwrap().run().unwrap();
    assert_eq!(common::untimed(&resumed), common::untimed(&expected));
    let file = |d: &std::path::Path| std::fs::read(d.join("h_10mm/particles.csv")).unwrap();
    assert_eq!(file(&part), file(&whole));
}

#[test]
fn chains_from_the_bundle_run_without_the_2d_relaxation() {
    let tmp = tempfile::tempdir().unwrap();
    let c = case(&[
        "chains.start=bundle",
        "setup.heights_mm=[10]",
        "output.plots=false",
        "output.fields=false",
        "solver.max_steps=20000",
    ]);
    let results = Runner::new(c, tmp.path(), None).unwrap().run().unwrap();
    let chains = results[0].chains.as_ref().unwrap();
    assert_eq!(chains.start, "bundle");
    assert!(chains.tow2d_spread_mm.is_none() && chains.tow2d_iterations.is_none());
    assert!(results[0].converged, "{:?}", results[0]);
    // It spreads from the bundle's width at the side bars (0.50 mm) to
    // 1.277 mm in 8000 iterations, less than from the 2D state (1.344 mm):
    // frictionless chains that cannot pass each other stop short.
    let profile = rows(&tmp.path().join("h_10mm/spread_along_z.csv"));
    assert!((profile[0][1] - 0.496).abs() < 0.005, "{:?}", profile[0]);
    assert!(
        (1.2..1.34).contains(&results[0].spread_mm),
        "{}",
        results[0].spread_mm
    );
}

#[test]
fn a_strain_tension_tow_converges_at_twenty_millimetres() {
    // Without the node spacing the uniform tension's nodes drift along
    // their chains and bunch at the tangent points: FIRE restarted every
    // ~20 iterations and the residual stalled at 10⁻² (40 000 iterations
    // at 50 µm). With it: converged within 30 000 (9 650 measured).
    let tmp = tempfile::tempdir().unwrap();
    let results = Runner::new(
        case(&["setup.heights_mm=[20]", "solver.max_steps=30000"]),
        tmp.path(),
        None,
    )
    .unwrap()
    .run()
    .unwrap();
    let r = &results[0];
    assert!(r.converged, "{r:?}");
    let c = r.chains.as_ref().unwrap();
    let tow2d = c.tow2d_spread_mm.unwrap();
    assert!(
        (r.spread_mm / tow2d - 1.0).abs() < 0.12,
        "{} vs {tow2d}",
        r.spread_mm
    );
}

#[test]
fn a_tension_cycle_slides_the_tow_both_ways_and_the_release_keeps_the_last_pull() {
    // One cycle at h = 10 mm over a rough bar (μ = 0.2), right pulled
    // first: each pull slides the tow over the bar towards its side, so
    // the last (the left) leaves the −z span e^{2μβ} times the +z one;
    // the release stops the bar and static friction holds what the pull
    // left (measured: 1.04280 against 1.04244; the release took no
    // iteration).
    let results = one_cycle(&["protocol.first=right", "solver.max_steps=200000"]);
    let r = &results[0];
    let labels: Vec<&str> = r.stages.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "chains at h = 10 mm",
            "chains at h = 10 mm, cycle 1: right pulled",
            "chains at h = 10 mm, cycle 1: left pulled",
            "chains at h = 10 mm, cycle 1: released",
        ]
    );
    assert!(r.converged && r.stages.iter().all(|s| s.converged), "{r:?}");
    let total: u64 = r.stages.iter().map(|s| s.iterations).sum();
    assert_eq!(r.iterations, total);
    let chains = r.chains.as_ref().unwrap();
    let [minus, plus] = chains.clamp_tension_n;
    let capstan = (2.0 * 0.2 * r.beta_deg.to_radians()).exp();
    eprintln!(
        "stages {:?}; T(−z)/T(+z) = {:.5} against e^(2μβ) = {capstan:.5}",
        r.stages,
        minus / plus
    );
    assert!(
        ((minus / plus).ln() / capstan.ln() - 1.0).abs() < 0.02,
        "{} against {capstan}",
        minus / plus
    );
    // The strain law still carries the weight: its mean along the chains
    // is the spans' (the wrap is 0.3 % of their length), and the top of
    // the bar carries a tension between the two spans'.
    let weight = 0.2 * 9.81;
    assert!(
        (0.5 * (minus + plus) / weight - 1.0).abs() < 1e-3,
        "{chains:?}"
    );
    assert!((plus..minus).contains(&(chains.tension_mean_n * 20.0)));
    let (pulled, released) = (&r.stages[2], &r.stages[3]);
    assert!(
        (released.spread_mm / pulled.spread_mm - 1.0).abs() < 1e-6,
        "{pulled:?} then {released:?}"
    );
    assert!((r.spread_mm - released.spread_mm).abs() < 1e-12);
}

#[test]
fn a_sized_tow_of_chains_spreads_less_and_finds_its_cohesion_force() {
    // The sizing's cohesion (s = 4) between the capsules of 50 chains at
    // h = 10 mm: the tow holds together, as the 2D one does (measured:
    // 3D 1.680 → 1.191 mm, 2D 1.763 → 1.137 mm), and F_a settles to a
    // force per unit length of the order of the bar's push per chain,
    // T/(N R) (2.29 against 13.1 N/m).
    let run = |s: &str| {
        let cohesion = format!("model.cohesion={s}");
        let r = run_quiet(&["model.particles=50", "setup.heights_mm=[10]", &cohesion]);
        r.into_iter().next().unwrap()
    };
    let (plain, sized) = (run("0"), run("4"));
    assert!(plain.converged && sized.converged);
    let (c0, c4) = (plain.chains.unwrap(), sized.chains.unwrap());
    eprintln!(
        "3D {} → {} mm, 2D {:?} → {:?} mm, F_a {:?} N/m",
        plain.spread_mm,
        sized.spread_mm,
        c0.tow2d_spread_mm,
        c4.tow2d_spread_mm,
        c4.cohesion_reference_n_per_m
    );
    assert!(c0.cohesion_reference_n_per_m.is_none());
    assert!(sized.spread_mm < 0.8 * plain.spread_mm);
    let tow2d = c4.tow2d_spread_mm.unwrap();
    assert!((sized.spread_mm / tow2d - 1.0).abs() < 0.1, "{tow2d}");
    let fa = c4.cohesion_reference_n_per_m.unwrap();
    let push = 0.2 * 9.81 / 50.0 / 3e-3;
    assert!(
        (0.05..1.0).contains(&(fa / push)),
        "F_a {fa} N/m, T/(N R) {push}"
    );
}

#[test]
fn a_tension_cycle_whose_pull_stops_short_is_not_converged() {
    // The pulls need ~30 000 iterations here: cut at 3 000, the height is
    // not converged even where its release is.
    let r = one_cycle(&["solver.max_steps=3000"]);
    let stages = &r[0].stages;
    assert_eq!(stages.len(), 4);
    assert!(!stages[1].converged, "{stages:?}");
    assert!(!r[0].converged, "{:?}", r[0]);
}

/// A twisted clamp through the runner lays helices into the round
/// bundle: the cross-section at z = −80 mm, as laid (one FIRE iteration),
/// is the top one turned by 2π t (σ − L₀/2), σ its station along the
/// centre line, not the 2D clamp rotation.
#[test]
fn a_twisted_case_lays_helices_from_the_bundle() {
    let tmp = tempfile::tempdir().unwrap();
    let twist = 30.4;
    let rate = format!("model.twist_per_m={twist}");
    let case = case(&[
        "model.clamp=twisted",
        &rate,
        "chains.start=bundle",
        "chains.contacts=everywhere",
        "setup.heights_mm=[10]",
        "chains.sections_mm=[0, -80]",
        "solver.max_steps=1",
        "output.plots=false",
        "output.fields=false",
        "output.vtk=false",
    ]);
    let g = towspread::geometry::BarGeometry::new(
        case.setup.clamp_distance_mm * 1e-3,
        case.setup.bar_radius_mm * 1e-3,
        10e-3,
    )
    .unwrap();
    Runner::new(case, tmp.path(), None).unwrap().run().unwrap();
    let section = |name: &str| rows(&tmp.path().join("h_10mm").join(name));
    let (top, low) = (section("section_z0mm.csv"), section("section_z-80mm.csv"));
    assert_eq!((top.len(), low.len()), (20, 20));
    // The station of z = −80 mm on the left span (from the notch at −z_c
    // to the tangent point at −R sin β), and the half length L₀/2.
    let (zc, r_sin_beta) = (g.clamp_distance, g.bar_radius * g.beta.sin());
    let sigma = (-80e-3 + zc) / (zc - r_sin_beta) * g.free_length;
    let half = g.free_length + g.beta * g.bar_radius;
    let expected = std::f64::consts::TAU * twist * (sigma - half);
    let wrap = |a: f64| a - std::f64::consts::TAU * (a / std::f64::consts::TAU).round();
    let angles = |rows: &[Vec<f64>]| -> Vec<(f64, f64)> {
        let n = rows.len() as f64;
        let (cx, cy) = (
            rows.iter().map(|r| r[0]).sum::<f64>() / n,
            rows.iter().map(|r| r[1]).sum::<f64>() / n,
        );
        rows.iter()
            .map(|r| ((r[1] - cy).atan2(r[0] - cx), (r[0] - cx).hypot(r[1] - cy)))
            .collect()
    };
    let (at_top, at_low) = (angles(&top), angles(&low));
    // The radius, mm.
    let a = top[0][2] * 1e-3;
    let mut checked = 0;
    for ((t, off), (l, _)) in at_top.iter().zip(&at_low) {
        // Chains well off the axis (whose angle is well defined).
        if *off < 3.0 * a {
            continue;
        }
        checked += 1;
        let turn = wrap(l - t - expected);
        assert!(turn.abs() < 0.05, "turned {turn} rad from the helix");
    }
    assert!(checked >= 10, "{checked} chains off the axis");
    // Far from the untwisted tow's turn (none).
    assert!(wrap(expected).abs() > 0.5, "{expected}");
}

/// A tow of 20 chains over two identical bars in mirror positions
/// (z = ∓30 mm, both under the tow, their tops 10 mm over the notches):
/// it spreads alike on both (to a chain's diameter), each bar pushes with the capstan's
/// 2 T sin(θ/2) of its wrap θ (no friction: one tension T), and the
/// summary and `bars.csv` list both.
#[test]
fn a_tow_over_two_mirror_bars_spreads_alike_on_both_and_pushes_by_its_wrap() {
    let tmp = tempfile::tempdir().unwrap();
    let case = case(&[
        "bars=[{z_mm=-30}, {z_mm=30}]",
        "chains.start=bundle",
        "chains.contacts=everywhere",
        "setup.heights_mm=[10]",
        "output.plots=false",
        "output.fields=false",
        "output.vtk=false",
    ]);
    let tension = case.setup.weight_g * 1e-3 * towspread::math::G;
    let results = Runner::new(case, tmp.path(), None).unwrap().run().unwrap();
    let r = &results[0];
    assert!(r.converged, "{r:?}");
    assert_eq!(r.h_mm, 10.0);
    let bars = &r.chains.as_ref().unwrap().bars;
    assert_eq!(bars.len(), 2);
    let (a, b) = (&bars[0], &bars[1]);
    assert!((a.z_mm + b.z_mm).abs() < 1e-12 && (a.wrap_deg - b.wrap_deg).abs() < 1e-9);
    // A pile of chains has many equilibria: the mirror image of the
    // relaxation's path is one, but rounding lets a chain at one bar roll
    // where its image did not, so the two spreads agree to a chain's
    // diameter, not to the bit (the pushes, set by the wraps, to 10⁻⁴).
    let diameter = 2.0 * 3.495e-3 * (3000.0f64 / 20.0).sqrt();
    assert!(
        (a.spread_mm - b.spread_mm).abs() < diameter,
        "{} vs {} mm",
        a.spread_mm,
        b.spread_mm
    );
    assert!((a.force_n / b.force_n - 1.0).abs() < 1e-4, "{a:?} {b:?}");
    // Wider than the round bundle (0.50 mm for 20 chains) on both.
    assert!(a.spread_mm > 0.8, "{a:?}");
    for bar in bars {
        let capstan = 2.0 * tension * (0.5 * bar.wrap_deg.to_radians()).sin();
        assert!(
            (bar.force_n / capstan - 1.0).abs() < 0.03,
            "{} N vs 2 T sin(θ/2) = {capstan} N",
            bar.force_n
        );
    }
    // The height's result is the first (main) bar's.
    assert!((r.spread_mm - a.spread_mm).abs() < 1e-9);
    let dir = tmp.path().join("h_10mm");
    let csv = std::fs::read_to_string(dir.join("bars.csv")).unwrap();
    let second: Vec<&str> = csv.lines().nth(2).unwrap().split(',').collect();
    assert_eq!(&second[..3], ["1", "30.000000", "below"]);
    assert!((second[6].parse::<f64>().unwrap() - b.spread_mm).abs() < 1e-6);
    // Each bar's cross-section in its own frame: on its surface (y ≥ a).
    for k in 0..2 {
        let section = rows(&dir.join(format!("section_bar{k}.csv")));
        assert_eq!(section.len(), 20);
        let lowest = section
            .iter()
            .map(|r| r[1] - r[2] * 1e-3)
            .fold(f64::INFINITY, f64::min);
        assert!(lowest.abs() < 2e-3, "lowest chain {lowest} mm off bar {k}");
    }
}
