//! Benchmarks behind `towspread bench` and `benches/engine.rs`:
//! particle-steps per second of the damped-dynamics loop on a synthetic
//! pile, and the time to equilibrium of the default case.

use std::time::Instant;

use crate::case::Case;
use crate::math::{MM, Real};
use crate::simulation::Simulation;
use crate::solver::{DampedDynamics, Relaxer};

pub mod lammps;

/// The case behind [`synthetic_pile`]: the default case at N particles
/// (with enough filaments that any N is allowed).
pub fn synthetic_case(n: usize) -> Case {
    Case::default_case(&[
        format!("model.particles={n}"),
        "tow.filaments=100000000".into(),
    ])
    .expect("bench case")
}

/// A synthetic pile on the bar: N particles of the default tow scaled to N,
/// on a hexagonal slab about √(N/40) layers thick (≈ 2.4 mm wide for any N),
/// ready for stepping at h = 10 mm.
pub fn synthetic_pile(n: usize) -> (Simulation, crate::force::ForceField, DampedDynamics) {
    let mut spec = synthetic_case(n).spec();
    // Keep the real tow's radius scaling: a = a_f √(3000/N).
    spec.material.filament_radius *= (3000.0 / spec.material.filaments as Real).sqrt();
    let a = spec.material.particle_radius(n);
    let layers = ((n as Real / 40.0).sqrt().round() as usize).max(1);
    let columns = n.div_ceil(layers);
    let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let spacing = 2.0 * a * 1.0005;
    'fill: for l in 0..layers {
        for c in 0..columns {
            if x.len() == n {
                break 'fill;
            }
            let shift = if l % 2 == 1 { 0.5 * spacing } else { 0.0 };
            x.push((c as Real - 0.5 * columns as Real) * spacing + shift);
            y.push(a + l as Real * spacing * 3f64.sqrt() / 2.0);
        }
    }
    let r = vec![a; n];
    let sim = Simulation::with_state(spec, Some((x, y, r))).expect("bench simulation");
    let field = sim
        .field(10.0 * MM, sim.spec.solver.virtual_damping)
        .expect("bench field");
    let stepper = match sim.relaxer() {
        Relaxer::Damped(d) => d.clone(),
        Relaxer::Fire(f) => DampedDynamics {
            time_step: f.time_step,
            energy_tolerance: 0.0,
            window: 1,
            max_steps: u64::MAX,
        },
    };
    (sim, field, stepper)
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Throughput {
    pub particles: usize,
    pub steps: u64,
    pub seconds: Real,
    pub particle_steps_per_second: Real,
    pub neighbour_rebuilds: u64,
    pub pairs_per_particle: Real,
}

/// Step the synthetic pile `steps` times; particle-steps per second.
pub fn throughput(n: usize, steps: u64) -> Throughput {
    let (mut sim, mut field, stepper) = synthetic_pile(n);
    sim.list.rebuild(&mut sim.particles);
    field.compute(&mut sim.particles, &sim.list);
    // Warm up (caches, first rebuilds).
    for _ in 0..(steps / 10).max(1) {
        stepper.step(&mut field, &mut sim.particles, &mut sim.list);
    }
    let rebuilds = sim.list.rebuilds;
    let t = Instant::now();
    for _ in 0..steps {
        stepper.step(&mut field, &mut sim.particles, &mut sim.list);
    }
    let seconds = t.elapsed().as_secs_f64();
    Throughput {
        particles: n,
        steps,
        seconds,
        particle_steps_per_second: (n as Real * steps as Real) / seconds,
        neighbour_rebuilds: sim.list.rebuilds - rebuilds,
        pairs_per_particle: sim.list.pairs() as Real / n as Real,
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct CaseTiming {
    pub case: String,
    pub solver: String,
    pub seconds: Real,
    pub iterations: u64,
    pub spreads_mm: Vec<Real>,
}

/// Time the default case to equilibrium with the given solver.
pub fn time_default_case(method: &str) -> CaseTiming {
    let case = Case::default_case(&[
        format!("solver.method={method}"),
        "output.history=false".into(),
    ])
    .expect("default case");
    let t = Instant::now();
    let mut sim = Simulation::new(case.spec()).expect("default simulation");
    let results = sim.run().expect("default case runs");
    CaseTiming {
        case: case.name.clone(),
        solver: method.into(),
        seconds: t.elapsed().as_secs_f64(),
        iterations: results.iter().map(|r| r.iterations).sum::<u64>()
            + sim.settled.as_ref().map_or(0, |s| s.iterations),
        spreads_mm: results.iter().map(|r| r.spread_mm).collect(),
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub threads: usize,
    pub throughput: Vec<Throughput>,
    pub cases: Vec<CaseTiming>,
}

/// Run the benchmark suite; `print` writes a table as it goes.
pub fn run(sizes: &[usize], work: Real, cases: bool, print: bool) -> BenchReport {
    run_with(sizes, work, None, cases, print)
}

/// As [`run`]; `steps` fixes the number of timed steps at every size
/// (instead of `work / N`), e.g. to match a LAMMPS run step for step.
pub fn run_with(
    sizes: &[usize],
    work: Real,
    steps: Option<u64>,
    cases: bool,
    print: bool,
) -> BenchReport {
    let threads = rayon::current_num_threads();
    if print {
        println!("threads: {threads}");
        println!("particles     steps   seconds   M particle-steps/s   rebuilds   pairs/particle");
    }
    let mut report = BenchReport {
        threads,
        throughput: Vec::new(),
        cases: Vec::new(),
    };
    for &n in sizes {
        let steps = steps.unwrap_or_else(|| ((work / n as Real) as u64).max(20));
        let t = throughput(n, steps);
        if print {
            println!(
                "{:>9} {:>9} {:>9.3} {:>20.2} {:>10} {:>16.2}",
                t.particles,
                t.steps,
                t.seconds,
                t.particle_steps_per_second / 1e6,
                t.neighbour_rebuilds,
                t.pairs_per_particle
            );
        }
        report.throughput.push(t);
    }
    if cases {
        if print {
            println!("time to equilibrium, default case (settle + every height):");
        }
        for method in ["fire", "damped"] {
            let c = time_default_case(method);
            if print {
                println!(
                    "  {:<7} {:>8.2} s  {:>9} iterations  spreads {:?} mm",
                    c.solver,
                    c.seconds,
                    c.iterations,
                    c.spreads_mm
                        .iter()
                        .map(|w| (w * 1e4).round() / 1e4)
                        .collect::<Vec<_>>()
                );
            }
            report.cases.push(c);
        }
    }
    report
}
