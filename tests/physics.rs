//! Physics checks against analytic results and invariants (docs/model.md §4–§6).

mod common;

use common::{on_threads, small_case};
use towspread::case::Case;
use towspread::force::ContactLaw;
use towspread::force::ForceField;
use towspread::force::contact::LinearSpringDashpot;
use towspread::force::law::Tangential;
use towspread::force::tension::{ClampPlacement, TensionModel};
use towspread::models::tow2d::TowModel;
use towspread::neighbor::VerletList;
use towspread::observables;
use towspread::particles::Particles;
use towspread::simulation::Simulation;
use towspread::solver::DampedDynamics;

/// Two disks collide head-on, no bar, no tension, no virtual damping: the
/// contact lasts t_c = π/ω (eq. 4.7–4.8) and the rebound speed ratio is
/// ε = exp(−γ t_c / 2 m_ij) (eq. 4.5).
#[test]
fn two_disk_impact_matches_contact_time_and_restitution() {
    for (m1, m2, gamma) in [(1.0, 1.0, 4.0), (1.0, 3.0, 1.0), (2.0, 2.0, 0.0)] {
        let k = 1.0e4;
        let law = LinearSpringDashpot {
            stiffness: k,
            damping: gamma,
        };
        let reduced = m1 * m2 / (m1 + m2);
        let t_c = law.contact_time(reduced);
        let eps = law.restitution(reduced);
        let mut field = ForceField::new(
            ContactLaw::spring_dashpot(law),
            ContactLaw::spring_dashpot(law),
            TensionModel::Constant { total: 0.0 },
            ClampPlacement::new(-1.0, 1.0),
            0.0,
        );
        let v0 = 0.1;
        let mut p = Particles::new(
            vec![-1.02, 1.02],
            vec![10.0, 10.0],
            vec![1.0, 1.0],
            vec![m1, m2],
        );
        p.vx = vec![v0, -v0];
        let dt = t_c / 2000.0;
        let stepper = DampedDynamics {
            time_step: dt,
            energy_tolerance: 0.0,
            window: 1,
            max_steps: u64::MAX,
        };
        let mut list = VerletList::new(0.5);
        list.rebuild(&mut p);
        field.compute(&mut p, &list);
        let (mut start, mut end) = (None, None);
        let mut t = 0.0;
        let overlap = |p: &Particles| 2.0 - (p.x[1] - p.x[0]).abs();
        let mut prev = overlap(&p);
        for _ in 0..200_000 {
            stepper.step::<_, 2>(&mut TowModel::new(&mut field, &mut p, &mut list));
            t += dt;
            let now = overlap(&p);
            // Interpolate the crossing times of δ = 0.
            if prev <= 0.0 && now > 0.0 && start.is_none() {
                start = Some(t - dt * now / (now - prev));
            }
            if prev > 0.0 && now <= 0.0 && start.is_some() {
                end = Some(t - dt * now / (now - prev));
                break;
            }
            prev = now;
        }
        let duration = end.expect("contact ended") - start.expect("contact started");
        assert!(
            (duration - t_c).abs() < 0.01 * t_c,
            "contact time {duration} vs {t_c}"
        );
        let rebound = (p.vx[1] - p.vx[0]) / (2.0 * v0);
        assert!(
            (rebound - eps).abs() < 0.01 * eps.max(0.01),
            "restitution {rebound} vs {eps} (γ = {gamma})"
        );
    }
}

/// At equilibrium the bar carries what the tension pulls down, and the
/// x-forces cancel: Σ F_wall,y = −Σ F_tension,y and Σ F_x = 0, to the
/// solver's tolerance (N particles × tolerance × mean load at most).
#[test]
fn equilibrium_balances_bar_reaction_and_tension() {
    for method in ["fire", "damped"] {
        let case = small_case(&[&format!("solver.method={method}")]);
        let mut sim = Simulation::new(case.spec()).unwrap();
        let results = sim.run().unwrap();
        let r = &results[0];
        assert!(r.converged, "{method} converged");
        let b = &r.balance;
        let total_load = b.mean_load_n * 100.0;
        let bound = r.max_residual * total_load;
        assert!(b.bar_reaction_n > 0.0 && b.tension_y_n < 0.0);
        assert!(
            (b.bar_reaction_n + b.tension_y_n).abs() <= bound,
            "{method}: bar {} vs tension {} (bound {bound})",
            b.bar_reaction_n,
            b.tension_y_n
        );
        assert!(b.net_x_n.abs() <= bound, "{method}: net x {}", b.net_x_n);
        // And the bound is tight: well below 1 % of the load.
        assert!(
            bound < 0.01 * b.bar_reaction_n,
            "{method}: residual bound {bound} vs {}",
            b.bar_reaction_n
        );
        if method == "fire" {
            assert!(r.max_residual < 1e-4);
        }
    }
}

/// The same case and seed give bit-identical states; scaling every mass by
/// a power of two (which scales Δt exactly) changes no bit either: the
/// answer does not depend on the fictitious masses (docs/model.md §5).
#[test]
fn same_seed_is_bit_identical_and_mass_does_not_matter() {
    let run = |mass_scale: f64, method: &str| {
        let case = small_case(&[&format!("solver.method={method}")]);
        let mut spec = case.spec();
        spec.solver.mass_scale = mass_scale;
        let mut sim = Simulation::new(spec).unwrap();
        let r = sim.run().unwrap();
        let order = sim.particles.order_by_id();
        let xs: Vec<f64> = order.iter().map(|&i| sim.particles.x[i]).collect();
        let ys: Vec<f64> = order.iter().map(|&i| sim.particles.y[i]).collect();
        (xs, ys, r[0].iterations, r[0].spread_mm)
    };
    for method in ["fire", "damped"] {
        let a = run(1.0, method);
        let b = run(1.0, method);
        assert_eq!(a, b, "{method}: same seed, same bits");
        let c = run(4.0, method);
        assert_eq!(a.2, c.2, "{method}: iterations independent of mass");
        assert_eq!(a.0, c.0, "{method}: x independent of mass");
        assert_eq!(a.1, c.1, "{method}: y independent of mass");
    }
}

/// Halving the overlap target changes the spread little at the real
/// resolution; here on a small case as a guard (the full measurement is in
/// the notes).
#[test]
fn stiffness_changes_the_spread_little() {
    let spread = |ov: &str| {
        let mut sim =
            Simulation::new(small_case(&[&format!("solver.max_overlap={ov}")]).spec()).unwrap();
        sim.run().unwrap()[0].spread_mm
    };
    let (a, b) = (spread("0.005"), spread("0.0025"));
    assert!((a - b).abs() / a < 0.03, "{a} vs {b}");
}

/// The measured overlaps stay near the target the stiffness was chosen for.
#[test]
fn overlaps_stay_near_the_target() {
    let mut sim = Simulation::new(small_case(&["setup.heights_mm=[5, 30]"]).spec()).unwrap();
    for r in sim.run().unwrap() {
        assert!(
            r.max_overlap < 0.0075 && r.max_overlap > 0.0005,
            "h = {}: max overlap {}",
            r.h_mm,
            r.max_overlap
        );
    }
}

/// The default case: spread grows with h and lies between 0.6× and 1.1×
/// Wilson at every height, with both solvers' states reported.
#[test]
fn default_case_grows_with_height_and_brackets_wilson() {
    let case = Case::default_case(&["output.history=false".into()]).unwrap();
    let mut sim = Simulation::new(case.spec()).unwrap();
    let results = sim.run().unwrap();
    assert_eq!(results.len(), 4);
    for w in results.windows(2) {
        assert!(
            w[1].spread_mm > w[0].spread_mm,
            "{} then {}",
            w[0].spread_mm,
            w[1].spread_mm
        );
    }
    for r in &results {
        assert!(r.converged);
        let ratio = r.spread_mm / r.wilson_mm;
        assert!(
            (0.6..=1.1).contains(&ratio),
            "h = {}: spread/Wilson = {ratio}",
            r.h_mm
        );
        assert!(
            r.max_overlap < 0.0075,
            "h = {}: overlap {}",
            r.h_mm,
            r.max_overlap
        );
    }
    // The particle radius of table 4.2 and a hexagonal bundle's order.
    assert!((observables::mean_radius(&sim.particles) - 8.561e-6).abs() < 1e-9);
}

/// The parallel force loop adds per-chunk buffers in a fixed order, so the
/// state is bit-identical whatever the number of threads (here a system of
/// four chunks on 1, 2 and 3 threads).
#[test]
fn thread_count_does_not_change_a_bit() {
    let run = |threads: usize| {
        on_threads(threads, || {
            let (mut sim, mut field, stepper) = towspread::bench::synthetic_pile(6400);
            assert_eq!(
                {
                    sim.list.rebuild(&mut sim.particles);
                    sim.list.chunks().len()
                },
                4
            );
            field.compute(&mut sim.particles, &sim.list);
            for _ in 0..300 {
                stepper.step::<_, 2>(&mut TowModel::new(
                    &mut field,
                    &mut sim.particles,
                    &mut sim.list,
                ));
            }
            let o = sim.particles.order_by_id();
            let x: Vec<f64> = o.iter().map(|&i| sim.particles.x[i]).collect();
            let fy: Vec<f64> = o.iter().map(|&i| sim.particles.fy[i]).collect();
            (x, fy)
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // The spinning helper team (three helpers for four chunks, the first
    // team of this test binary; `team::tests` use one): the same bits,
    // whichever thread takes which chunk.
    towspread::team::enable(true, 3);
    assert!(towspread::team::enabled());
    let teamed = run(2);
    towspread::team::enable(false, 0);
    assert_eq!(one, teamed, "with the helper team");
}

/// The strain model's per-particle passes run on the engine's chunks in
/// parallel: its tensions and ΔL are the same bits for any thread count,
/// and those of the serial definition (lengths, stiffnesses, exact solve)
/// at the first evaluation, within round-off of it at the next.
#[test]
fn strain_tensions_do_not_depend_on_the_thread_count() {
    use rand::{RngExt, SeedableRng};
    use towspread::force::tension::{StrainScratch, StrainTension, solve_extension};
    let n = 6400;
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    let mut p = Particles::new(
        (0..n).map(|_| rng.random_range(-1e-3..1e-3)).collect(),
        (0..n).map(|_| rng.random_range(0.0..0.2e-3)).collect(),
        (0..n).map(|_| rng.random_range(3.0e-6..4.0e-6)).collect(),
        vec![1.0; n],
    );
    for i in 0..n {
        p.clamp_left_x[i] = rng.random_range(-0.2e-3..0.2e-3);
        p.clamp_left_y[i] = rng.random_range(-0.2e-3..0.2e-3);
        p.clamp_right_x[i] = -p.clamp_left_y[i];
        p.clamp_right_y[i] = p.clamp_left_x[i];
    }
    let strain = StrainTension {
        total: 1.962,
        modulus: 230e9,
        extra_length: 0.3,
        beta: 0.1,
        bar_radius: 3e-3,
        reference_length: 2.0 * (0.0962 + 0.1 * 3e-3),
    };
    let model = TensionModel::Strain(strain);
    let clamp = ClampPlacement::new(-10e-3, 0.0962);
    let run = |threads: usize| {
        let mut q = p.clone();
        let ext = on_threads(threads, || {
            let mut ext = f64::NAN;
            model.update(&mut q, &clamp, &mut ext, &mut StrainScratch::default());
            ext
        });
        (
            ext.to_bits(),
            q.tension.iter().map(|t| t.to_bits()).collect::<Vec<_>>(),
        )
    };
    let lengths = strain.lengths(&p, &clamp);
    let s: Vec<f64> = lengths
        .iter()
        .map(|l| l - strain.reference_length)
        .collect();
    let c: Vec<f64> = p.radius.iter().map(|&a| strain.stiffness(a)).collect();
    let ext = solve_extension(&s, &c, strain.total, f64::NAN);
    let serial: Vec<u64> = (0..n)
        .map(|i| (c[i] * (s[i] + ext).max(0.0)).to_bits())
        .collect();
    let one = run(1);
    assert_eq!(one, (ext.to_bits(), serial));
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
    // A second evaluation after a small move starts from the first ΔL:
    // the chunks' Newton step (combined in chunk order) gives the same
    // bits for any thread count and the exact ΔL to round-off.
    let moved = |q: &mut Particles| {
        for i in 0..n {
            q.x[i] += 1e-9 * ((i % 7) as f64 - 3.0);
            q.y[i] -= 2e-9 * ((i % 5) as f64 - 2.0);
        }
    };
    let again = |threads: usize| {
        let mut q = p.clone();
        on_threads(threads, || {
            let mut ext = f64::NAN;
            let mut scratch = StrainScratch::default();
            model.update(&mut q, &clamp, &mut ext, &mut scratch);
            moved(&mut q);
            model.update(&mut q, &clamp, &mut ext, &mut scratch);
            ext
        })
        .to_bits()
    };
    let second = again(1);
    assert_eq!(second, again(2));
    assert_eq!(second, again(3));
    let mut q = p.clone();
    moved(&mut q);
    let s: Vec<f64> = strain
        .lengths(&q, &clamp)
        .iter()
        .map(|l| l - strain.reference_length)
        .collect();
    let exact = solve_extension(&s, &c, strain.total, f64::NAN);
    let second = f64::from_bits(second);
    assert!(
        (second - exact).abs() <= 1e-12 * exact.abs(),
        "{second} vs {exact}"
    );
}

/// Coulomb friction on the bar (§4.3.6): one particle pressed onto the bar
/// by the tension, pulled sideways by a clamp offset X (lateral / normal
/// force ≈ X / h), holds still below μ and slides above it.
#[test]
fn bar_friction_holds_below_mu_n_and_slides_above() {
    use towspread::force::WallFriction;
    let slide = |lateral_ratio: f64| {
        let k = 3e5;
        let m = 4e-7;
        let law = LinearSpringDashpot {
            stiffness: k,
            damping: 2.0 * 0.2 * (k * m).sqrt(),
        };
        let h = 10e-3;
        let z = 96e-3;
        let mut field = ForceField::new(
            ContactLaw::spring_dashpot(law),
            ContactLaw::spring_dashpot(law),
            TensionModel::Constant { total: 2e-3 },
            ClampPlacement::new(-h, z),
            0.0,
        );
        let t_c = law.contact_time(m);
        let dt = t_c / 50.0;
        field.wall.tangential = Tangential::ThesisClip(WallFriction {
            coefficient: 0.1,
            time_step: dt,
        });
        let a = 8.56e-6;
        let mut p = Particles::new(vec![0.0], vec![a], vec![a], vec![m]);
        // Both clamp points shifted by X: lateral pull 2T X/d, normal ≈ 2T h/d.
        p.clamp_left_x = vec![lateral_ratio * h];
        p.clamp_right_x = vec![lateral_ratio * h];
        let stepper = DampedDynamics {
            time_step: dt,
            energy_tolerance: 0.0,
            window: 1,
            max_steps: u64::MAX,
        };
        let mut list = VerletList::new(0.3 * a);
        list.rebuild(&mut p);
        field.update_tension(&mut p);
        assert_eq!(p.tension, vec![2e-3]);
        field.compute(&mut p, &list);
        assert!(p.fx[0] > 0.0 && p.fy[0] < 0.0, "pulled sideways and down");
        // Settle onto the bar (the first steps, before the normal force
        // builds up, let it drift a little), then watch it.
        for _ in 0..10_000 {
            stepper.step::<_, 2>(&mut TowModel::new(&mut field, &mut p, &mut list));
        }
        let x0 = p.x[0];
        for _ in 0..10_000 {
            stepper.step::<_, 2>(&mut TowModel::new(&mut field, &mut p, &mut list));
        }
        (x0 / a, (p.x[0] - x0) / a)
    };
    for ratio in [0.05, 0.095] {
        let (settled, moved) = slide(ratio);
        assert!(
            settled.abs() < 1e-4,
            "{ratio}: drift while settling {settled} radii"
        );
        assert!(
            moved.abs() < 1e-12,
            "lateral {ratio} N_n < μ N: moved {moved} radii"
        );
    }
    for ratio in [0.11, 0.2] {
        let (_, moved) = slide(ratio);
        assert!(
            moved > 0.1,
            "lateral {ratio} N_n > μ N: moved only {moved} radii"
        );
    }
}

/// Damped dynamics and FIRE only remove energy: the mechanical energy
/// (kinetic + elastic + cohesion + the tension's potential, less the strain
/// model's non-conservative wrap work) never rises above its lowest value
/// by more than a few per cent of the vibrational energy (docs/model.md §6,
/// [`towspread::solver::EnergyWatch`]; measured peaks 0 – 0.017). Checked
/// every 16 iterations of every stage on each force model; the divergence
/// guard stops a run at 0.5 (the unstable-step test in
/// `tests/reliability.rs` shows it growing to 1 – 75 there).
#[test]
fn the_mechanical_energy_never_grows_in_a_stable_relaxation() {
    let models: [&[&str]; 6] = [
        &["solver.method=damped"],
        &["solver.method=fire"],
        &["model.tension=\"strain\"", "model.clamp=\"bundle\""],
        &[
            "model.tension=\"strain\"",
            "model.clamp=\"randomized\"",
            "solver.method=damped",
        ],
        &["model.cohesion=0.5", "tow.distribution=\"normal\""],
        &[
            "model.wall_friction=0.3",
            "solver.method=damped",
            "solver.settle_height_mm=3",
            "solver.virtual_damping=0",
        ],
    ];
    for sets in models {
        let mut sets = sets.to_vec();
        sets.extend(["model.particles=60", "setup.heights_mm=[5, 20]"]);
        let mut spec = small_case(&sets).spec();
        spec.solver.guard_every = 16;
        let mut sim = Simulation::new(spec).unwrap();
        let mut peaks = vec![sim.settle().unwrap().energy_peak];
        for k in 0..2 {
            peaks.push(sim.run_height(k).unwrap().energy_peak);
        }
        for (stage, peak) in peaks.iter().enumerate() {
            assert!(
                *peak < 0.05,
                "{sets:?}, stage {stage}: the energy rose by {peak} of the vibrational energy"
            );
        }
    }
}

/// FIRE's soft start (solver/fire.rs, docs/performance.md): the first
/// stage's soft contacts leave no trace in the end state — it balances the
/// real contacts to the tolerance, with the real contacts' overlaps (the
/// soft ones are 8 times deeper) — it saves iterations, and it lands near
/// the one-stage spread. Cohesion keeps one stage: the same bits.
/// A relaxer variant's spread against the reference run's: within the
/// path noise of a pile (a column or two is ~1 %).
fn assert_spread_within_5_percent(spread_mm: f64, reference_mm: f64) {
    assert!(
        (spread_mm - reference_mm).abs() < 0.05 * reference_mm,
        "spread {spread_mm} mm vs {reference_mm} mm"
    );
}

/// FIRE's matched soft stage (`solver.fire_matched_stage`) pads the contact
/// radii for a while: the run must end with the tow's own radii (the same
/// bits, by id), at an equilibrium of the real model with its overlaps,
/// with every filament's tension from its real cross-section (Σ T_i = T),
/// and a spread within the path noise of the run without it.
#[test]
fn the_matched_soft_stage_ends_with_the_real_radii_and_forces() {
    let sets = [
        "model.tension=\"strain\"",
        "model.clamp=\"bundle\"",
        "tow.distribution=\"normal\"",
        "tow.diameter_sd_um=0.0956",
    ];
    let run = |matched: bool| {
        let mut extra = sets.to_vec();
        let flag = format!("solver.fire_matched_stage={matched}");
        extra.push(&flag);
        let mut sim = Simulation::new(small_case(&extra).spec()).unwrap();
        let radii = sim.particles.radii_by_id();
        let r = sim.run().unwrap().remove(0);
        let after = sim.particles.radii_by_id();
        let tension: f64 = sim.particles.tension.iter().sum();
        (r, radii, after, tension)
    };
    let (plain, _, _, total) = run(false);
    let (matched, before, after, matched_total) = run(true);
    assert_eq!(
        before.iter().map(|a| a.to_bits()).collect::<Vec<_>>(),
        after.iter().map(|a| a.to_bits()).collect::<Vec<_>>()
    );
    assert!(
        matched.converged && matched.max_residual < 1e-4,
        "{}",
        matched.max_residual
    );
    assert!(
        matched.max_overlap < 1.3 * plain.max_overlap,
        "max overlap {} vs {}",
        matched.max_overlap,
        plain.max_overlap
    );
    assert!(
        (matched_total - total).abs() < 1e-9 * total,
        "Σ T_i {matched_total} vs {total}"
    );
    assert_spread_within_5_percent(matched.spread_mm, plain.spread_mm);
    assert_ne!(
        matched.iterations, plain.iterations,
        "the stage did not run"
    );
}

/// Without the key, the matched stage is on for strain tension from
/// 1000 particles (where it was measured to pay) and off otherwise; the
/// key overrides either way.
#[test]
fn the_matched_stage_is_chosen_by_tension_and_size_unless_set() {
    let matched = |sets: &[&str]| {
        let sim = Simulation::new(small_case(sets).spec()).unwrap();
        match sim.relaxer() {
            towspread::solver::Relaxer::Fire(f) => f.matched_stage,
            other => panic!("not FIRE: {other:?}"),
        }
    };
    let strain = "model.tension=\"strain\"";
    assert!(matched(&[strain, "model.particles=1000"]));
    assert!(!matched(&[strain, "model.particles=999"]));
    assert!(!matched(&["model.particles=1000"]));
    assert!(!matched(&[
        strain,
        "model.particles=1000",
        "solver.fire_matched_stage=false"
    ]));
    assert!(matched(&[
        "model.particles=100",
        "solver.fire_matched_stage=true"
    ]));
}

#[test]
fn the_soft_start_ends_at_the_real_stiffness_in_fewer_iterations() {
    let run = |sets: &[&str]| {
        let mut sim = Simulation::new(small_case(sets).spec()).unwrap();
        let r = sim.run().unwrap().remove(0);
        let settling = sim.settled.as_ref().unwrap().iterations;
        (r, settling)
    };
    let (one, one_settling) = run(&["solver.fire_soft_start=1"]);
    let (soft, soft_settling) = run(&["solver.fire_soft_start=8"]);
    assert!(
        soft.converged && soft.max_residual < 1e-4,
        "{}",
        soft.max_residual
    );
    assert!(
        soft.max_overlap < 1.3 * one.max_overlap && soft.max_overlap < 0.0075,
        "max overlap {} vs one stage {}",
        soft.max_overlap,
        one.max_overlap
    );
    let (a, b) = (
        one.iterations + one_settling,
        soft.iterations + soft_settling,
    );
    assert!(
        (b as f64) < 0.6 * a as f64,
        "{b} iterations with the soft start, {a} without"
    );
    assert_spread_within_5_percent(soft.spread_mm, one.spread_mm);
    println!(
        "one stage: {a} iterations, spread {:.4} mm, overlap {:.5}; soft start: {b}, {:.4} mm, {:.5}",
        one.spread_mm, one.max_overlap, soft.spread_mm, soft.max_overlap
    );
    let (c1, _) = run(&["model.cohesion=1", "solver.fire_soft_start=1"]);
    let (c8, _) = run(&["model.cohesion=1", "solver.fire_soft_start=8"]);
    assert_eq!(c1.spread_mm.to_bits(), c8.spread_mm.to_bits());
    assert_eq!(c1.iterations, c8.iterations);
}

/// FIRE's coarse lateral preconditioner (`solver.fire_coarse_gain`,
/// `models::tow2d::coarse`) changes FIRE's path, not its stop: the end state
/// passes the real model's residual test with Σ T_i = T, its spread is
/// within the path noise of plain FIRE's, and it takes far fewer
/// iterations (measured for this case: 37.9 k → 13.8 k at h = 10 mm).
#[test]
fn the_coarse_preconditioner_reaches_an_equilibrium_in_fewer_iterations() {
    let run = |gain: f64| {
        let gain = format!("solver.fire_coarse_gain={gain}");
        let sets = [
            "model.particles=600",
            "model.tension=\"strain\"",
            "model.clamp=\"bundle\"",
            "tow.distribution=\"normal\"",
            "tow.diameter_sd_um=0.0956",
            &gain,
        ];
        let mut sim = Simulation::new(small_case(&sets).spec()).unwrap();
        let r = sim.run().unwrap().remove(0);
        let tension: f64 = sim.particles.tension.iter().sum();
        (r, tension)
    };
    let (plain, total) = run(0.0);
    let (coarse, coarse_total) = run(0.1);
    for r in [&plain, &coarse] {
        assert!(r.converged && r.max_residual < 1e-4, "{}", r.max_residual);
    }
    assert!(
        (coarse_total - total).abs() < 1e-9 * total,
        "Σ T_i {coarse_total} vs {total}"
    );
    assert_spread_within_5_percent(coarse.spread_mm, plain.spread_mm);
    assert!(
        (coarse.iterations as f64) < 0.5 * plain.iterations as f64,
        "iterations {} vs {}",
        coarse.iterations,
        plain.iterations
    );
    assert!(
        coarse.max_overlap < 1.3 * plain.max_overlap,
        "max overlap {} vs {}",
        coarse.max_overlap,
        plain.max_overlap
    );
}

/// Without the key the coarse preconditioner is on (gain 0.1) without
/// cohesion or bar friction for a polydisperse tow of any size or a
/// monodisperse one from 1000 particles, and off otherwise; the key
/// overrides either way.
#[test]
fn the_coarse_preconditioner_is_chosen_by_size_and_sizes_unless_set() {
    let gain = |sets: &[&str]| {
        let sim = Simulation::new(small_case(sets).spec()).unwrap();
        match sim.relaxer() {
            towspread::solver::Relaxer::Fire(f) => f.coarse_gain,
            other => panic!("not FIRE: {other:?}"),
        }
    };
    assert_eq!(gain(&["model.particles=1000"]), 0.1);
    assert_eq!(gain(&["model.particles=999"]), 0.0);
    assert_eq!(gain(&["model.particles=200", "model.cohesion=1"]), 0.0);
    let normal = "tow.distribution=\"normal\"";
    let bidisperse = "tow.distribution=\"equivalent_bidisperse\"";
    assert_eq!(gain(&["model.particles=200", normal]), 0.1);
    assert_eq!(gain(&["model.particles=200", bidisperse]), 0.1);
    assert_eq!(
        gain(&["model.particles=200", normal, "model.cohesion=1"]),
        0.0
    );
    assert_eq!(
        gain(&["model.particles=200", bidisperse, "model.wall_friction=0.1"]),
        0.0
    );
    assert_eq!(
        gain(&["model.particles=200", normal, "solver.fire_coarse_gain=0"]),
        0.0
    );
    assert_eq!(
        gain(&["model.particles=1000", "model.wall_friction=0.1"]),
        0.0
    );
    assert_eq!(
        gain(&["model.particles=1000", "solver.fire_coarse_gain=0"]),
        0.0
    );
    assert_eq!(
        gain(&["model.particles=100", "solver.fire_coarse_gain=0.25"]),
        0.25
    );
}

/// The coarse kick's sums run on the engine's chunks and are combined in
/// chunk order, its chain solves are serial: a run is the same bits for
/// any thread count (3000 particles: two chunks).
#[test]
fn the_coarse_preconditioner_does_not_depend_on_the_thread_count() {
    let run = |threads: usize| {
        on_threads(threads, || {
            let sets = [
                "model.particles=3000",
                "model.tension=\"strain\"",
                "solver.max_steps=600",
                "solver.fire_coarse_gain=0.1",
            ];
            let mut sim = Simulation::new(small_case(&sets).spec()).unwrap();
            let _ = sim.run();
            assert_eq!(sim.list.chunks().len(), 2);
            let o = sim.particles.order_by_id();
            let x: Vec<u64> = o.iter().map(|&i| sim.particles.x[i].to_bits()).collect();
            let y: Vec<u64> = o.iter().map(|&i| sim.particles.y[i].to_bits()).collect();
            (x, y)
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
}

/// A stretch of the pile cut off by a gap wider than the skin has only its
/// trap in the coarse chain: without the step cap
/// (`models::tow2d::coarse::MAX_STEP`) it crossed the gap in a few iterations:
/// this case diverged at h = 10 mm (overlap 0.90 of a radius; the default
/// case with all four heights at h = 20 mm). With it every height
/// converges with the real overlaps.
#[test]
fn the_coarse_preconditioner_keeps_a_crystal_pile_stable() {
    let case = towspread::case::Case::default_case(&[
        "model.particles=3000".to_string(),
        "setup.heights_mm=[5, 10, 20]".to_string(),
        "output.history=false".to_string(),
    ])
    .unwrap();
    let mut sim = Simulation::new(case.spec()).unwrap();
    let results = sim.run().expect("no divergence");
    for r in &results {
        assert!(r.converged, "h = {} mm", r.h_mm);
        assert!(r.max_overlap < 0.02, "h = {} mm: {}", r.h_mm, r.max_overlap);
        assert!(r.iterations < 20_000, "h = {} mm: {}", r.h_mm, r.iterations);
    }
}

/// FIRE holds a settled cohesion reference F_a in a long stage (a pile
/// chasing an F_a refreshed every 1000 iterations can cycle for ever) and
/// checks it again at the stop: a cohesive tow relaxed with the hold from
/// the first refresh on converges, in equilibrium (residual below the
/// tolerance) with an F_a that one more refresh leaves within
/// REFRESH_SETTLED, as it does without the hold.
#[test]
fn fire_holds_a_settled_cohesion_reference_and_checks_it_at_the_stop() {
    use towspread::solver::{Fire, REFRESH_SETTLED};
    let relax = |hold_after: u64| {
        let case = small_case(&[
            "model.particles=200",
            "model.cohesion=1",
            "setup.heights_mm=[20]",
        ]);
        let mut sim = Simulation::new(case.spec()).unwrap();
        sim.settle().unwrap();
        let h = 20e-3;
        let mut field = sim.field(h, sim.spec.solver.virtual_damping).unwrap();
        sim.list.update(&mut sim.particles);
        field.update_tension(&mut sim.particles);
        let (before, _) = observables::balance(&field, &sim.particles, &sim.list);
        let ctx = common::relax_context(before.mean_load_n, 1.0);
        let fire = Fire {
            hold_reference_after: hold_after,
            ..Fire::with_defaults(sim.numerics.time_step, 10.0, 1e-3, 400_000, 1.0)
        };
        let out = fire
            .relax::<_, 2>(
                &mut TowModel::new(&mut field, &mut sim.particles, &mut sim.list),
                &ctx,
            )
            .unwrap();
        assert!(out.converged, "hold after {hold_after}: {out:?}");
        assert!(
            out.iterations > 1000,
            "{} iterations: a refresh ran",
            out.iterations
        );
        let residual = observables::balance(&field, &sim.particles, &sim.list)
            .0
            .max_residual;
        let held = field.contact.cohesion().unwrap().reference_force;
        assert!(held > 0.0);
        let change = field.refresh(&sim.particles, &sim.list);
        (residual, change, observables::spread(&sim.particles))
    };
    for hold_after in [0, u64::MAX] {
        let (residual, change, spread) = relax(hold_after);
        assert!(
            residual < 1.2e-3,
            "hold after {hold_after}: residual {residual}"
        );
        assert!(
            change < REFRESH_SETTLED,
            "hold after {hold_after}: F_a moves by {change}"
        );
        assert!(spread > 0.0);
    }
}

/// Damped dynamics finished by FIRE (`solver.fire_finish`,
/// `Relaxer::DampedThenFire`): the damped stage picks the state, FIRE
/// removes what is left of the ring-down. Handed over at the damped rule's
/// own tolerance, FIRE keeps the damped state (the spread within 0.5 %) and
/// brings its residual below FIRE's tolerance, which the energy rule does
/// not guarantee; handed over earlier, it takes fewer iterations.
#[test]
fn damped_dynamics_finished_by_fire_keeps_the_damped_state_and_passes_the_force_test() {
    let run = |finish: &str| {
        let sets = [
            "tow.distribution=\"bidisperse\"",
            "tow.size_ratio=0.7",
            "tow.small_fraction=0.5",
            "solver.method=\"damped\"",
            finish,
        ];
        let mut sim = Simulation::new(small_case(&sets).spec()).unwrap();
        let name = sim.relaxer().name();
        let r = sim.run().unwrap().remove(0);
        let total = r.iterations + sim.settled.as_ref().unwrap().iterations;
        eprintln!(
            "{name} {finish}: spread {:.5} mm, {total} iterations, residual {:.2e}",
            r.spread_mm, r.max_residual
        );
        (name, r, total)
    };
    let (damped_name, damped, damped_its) = run("solver.fire_finish=0");
    let (name, polished, polished_its) = run("solver.fire_finish=1e-5");
    let (_, early, early_its) = run("solver.fire_finish=1e-3");
    assert_eq!((damped_name, name), ("damped", "damped_then_fire"));
    for r in [&polished, &early] {
        assert!(
            r.converged && r.max_residual < 1.2e-4,
            "residual {}",
            r.max_residual
        );
    }
    let deviation = (polished.spread_mm / damped.spread_mm - 1.0).abs();
    assert!(
        deviation < 0.005,
        "spread {} vs damped {}",
        polished.spread_mm,
        damped.spread_mm
    );
    assert!(
        damped.max_residual > 1.2e-4,
        "the damped rule alone stopped at residual {}",
        damped.max_residual
    );
    eprintln!("{polished_its} iterations polished");
    assert!(
        (early_its as f64) < 0.95 * damped_its as f64,
        "{early_its} iterations handed over at 1e-3, {damped_its} without"
    );
}

/// Without the key damped dynamics hands over to FIRE at an energy ratio
/// of 1e-3 from 1000 particles without bar friction and runs the damped
/// rule alone otherwise; the key overrides either way.
#[test]
fn the_fire_finish_is_chosen_by_size_and_friction_unless_set() {
    use towspread::solver::Relaxer;
    let finish = |sets: &[&str]| {
        let mut all = vec!["solver.method=\"damped\""];
        all.extend_from_slice(sets);
        let sim = Simulation::new(small_case(&all).spec()).unwrap();
        match sim.relaxer() {
            Relaxer::DampedThenFire { damped, fire } => {
                assert_eq!(fire.force_tolerance, 1e-4);
                assert_eq!(fire.soft_start, 1.0);
                damped.energy_tolerance
            }
            Relaxer::Damped(_) => 0.0,
            Relaxer::Fire(_) => panic!("FIRE alone"),
        }
    };
    assert_eq!(finish(&["model.particles=999"]), 0.0);
    assert_eq!(finish(&["model.particles=1000"]), 1e-3);
    assert_eq!(
        finish(&["model.particles=1000", "model.wall_friction=0.1"]),
        0.0
    );
    assert_eq!(
        finish(&["model.particles=1000", "solver.fire_finish=0"]),
        0.0
    );
    assert_eq!(finish(&["solver.fire_finish=1e-2"]), 1e-2);
}
