//! Benchmarks behind `towspread bench` and `benches/engine.rs`:
//! particle-steps per second of the damped-dynamics loop on a synthetic
//! pile, and the time to equilibrium of the default case.

use std::time::Instant;

use crate::case::Case;
use crate::math::{MM, Real};
use crate::models::tow2d::TowModel;
use crate::simulation::Simulation;
use crate::solver::{DampedDynamics, Relaxer};

pub mod lammps;

/// The case behind [`synthetic_pile`]: the default case at N particles
/// (with enough filaments that any N is allowed).
pub fn synthetic_case(n: usize) -> Case {
    synthetic_case_with(n, &[])
}

/// [`synthetic_case`] with further `--set` overrides.
pub fn synthetic_case_with(n: usize, sets: &[&str]) -> Case {
    let mut all = vec![
        format!("model.particles={n}"),
        "tow.filaments=100000000".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    Case::default_case(&all).expect("bench case")
}

/// The frictional bench pile's friction (docs/friction.md): Cundall–Strack
/// μ = 0.2 between filaments and on the bar.
pub const FRICTIONAL: [&str; 2] = ["model.friction=0.2", "model.bar_friction=0.2"];

/// A synthetic pile on the bar: N particles of the default tow scaled to N,
/// on a hexagonal slab about √(N/40) layers thick (≈ 2.4 mm wide for any N),
/// ready for stepping at h = 10 mm.
pub fn synthetic_pile(n: usize) -> (Simulation, crate::force::ForceField, DampedDynamics) {
    synthetic_pile_with(n, &[])
}

/// [`synthetic_pile`] of [`synthetic_case_with`]`(n, sets)`.
pub fn synthetic_pile_with(
    n: usize,
    sets: &[&str],
) -> (Simulation, crate::force::ForceField, DampedDynamics) {
    let mut spec = synthetic_case_with(n, sets).spec();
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
        Relaxer::Damped(d) | Relaxer::DampedThenFire { damped: d, .. } => d.clone(),
        Relaxer::Fire(f) => DampedDynamics {
            time_step: f.time_step,
            energy_tolerance: 0.0,
            window: 1,
            max_steps: u64::MAX,
        },
    };
    (sim, field, stepper)
}

/// Throughput of the damped-dynamics loop on the synthetic pile of one size ([`synthetic_pile`]).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Throughput {
    /// Number of particles N.
    pub particles: usize,
    /// Timed steps of each repeat.
    pub steps: u64,
    /// Wall time of all the repeats, s.
    pub seconds: Real,
    /// The median over the repeats (the one run without `--repeat`).
    pub particle_steps_per_second: Real,
    /// The fastest repeat, particle-steps per second.
    pub best_particle_steps_per_second: Real,
    /// Particle-steps per second of each repeat, in order.
    pub repeats: Vec<Real>,
    /// Neighbour-list rebuilds during the timed steps.
    pub neighbour_rebuilds: u64,
    /// The rebuilds' wall time, s (serial but for the permutation and the
    /// rows, which go to the chunks).
    pub rebuild_seconds: Real,
    /// Mean number of neighbour pairs per particle.
    pub pairs_per_particle: Real,
    /// Where the two-or-more-thread time goes, when the helper team ran
    /// the steps' regions (several chunks, the team on).
    pub team: Option<TeamProfile>,
}

/// The helper team's share of a step, from a second, shorter run of the
/// same pile with the team's clocks on ([`crate::team::clock`]; they cost
/// a little, so the throughput is timed without them).
#[derive(Clone, Debug, serde::Serialize)]
pub struct TeamProfile {
    /// Steps of the profiling run.
    pub steps: u64,
    /// Wall time of the profiling run, s.
    pub seconds: Real,
    /// Of the wall time, the part the leader spent waiting for a helper to
    /// finish its items after finishing its own.
    pub wait_fraction: Real,
    /// Of the wall time, the part outside the team's regions (the leader
    /// alone: neighbour-list rebuilds, a step's bookkeeping).
    pub serial_fraction: Real,
    /// A helper's mean time per item over the leader's: the chunks hold
    /// equal work, so above 1 the helper's core ran slower.
    pub helper_slowdown: Real,
    /// The team's clocks over the profiling run.
    pub timing: crate::team::Timing,
}

impl TeamProfile {
    fn line(&self) -> String {
        format!(
            "          team clocks ({} more steps): the leader waits {:.1} % of the time for a helper, {:.1} % outside the parallel regions; a helper's chunk takes {:.3}x the leader's",
            self.steps,
            100.0 * self.wait_fraction,
            100.0 * self.serial_fraction,
            self.helper_slowdown
        )
    }
}

/// One damped step of the pile: two degrees of freedom per disk, or three
/// when the field turns the disks (friction).
fn step_pile(stepper: &DampedDynamics, field: &mut crate::force::ForceField, sim: &mut Simulation) {
    let turns = field.turns();
    let mut tow = TowModel::new(field, &mut sim.particles, &mut sim.list);
    if turns {
        stepper.step::<_, 3>(&mut tow);
    } else {
        stepper.step::<_, 2>(&mut tow);
    }
}

/// Step the synthetic pile `steps` times, `repeat` times over (one pile,
/// one after the other); particle-steps per second of each.
pub fn throughput(n: usize, steps: u64, repeat: usize) -> Throughput {
    throughput_with(n, steps, repeat, &[])
}

/// [`throughput`] of [`synthetic_pile_with`]`(n, sets)` (e.g. the
/// frictional pile, [`FRICTIONAL`]).
pub fn throughput_with(n: usize, steps: u64, repeat: usize, sets: &[&str]) -> Throughput {
    let (mut sim, mut field, stepper) = synthetic_pile_with(n, sets);
    sim.list.rebuild(&mut sim.particles);

    field.compute(&mut sim.particles, &sim.list);
    // Warm up (caches, first rebuilds).
    for _ in 0..(steps / 10).max(1) {
        step_pile(&stepper, &mut field, &mut sim);
    }
    let rebuilds = sim.list.rebuilds;
    let rebuild_time = sim.list.rebuild_time;
    let mut rates = Vec::with_capacity(repeat.max(1));
    let mut seconds = 0.0;
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        for _ in 0..steps {
            step_pile(&stepper, &mut field, &mut sim);
        }
        let s = t.elapsed().as_secs_f64();
        rates.push(n as Real * steps as Real / s);
        seconds += s;
    }
    let neighbour_rebuilds = sim.list.rebuilds - rebuilds;
    let rebuild_seconds = (sim.list.rebuild_time - rebuild_time).as_secs_f64();
    let team = (crate::team::enabled() && sim.list.chunks().len() > 1).then(|| {
        let more = (steps / 4).max(20);
        crate::team::clock(true);
        let t = Instant::now();
        for _ in 0..more {
            step_pile(&stepper, &mut field, &mut sim);
        }
        let seconds = t.elapsed().as_secs_f64();
        let timing = crate::team::clock(false);
        TeamProfile {
            steps: more,
            seconds,
            wait_fraction: timing.wait_seconds / seconds,
            serial_fraction: (1.0 - timing.region_seconds / seconds).max(0.0),
            helper_slowdown: timing.helper_slowdown(),
            timing,
        }
    });
    Throughput {
        particles: n,
        steps,
        seconds,
        particle_steps_per_second: median(&rates),
        best_particle_steps_per_second: rates.iter().cloned().fold(0.0, Real::max),
        repeats: rates,
        neighbour_rebuilds,
        rebuild_seconds,
        pairs_per_particle: sim.list.pairs() as Real / n as Real,
        team,
    }
}

/// The time to equilibrium of one built-in case.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CaseTiming {
    /// The case's name.
    pub case: String,
    /// The relaxer's name.
    pub solver: String,
    /// Wall time of the whole run, s.
    pub seconds: Real,
    /// Iterations of settling and every height.
    pub iterations: u64,
    /// Spread w of each height, mm.
    pub spreads_mm: Vec<Real>,
}

impl CaseTiming {
    /// One line of the printed table, `label` left-aligned in `width`.
    fn line(&self, label: &str, width: usize) -> String {
        format!(
            "  {label:<width$} {:>8.2} s  {:>9} iterations  spreads {:?} mm",
            self.seconds,
            self.iterations,
            self.spreads_mm
                .iter()
                .map(|w| (w * 1e4).round() / 1e4)
                .collect::<Vec<_>>()
        )
    }
}

/// Time the default case to equilibrium with the given solver.
pub fn time_default_case(method: &str) -> CaseTiming {
    let sets = [
        format!("solver.method={method}"),
        "output.history=false".into(),
    ];
    let name = Case::default_case(&sets).expect("default case").name;
    time_case(&name, &sets)
}

/// The thesis's final-model study (table 4.3 / fig. 4.46; the shipped
/// `cases/table4_3_*.toml`): strain tension, bundle clamps twisted by 0.6
/// turns/m, the normal size distribution, at z_c = 96.2 and 35 mm with
/// high (L_e = 0) and low (L_e = 300 mm) stiffness, and the sized tow
/// (s = 4, z_c = 96.2 mm), four heights each: (name, `--set`s). FIRE, but
/// the sized tow with damped dynamics, as `cases/table4_3_sized.toml` runs
/// it (a cohesive pile's state is the protocol's, docs/validation.md).
pub fn final_model_study(particles: usize) -> Vec<(String, Vec<String>)> {
    let common = [
        "tow.distribution=normal",
        "tow.diameter_sd_um=0.0956",
        "model.tension=strain",
        "model.clamp=twisted",
        "model.twist_per_m=0.6",
        "output.history=false",
    ];
    // Auto: FIRE, as for the shipped cases (docs/model.md §6).
    let auto = "solver.method=auto";
    let variants: [(&str, &[&str]); 5] = [
        (
            "z_c = 96.2 mm, L_e = 0",
            &[
                "setup.clamp_distance_mm=96.2",
                "model.extra_length_mm=0",
                auto,
            ],
        ),
        (
            "z_c = 96.2 mm, L_e = 300 mm",
            &[
                "setup.clamp_distance_mm=96.2",
                "model.extra_length_mm=300",
                auto,
            ],
        ),
        (
            "z_c = 35 mm, L_e = 0",
            &[
                "setup.clamp_distance_mm=35",
                "model.extra_length_mm=0",
                auto,
            ],
        ),
        (
            "z_c = 35 mm, L_e = 300 mm",
            &[
                "setup.clamp_distance_mm=35",
                "model.extra_length_mm=300",
                auto,
            ],
        ),
        (
            "sized, s = 4",
            &[
                "setup.clamp_distance_mm=96.2",
                "model.cohesion=4",
                "solver.method=damped",
            ],
        ),
    ];
    variants
        .iter()
        .map(|(name, sets)| {
            let mut all: Vec<String> = vec![format!("model.particles={particles}")];
            all.extend(common.iter().chain(sets.iter()).map(|s| s.to_string()));
            (name.to_string(), all)
        })
        .collect()
}

/// Time a case given by `--set`s to equilibrium (settling + every height).
fn time_case(name: &str, sets: &[String]) -> CaseTiming {
    let case = Case::default_case(sets).expect("a valid built-in case");
    let t = Instant::now();
    let mut sim = Simulation::new(case.spec()).expect("a valid simulation");
    let solver = sim.relaxer().name().to_string();
    let results = sim.run().expect("the case runs");
    CaseTiming {
        case: name.into(),
        solver,
        seconds: t.elapsed().as_secs_f64(),
        iterations: results.iter().map(|r| r.iterations).sum::<u64>()
            + sim.settled.as_ref().map_or(0, |s| s.iterations),
        spreads_mm: results.iter().map(|r| r.spread_mm).collect(),
    }
}

/// The final-model study timed as a user runs it: the three shipped files
/// one after the other, the two clamp distances' sweeps with their two
/// stiffnesses at once (whole-case parallelism), the sized tow alone (with
/// the helper team when it is on). Wall time of the whole.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyTiming {
    /// Particles of each case.
    pub particles: usize,
    /// Wall time of the whole study, s.
    pub seconds: Real,
    /// Each case's timing.
    pub cases: Vec<CaseTiming>,
}

/// Run [`final_model_study`] at `particles` as the shipped files run.
pub fn time_final_model_study(particles: usize) -> StudyTiming {
    let mut cases = final_model_study(particles).into_iter();
    let files: Vec<Vec<(String, Vec<String>)>> = [2, 2, 1]
        .iter()
        .map(|&k| cases.by_ref().take(k).collect())
        .collect();
    let team = crate::team::enabled();
    let helpers = rayon::current_num_threads().saturating_sub(1);
    let t = Instant::now();
    let mut timings = Vec::new();
    for file in files {
        // A sweep's cases fill the cores; the team would compete with them.
        crate::team::enable(team && file.len() == 1, helpers);
        timings.extend(crate::parallel::map_items(file, |(name, sets)| {
            time_case(&name, &sets)
        }));
    }
    crate::team::enable(team, helpers);
    StudyTiming {
        particles,
        seconds: t.elapsed().as_secs_f64(),
        cases: timings,
    }
}

/// The vector extensions this binary was compiled to use (the build is
/// for the machine that builds, `.cargo/config.toml`): benchmark numbers
/// depend on them, the results do not.
pub fn vector_extensions() -> Vec<&'static str> {
    let mut v = Vec::new();
    if cfg!(target_feature = "sse2") {
        v.push("sse2");
    }
    if cfg!(target_feature = "avx2") {
        v.push("avx2");
    }
    if cfg!(target_feature = "avx512f") {
        v.push("avx512f");
    }
    if cfg!(target_feature = "neon") {
        v.push("neon");
    }
    v
}

/// Everything `towspread bench` measured.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    /// Worker threads.
    pub threads: usize,
    /// [`vector_extensions`].
    pub vector_extensions: Vec<&'static str>,
    /// One throughput per pile size.
    pub throughput: Vec<Throughput>,
    /// The same piles with friction ([`FRICTIONAL`]), each timed right
    /// after its frictionless pile.
    pub frictional: Vec<Throughput>,
    /// Time to equilibrium of the built-in cases.
    pub cases: Vec<CaseTiming>,
    /// The final-model study, when asked for.
    pub final_model_study: Option<StudyTiming>,
    /// The 3D chain model's throughput, by size.
    pub chains: Vec<ChainThroughput>,
}

/// The 3D chain model's throughput (docs/chains.md): damped-dynamics
/// steps of the T300 tow over the R = 3 mm bar at h = 10 mm from its
/// initial bundle, its chains sized to the segments asked for.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ChainThroughput {
    /// Chains.
    pub chains: usize,
    /// Segments (all chains).
    pub segments: usize,
    /// Steps timed.
    pub steps: u64,
    /// Wall time of the timed steps, s.
    pub seconds: Real,
    /// Segment-steps per second.
    pub segment_steps_per_second: Real,
    /// Listed segment pairs per segment (at the end).
    pub pairs_per_segment: Real,
    /// Neighbour-list builds during the timed steps.
    pub rebuilds: u64,
}

/// The chain model's throughput at each of `segments` (see
/// [`chain_throughput`]) into `report`; `print` writes a table.
pub fn run_chains(report: &mut BenchReport, segments: &[usize], steps: u64, print: bool) {
    if print && !segments.is_empty() {
        println!("3D chains (T300 over R = 3 mm at h = 10 mm, damped steps from the bundle):");
        println!(
            "   chains  segments   steps   seconds   M segment-steps/s   pairs/segment   rebuilds"
        );
    }
    for &n in segments {
        let t = chain_throughput(n, steps);
        if print {
            println!(
                "{:>9} {:>9} {:>7} {:>9.3} {:>19.2} {:>15.2} {:>10}",
                t.chains,
                t.segments,
                t.steps,
                t.seconds,
                t.segment_steps_per_second / 1e6,
                t.pairs_per_segment,
                t.rebuilds
            );
        }
        report.chains.push(t);
    }
}

/// The bench's chain tow: `chains` chains of T300 in their bundle over
/// R = 3 mm at h = 10 mm (z_c = 96.2 mm), contacts in `window` of the
/// bar's top (None: everywhere), masses scaled for τ = 1 µs; and the
/// damped dynamics that spreads it, at Δt = τ/2.
pub fn bundle_over_bar(
    chains: usize,
    window: Option<crate::math::Real>,
) -> (crate::models::chains::ChainTow, DampedDynamics) {
    use crate::models::chains::build::TowSpec;
    let geometry = crate::geometry::BarGeometry::new(96.2e-3, 3e-3, 10e-3).expect("bench geometry");
    let mut spec = TowSpec::t300(geometry, chains);
    spec.contact_zone = window;
    let mut tow = spec.build();
    let tau = 1e-6;
    tow.scale_masses(tau);
    let stepper = DampedDynamics {
        time_step: 0.5 * tau,
        energy_tolerance: 0.0,
        window: 1,
        max_steps: u64::MAX,
    };
    (tow, stepper)
}

/// Time `steps` damped-dynamics steps (after steps/10 of warm-up) of a
/// chain tow of about `segments` segments.
pub fn chain_throughput(segments: usize, steps: u64) -> ChainThroughput {
    use crate::models::chains::build::TowSpec;
    let geometry = crate::geometry::BarGeometry::new(96.2e-3, 3e-3, 10e-3).expect("bench geometry");
    let per_chain = crate::models::chains::build::Layout::rig(&geometry)
        .stations(&TowSpec::t300(geometry, 1).grading)
        .len()
        - 1;
    let chains = (segments / per_chain).max(2);
    let (mut tow, stepper) = bundle_over_bar(chains, None);
    // (Each step rebuilds the list when a node has moved half the skin.)
    for _ in 0..(steps / 10).max(1) {
        stepper.step::<_, 3>(&mut tow);
    }
    let rebuilds = tow.list.rebuilds;
    let t = Instant::now();
    for _ in 0..steps {
        stepper.step::<_, 3>(&mut tow);
    }
    let seconds = t.elapsed().as_secs_f64();
    let segments = chains * tow.segments();
    ChainThroughput {
        chains,
        segments,
        steps,
        seconds,
        segment_steps_per_second: segments as Real * steps as Real / seconds,
        pairs_per_segment: tow.list.pairs.len() as Real / segments as Real,
        rebuilds: tow.list.rebuilds - rebuilds,
    }
}

/// The median of `v` (the mean of the middle two for an even count; 0
/// for none).
fn median(v: &[Real]) -> Real {
    let mut s = v.to_vec();
    s.sort_by(Real::total_cmp);
    match s.len() {
        0 => 0.0,
        k if k % 2 == 1 => s[k / 2],
        k => 0.5 * (s[k / 2 - 1] + s[k / 2]),
    }
}

/// Run the benchmark suite; `print` writes a table as it goes.
pub fn run(sizes: &[usize], work: Real, cases: bool, print: bool) -> BenchReport {
    run_with(sizes, work, None, 1, cases, None, print)
}

/// As [`run`]; `steps` fixes the number of timed steps at every size
/// (instead of `work / N`), e.g. to match a LAMMPS run step for step;
/// `repeat` times every size that many times over (best and median: these
/// machines are shared and noisy).
pub fn run_with(
    sizes: &[usize],
    work: Real,
    steps: Option<u64>,
    repeat: usize,
    cases: bool,
    final_particles: Option<usize>,
    print: bool,
) -> BenchReport {
    let threads = rayon::current_num_threads();
    if print {
        println!(
            "threads: {threads}; built for: {}",
            vector_extensions().join(" ")
        );
        println!(
            "particles     steps   seconds   M particle-steps/s   rebuilds (us each)   pairs/particle"
        );
    }
    let mut report = BenchReport {
        threads,
        vector_extensions: vector_extensions(),
        throughput: Vec::new(),
        frictional: Vec::new(),
        cases: Vec::new(),
        final_model_study: None,
        chains: Vec::new(),
    };
    for &n in sizes {
        let steps = steps.unwrap_or_else(|| ((work / n as Real) as u64).max(20));
        let t = throughput(n, steps, repeat);
        if print {
            let each = 1e6 * t.rebuild_seconds / t.neighbour_rebuilds.max(1) as Real;
            println!(
                "{:>9} {:>9} {:>9.3} {:>20.2} {:>10} {:>9.1} {:>16.2}",
                t.particles,
                t.steps,
                t.seconds,
                t.particle_steps_per_second / 1e6,
                t.neighbour_rebuilds,
                each,
                t.pairs_per_particle
            );
            if t.repeats.len() > 1 {
                println!(
                    "          {} repeats: best {:.2}, median {:.2} (the column); each: {}",
                    t.repeats.len(),
                    t.best_particle_steps_per_second / 1e6,
                    t.particle_steps_per_second / 1e6,
                    t.repeats
                        .iter()
                        .map(|r| format!("{:.1}", r / 1e6))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
            }
            if let Some(team) = &t.team {
                println!("{}", team.line());
            }
        }
        let f = throughput_with(n, steps, repeat, &FRICTIONAL);
        if print {
            println!(
                "          with friction (Cundall–Strack μ = 0.2, turning disks): {:.2} M particle-steps/s, {:.2}x the frictionless step's cost",
                f.particle_steps_per_second / 1e6,
                t.particle_steps_per_second / f.particle_steps_per_second
            );
        }
        report.throughput.push(t);
        report.frictional.push(f);
    }
    if cases {
        if print {
            println!("time to equilibrium, default case (settle + every height):");
        }
        for method in ["fire", "damped"] {
            let c = time_default_case(method);
            if print {
                println!("{}", c.line(&c.solver, 7));
            }
            report.cases.push(c);
        }
    }
    if let Some(n) = final_particles {
        if print {
            println!(
                "time to equilibrium, final-model study (table 4.3: 5 cases × 4 heights, N = {n}; the three case files in turn, a file's cases at once):"
            );
        }
        let study = time_final_model_study(n);
        if print {
            for c in &study.cases {
                println!("{}", c.line(&format!("{} ({})", c.case, c.solver), 46));
            }
            println!("  {:<46} {:>8.2} s", "the whole study", study.seconds);
        }
        report.final_model_study = Some(study);
    }
    report
}
