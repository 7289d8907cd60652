//! Cundall–Strack friction and rolling resistance in the engine
//! (docs/friction.md): a disk on the bar that holds, slides or rolls as
//! the Coulomb law says, a rolling disk with and without rolling
//! resistance, the contacts' stretches through neighbour-list rebuilds and
//! thread counts, and the relaxed tow against the relaxer's time step.

mod common;

use towspread::force::contact::LinearSpringDashpot;
use towspread::force::law::{CundallStrack, Rolling, Tangential};
use towspread::force::tension::{ClampPlacement, TensionModel};
use towspread::force::{ContactLaw, ForceField};
use towspread::math::Real;
use towspread::models::tow2d::TowModel;
use towspread::neighbor::VerletList;
use towspread::particles::Particles;
use towspread::solver::DampedDynamics;

const SQRT2: Real = std::f64::consts::SQRT_2;

/// How far the clamp of the disk on the bar is, m.
const DISTANCE: Real = 1e3;

/// One disk (a = 0.1 mm, m = 1 mg) resting on the bar under a load 2T
/// at `theta` from the bar's normal (a clamp 1 km away, so the load keeps
/// its direction), with bar friction μ and rolling resistance μ_r.
struct DiskOnBar {
    field: ForceField,
    p: Particles,
    list: VerletList,
    /// The load's lateral part P and the normal force N, N.
    push: Real,
    normal: Real,
    /// k_t, N/m.
    k_t: Real,
    mass: Real,
    dt: Real,
}

impl DiskOnBar {
    fn new(theta: Real, mu: Real, mu_r: Real) -> Self {
        let (a, mass, k_n, total) = (1e-4, 1e-6, 1e4, 1e-3);
        // The normal dashpot at a tenth of critical damping (the bounce dies).
        let law = LinearSpringDashpot {
            stiffness: k_n,
            damping: 0.2 * (k_n * mass).sqrt(),
        };
        let k_t = 2.0 / 7.0 * k_n;
        let mut wall = ContactLaw::spring_dashpot(law);
        let capped = |mu| CundallStrack::from_normal(k_n, law.damping, 2.0 / 7.0, 0.5, mu);
        wall.tangential = Tangential::CundallStrack(capped(mu));
        if mu_r > 0.0 {
            wall.rolling = Rolling::Resistance(capped(mu_r));
        }
        let distance = DISTANCE;
        let (push, normal) = (2.0 * total * theta.sin(), 2.0 * total * theta.cos());
        let mut field = ForceField::new(
            ContactLaw::spring_dashpot(law),
            wall,
            TensionModel::Constant { total },
            ClampPlacement::new(-distance * theta.cos(), 0.0),
            0.0,
        );
        let mut p = Particles::new(vec![0.0], vec![a - normal / k_n], vec![a], vec![mass]);
        p.clamp_left_x[0] = distance * theta.sin();
        p.clamp_right_x[0] = distance * theta.sin();
        field.symmetric_clamps = true;
        field.update_tension(&mut p);

        let mut list = VerletList::new(0.1 * a);
        list.rebuild(&mut p);
        let dt = 0.02 * (mass / k_n).sqrt();
        field.time_step = dt;
        Self {
            field,
            p,
            list,
            push,
            normal,
            k_t,
            mass,
            dt,
        }
    }

    /// Turn the load to `theta` over `n` steps from straight down (a
    /// step load would overshoot the static limit on the tangential
    /// spring's ring), then hold it.
    fn ramp(&mut self, theta: Real, n: usize) {
        for k in 1..=n {
            let angle = theta * k as Real / n as Real;
            self.field.clamp.centroid_y = -DISTANCE * angle.cos();
            self.p.clamp_left_x[0] = DISTANCE * angle.sin();
            self.p.clamp_right_x[0] = DISTANCE * angle.sin();
            self.steps(1);
        }
    }

    fn steps(&mut self, n: usize) {
        let stepper = DampedDynamics {
            time_step: self.dt,
            energy_tolerance: 0.0,
            window: 1,
            max_steps: 1,
        };
        for _ in 0..n {
            stepper.step::<_, 3>(&mut TowModel::new(
                &mut self.field,
                &mut self.p,
                &mut self.list,
            ));
        }
    }
}

/// Below tan θ = μ the disk holds (rolling prevented by a strong rolling
/// resistance), displaced by the tangential and rolling springs' stretch
/// P/k_t + P/k_r and no farther, whatever the time step; above it slides
/// with the kinetic force μN.
#[test]
fn a_disk_on_a_tilted_load_holds_below_mu_and_slides_above() {
    let mu = 0.3;
    let hold = (0.8 * mu as Real).atan();
    let held = |dt_factor: Real| {
        let mut d = DiskOnBar::new(0.0, mu, 10.0);
        d.dt *= dt_factor;
        d.field.time_step = d.dt;
        let steps = (20_000.0 / dt_factor) as usize;
        d.ramp(hold, steps);
        d.steps(2 * steps);
        let mut d_final = DiskOnBar::new(hold, mu, 10.0);
        std::mem::swap(&mut d_final.p, &mut d.p);
        let reach = 2.0 * d_final.push / d_final.k_t;
        let x = d_final.p.x[0];
        assert!(
            (x.abs() - reach).abs() <= 0.01 * reach,
            "held at {x} against 2P/k_t = {reach}"
        );
        assert!(
            d_final.p.vx[0].abs() * d.dt < 1e-9 * reach,
            "at rest: v_x {}",
            d_final.p.vx[0]
        );
        // The static friction balances the push.
        assert!(d_final.p.fx[0].abs() < 1e-6 * d_final.push);
        x
    };
    let (coarse, fine) = (held(1.0), held(0.5));
    assert!(
        (coarse - fine).abs() < 1e-3 * coarse.abs(),
        "Δt and Δt/2: {coarse} and {fine}"
    );

    let slide = (1.5 * mu as Real).atan();
    let mut d = DiskOnBar::new(slide, mu, 10.0);
    d.ramp(slide, 2_000);
    d.steps(20_000);
    let v1 = d.p.vx[0];
    d.steps(20_000);
    let a = (d.p.vx[0] - v1) / (20_000.0 * d.dt);
    let kinetic = d.push - d.mass * a;
    assert!(
        (kinetic - mu * d.normal).abs() < 0.01 * mu * d.normal,
        "kinetic friction {kinetic} against μN = {}",
        mu * d.normal
    );
}

/// Without rolling resistance the pushed disk rolls without slipping: the
/// friction is P/3 (I = ½ m a²), the acceleration 2P/(3m), even where P
/// is above μN; the contact point stays at rest.
#[test]
fn a_pushed_disk_rolls_without_slipping() {
    let mu = 0.3;
    let mut d = DiskOnBar::new((1.5 * mu as Real).atan(), mu, 0.0);
    d.steps(20_000);
    let v1 = d.p.vx[0];
    d.steps(20_000);
    let a = (d.p.vx[0] - v1) / (20_000.0 * d.dt);
    let rolling = 2.0 * d.push / (3.0 * d.mass);
    assert!(
        (a - rolling).abs() < 0.01 * rolling,
        "a {a} against {rolling}"
    );
    let slip = d.p.vx[0] + SQRT2 * d.p.vturn[0];
    assert!(
        slip.abs() < 1e-3 * d.p.vx[0].abs(),
        "slip {slip} at v {}",
        d.p.vx[0]
    );
}

/// A disk rolling on the bar under a normal load: without rolling
/// resistance it keeps rolling, with it it stops.
#[test]
fn rolling_resistance_stops_a_rolling_disk() {
    let run = |mu_r: Real| {
        let mut d = DiskOnBar::new(0.0, 0.3, mu_r);
        let v0 = 0.01;
        // Rolling: the contact point at rest (v_x + √2 u̇ = 0).
        d.p.vx[0] = v0;
        d.p.vturn[0] = -v0 / SQRT2;
        d.steps(40_000);
        (d.p.vx[0] / v0, d.p.x[0])
    };
    let (free, _) = run(0.0);
    assert!(
        (free - 1.0).abs() < 1e-3,
        "free rolling keeps {free} of its speed"
    );
    let (held, x) = run(0.05);
    assert!(
        held.abs() < 1e-3,
        "with rolling resistance {held} of the speed left"
    );
    assert!(x > 0.0);
}

/// A frictional pile relaxing: the same trajectory with a neighbour-list
/// rebuild (and the cell sort's permutation) before every step as with
/// one every 50 steps, to round-off, and bit for bit for one and two threads.
#[test]
fn the_stretches_survive_rebuilds_and_threads() {
    let case = common::small_case(&[
        "model.friction=0.3",
        "model.bar_friction=0.3",
        "model.rolling_friction=0.05",
        "solver.method=damped",
    ]);
    let trajectory = |rebuild_every: usize, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = towspread::simulation::Simulation::new(case.spec()).unwrap();
            let mut field = sim.field(10e-3, 0.5).unwrap();

            field.update_tension(&mut sim.particles);
            let stepper = DampedDynamics {
                time_step: sim.numerics.time_step,
                energy_tolerance: 0.0,
                window: 1,
                max_steps: 1,
            };
            for step in 0..400 {
                let mut tow = TowModel::new(&mut field, &mut sim.particles, &mut sim.list);
                if step % rebuild_every == 0 {
                    towspread::solver::Model::<3>::rebuild_neighbours(&mut tow);
                }
                stepper.step::<_, 3>(&mut tow);
            }
            let p = &sim.particles;
            let order = p.order_by_id();
            let sliding: usize = field
                .history
                .stretch()
                .states()
                .iter()
                .filter(|s| s.slide != 0.0)
                .count();
            (
                order
                    .iter()
                    .map(|&i| (p.x[i], p.y[i], p.turn[i]))
                    .collect::<Vec<_>>(),
                sliding,
            )
        })
    };
    let (every_50, stretched) = trajectory(50, 1);
    assert!(stretched > 100, "{stretched} contacts carry a stretch");
    let (every_step, _) = trajectory(1, 1);
    let scale = 1e-6;
    let worst = every_50
        .iter()
        .zip(&every_step)
        .map(|(a, b)| {
            (a.0 - b.0)
                .abs()
                .max((a.1 - b.1).abs())
                .max((a.2 - b.2).abs())
        })
        .fold(0.0, Real::max);
    assert!(
        worst < 1e-9 * scale,
        "rebuilt every step: {worst:e} m apart"
    );
    assert_eq!(trajectory(50, 2).0, every_50, "two threads");
}

/// Cohesion and friction together (a sized tow has both): the glued,
/// frictional tow relaxes under damped dynamics, friction narrows it
/// well below the frictionless cohesive tow, and sliding the bar under it
/// through a tension cycle lets it spread again.
#[test]
fn cohesion_and_friction_work_together() {
    let spread = |extra: &[&str]| {
        let mut sets = vec!["model.cohesion=1", "solver.method=damped"];
        sets.extend_from_slice(extra);
        let case = common::small_case(&sets);
        let mut sim = towspread::simulation::Simulation::new(case.spec()).unwrap();
        let r = sim.run().unwrap().pop().unwrap();
        assert!(r.converged, "{extra:?}");
        r.spread_mm
    };
    let glued = spread(&[]);
    let rough = ["model.friction=0.3", "model.bar_friction=0.3"];
    let held = spread(&rough);
    let slid = spread(&[
        rough[0],
        rough[1],
        "protocol.cycles=1",
        "protocol.slide_speed_mm_per_s=100",
    ]);
    assert!(held < 0.8 * glued, "friction: {held} mm against {glued} mm");
    assert!(slid > 1.1 * held, "sliding: {slid} mm against {held} mm");
}
