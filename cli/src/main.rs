//! The `towspread` command line: the arguments, exit codes and the
//! terminal; the runs themselves are the library's (`towspread::runner`).

mod args;
mod terminal;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;

use towspread::case::{Case, CaseError};
use towspread::geometry::BarGeometry;
use towspread::io::{csvfiles, write_atomic};
use towspread::math::{MM, Real};
use towspread::runner::Silent;
use towspread::runner::fit::{Evaluation, FitSpec, fit};
use towspread::runner::{Measured, Outcome, RunError, Shard, Study, merge_shards, rewrite_report};
use towspread::simulation::{Simulation, SimulationError};
use towspread::solver::StopFlag;
use towspread::{bench, wilson};

use args::{Cli, Command};
use terminal::{Show, StudyTerminal};

/// An error with its exit code: 2 for bad input, 1 for a failed run.
struct Failure {
    code: u8,
    message: String,
}

impl Failure {
    fn input(e: impl std::fmt::Display) -> Self {
        Self {
            code: 2,
            message: e.to_string(),
        }
    }
    fn runtime(e: impl std::fmt::Display) -> Self {
        Self {
            code: 1,
            message: e.to_string(),
        }
    }
}

impl From<RunError> for Failure {
    fn from(e: RunError) -> Self {
        let code = match e {
            RunError::Input(_) => 2,
            RunError::Runtime(_) => 1,
            RunError::Interrupted(_) => INTERRUPTED,
        };
        Self {
            code,
            message: e.message().to_string(),
        }
    }
}

/// Exit code of a run stopped by SIGINT/SIGTERM (128 + SIGINT).
const INTERRUPTED: u8 = 130;

/// The flag SIGINT/SIGTERM set (installed once by [`stop_flag`]).
fn stop_flag() -> StopFlag {
    static FLAG: std::sync::OnceLock<StopFlag> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = StopFlag::default();
        let f = flag.clone();
        let first = std::sync::atomic::AtomicBool::new(true);
        let handler = ctrlc::set_handler(move || {
            if first.swap(false, std::sync::atomic::Ordering::SeqCst) {
                eprintln!("\ninterrupted: stopping at the next check (again to quit at once)");
                f.set();
            } else {
                std::process::exit(i32::from(INTERRUPTED));
            }
        });
        if let Err(e) = handler {
            eprintln!(
                "warning: cannot catch Ctrl-C ({e}); an interrupted run keeps its finished heights"
            );
        }
        flag
    })
    .clone()
}

/// For tests: `TOWSPREAD_STOP_AFTER_HEIGHTS=k` stops a run as Ctrl-C would
/// once it has finished its k-th height (counted from the first height of
/// the case, so a resumed run counts the heights done before too).
fn stop_after_heights() -> Option<usize> {
    std::env::var("TOWSPREAD_STOP_AFTER_HEIGHTS")
        .ok()
        .and_then(|v| v.parse().ok())
}

impl From<CaseError> for Failure {
    fn from(e: CaseError) -> Self {
        Self::input(e)
    }
}

fn main() -> ExitCode {
    // A closed pipe (`towspread run | head`) ends the program quietly, as it
    // does any Unix tool, instead of a panic at the next line printed. The
    // files are written atomically, so this leaves no half-written output.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE at the start of
    // main, before any thread exists, is what every C program starts with.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    // Run everything on a worker of the thread pool (RAYON_NUM_THREADS
    // threads): the engine's parallel regions, several per step, then start
    // on a worker instead of being handed across threads from outside the
    // pool, which costs tens of microseconds each.
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("thread pool");
    pool.install(|| {
        // The per-step regions of one run go to a spinning helper team
        // (towspread::team); TOWSPREAD_TEAM=0 leaves them on rayon.
        let threads = rayon::current_num_threads();
        let team = std::env::var("TOWSPREAD_TEAM").map_or(true, |v| v != "0");
        towspread::team::enable(team && threads > 1, threads - 1);
        run_command(cli)
    })
}

fn run_command(cli: Cli) -> ExitCode {
    let result = match cli.command {
        Command::Run {
            case,
            out,
            sets,
            quiet,
            measurements,
            report,
            resume,
            initial,
            seeds,
            shard,
        } => match resume {
            Some(dir) => resume_run(&dir, quiet, measurements.as_deref(), report),
            None => study(
                case.as_deref(),
                out,
                &with_seeds(sets, seeds),
                measurements.as_deref(),
                report,
                initial.as_deref(),
                shard.as_deref(),
            )
            .and_then(|s| run_study(s, quiet)),
        },
        Command::Merge { out, dirs, quiet } => merge_cmd(&out, &dirs, quiet),
        Command::Fit {
            case,
            measurements,
            param,
            range,
            tolerance,
            max_evaluations,
            seeds,
            sets,
            out,
            quiet,
        } => fit_cmd(
            case.as_deref(),
            &measurements,
            FitSpec {
                tolerance: tolerance.unwrap_or(0.01 * (range[1] - range[0]).abs()),
                range: (range[0], range[1]),
                key: param,
                max_evaluations,
            },
            &with_seeds(sets, seeds),
            out,
            quiet,
        ),
        Command::Report { dir, measurements } => report_cmd(&dir, measurements.as_deref()),
        Command::Check { case, sets } => check(case.as_deref(), &sets),
        Command::Wilson {
            area_mm2,
            height_mm,
        } => wilson_table(area_mm2, &height_mm),
        Command::Forces {
            case,
            positions,
            height_mm,
            out,
            sets,
        } => forces(&case, &positions, height_mm, &out, &sets),
        Command::Bench {
            sizes,
            work,
            no_cases,
            final_particles,
            json,
            steps,
            repeat,
            export_lammps,
            check_steps,
            chain_segments,
            chain_steps,
        } => match export_lammps {
            Some(dir) => export_lammps_cmd(&dir, &sizes, check_steps),
            None => {
                let study = (!no_cases && final_particles > 0).then_some(final_particles);
                let chains = (&chain_segments[..], chain_steps);
                bench_cmd(
                    &sizes,
                    work,
                    steps,
                    repeat as usize,
                    !no_cases,
                    study,
                    chains,
                    json,
                )
            }
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

/// The `--set` overrides with `--seeds N` as `ensemble.seeds = N`.
fn with_seeds(sets: Vec<String>, seeds: Option<u32>) -> Vec<String> {
    sets.into_iter()
        .chain(seeds.map(|n| format!("ensemble.seeds={n}")))
        .collect()
}

fn load_case(path: Option<&Path>, sets: &[String]) -> Result<Case, Failure> {
    Ok(match path {
        Some(p) => Case::from_file(p, sets)?,
        None => Case::default_case(sets)?,
    })
}

fn simulation_error(e: SimulationError) -> Failure {
    match e {
        SimulationError::Geometry(g) => Failure::input(g),
        other => Failure::runtime(other),
    }
}

/// The study `towspread run` asks for.
fn study(
    case_path: Option<&Path>,
    out: Option<PathBuf>,
    sets: &[String],
    measurements_path: Option<&Path>,
    report_flag: bool,
    initial: Option<&Path>,
    shard: Option<&str>,
) -> Result<Study, Failure> {
    let shard = shard.map(Shard::parse).transpose()?;
    let case = load_case(case_path, sets)?;
    let out = out.unwrap_or_else(|| {
        let stem = case_path
            .and_then(|p| p.file_stem())
            .and_then(|s| s.to_str())
            .unwrap_or("default");
        PathBuf::from("out").join(stem)
    });
    let mut study = Study::new(case, &out);
    if let Some(p) = measurements_path {
        study = study.measurements(p)?;
    }
    if out.exists() && !out.is_dir() {
        return Err(Failure::input(format!(
            "output directory {} exists and is not a directory",
            out.display()
        )));
    }
    if let Some(p) = initial {
        study = study.initial(p)?;
    }
    if let Some(s) = shard {
        study = study.shard(s);
    }
    Ok(study.report(report_flag))
}

/// `towspread fit`: the search, then the value, its uncertainty and the
/// residuals.
fn fit_cmd(
    case_path: Option<&Path>,
    measurements: &Path,
    spec: FitSpec,
    sets: &[String],
    out: Option<PathBuf>,
    quiet: bool,
) -> Result<(), Failure> {
    let case = load_case(case_path, sets)?;
    let points = Measured::read(measurements)?.points;
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("fit_{}", spec.key)));
    if !quiet {
        println!(
            "towspread fit: {} over [{}, {}] to {} ({} heights), tolerance {}, at most {} evaluations",
            spec.key,
            spec.range.0,
            spec.range.1,
            measurements.display(),
            points.len(),
            spec.tolerance,
            spec.max_evaluations
        );
    }
    let key = spec.key.clone();
    let said = move |e: &Evaluation| {
        if !quiet {
            println!(
                "  {key} = {:<12.6} objective {:.4e} mm²  spreads {:?} mm",
                e.value,
                e.objective,
                e.spreads_mm
                    .iter()
                    .map(|w| (w * 1e4).round() / 1e4)
                    .collect::<Vec<_>>()
            );
        }
    };
    let outcome = fit(&case, &points, &spec, &out, &Silent, &said)?;
    terminal::print_fit(&outcome, &out);
    Ok(())
}

/// `towspread merge OUT DIR...`: the shards joined, the study's tables
/// written (nothing is run).
fn merge_cmd(out: &Path, dirs: &[PathBuf], quiet: bool) -> Result<(), Failure> {
    let study = merge_shards(out, dirs)?;
    run_study(study, quiet)
}

/// `run --resume DIR`: the case as run (DIR/case.toml), continued from
/// the checkpoints in DIR (or its sweep folders).
fn resume_run(
    dir: &Path,
    quiet: bool,
    measurements_path: Option<&Path>,
    report_flag: bool,
) -> Result<(), Failure> {
    let study = Study::resume(dir, measurements_path)?.report(report_flag);
    run_study(study, quiet)
}

/// Run a case or its sweep, showing it on the terminal.
fn run_study(study: Study, quiet: bool) -> Result<(), Failure> {
    let show = Show {
        quiet,
        progress: !quiet && std::io::stdout().is_terminal(),
    };
    let out = study.out().to_path_buf();
    let study = study
        .stop(stop_flag())
        .stop_after_heights(stop_after_heights());
    match study.run(&StudyTerminal(show))? {
        Outcome::AlreadyComplete => {
            println!("{}: already complete, nothing to resume", out.display());
        }
        Outcome::Case(_) => {}
        Outcome::Shard(s) => {
            terminal::print_shard(&s, quiet, &out);
            if let Some(e) = s.error() {
                return Err(e.into());
            }
        }
        Outcome::Ensemble(e) => {
            terminal::print_ensemble(&e, quiet, &out);
            if let Some(e) = e.error() {
                return Err(e.into());
            }
        }
        Outcome::Sweep(s) => {
            terminal::print_sweep(&s, quiet, &out);
            if let Some(e) = s.error() {
                return Err(e.into());
            }
        }
    }
    Ok(())
}

/// `towspread report DIR`: redraw the pictures of a finished run from its
/// files, optionally compare with measurements, write report.html.
fn report_cmd(dir: &Path, measurements_path: Option<&Path>) -> Result<(), Failure> {
    let done = rewrite_report(dir, measurements_path)?;
    if let Some(c) = &done.comparison {
        terminal::print_comparison(c);
    }
    println!("wrote {}", done.report.display());
    Ok(())
}

fn check(case_path: Option<&Path>, sets: &[String]) -> Result<(), Failure> {
    let case = load_case(case_path, sets)?;
    let sim = Simulation::new(case.spec()).map_err(simulation_error)?;
    let n = &sim.numerics;
    let spec = &sim.spec;
    println!("case: {} — valid", case.name);
    if let Some(sweep) = case.sweep()? {
        println!(
            "sweep of {} over {} values:",
            sweep.key,
            sweep.variants.len()
        );
        for v in &sweep.variants {
            println!("  {}", v.label);
        }
        println!("derived setup of the first value:");
    }
    println!(
        "particles {} (radius {:.4} µm, {:.3} filaments each), tension {:?}, clamp {:?}, solver {}",
        spec.particles,
        spec.material.particle_radius(spec.particles) * 1e6,
        spec.material.filaments as Real / spec.particles as Real,
        spec.tension,
        spec.clamp,
        sim.relaxer().name()
    );
    println!(
        "stiffness {:.4e} N/m, contact time {:.4e} s, time step {:.4e} s, restitution {:.4} (bar {:.4})",
        n.stiffness, n.contact_time, n.time_step, n.restitution, n.wall_restitution
    );
    println!("    h mm   beta deg      d mm    h_p mm   Wilson mm   virtual damping kg/s");
    let mut heights = vec![spec.solver.settle_height];
    heights.extend(&spec.heights);
    for (k, &h) in heights.iter().enumerate() {
        let g =
            BarGeometry::new(spec.clamp_distance, spec.bar_radius, h).map_err(Failure::input)?;
        let damping = if k == 0 {
            spec.solver.settle_virtual_damping
        } else {
            spec.solver.virtual_damping
        };
        let field = sim.field(h, damping).map_err(simulation_error)?;
        println!(
            "{:>8.2} {:>10.4} {:>9.4} {:>9.5} {:>11.4} {:>22.4e}{}",
            h * 1e3,
            g.beta_deg(),
            g.free_length * 1e3,
            g.contact_length * 1e3,
            wilson::spread_width(spec.material.cross_section, h) * 1e3,
            field.virtual_damping,
            if k == 0 { "   (settling)" } else { "" }
        );
    }
    Ok(())
}

fn wilson_table(area_mm2: Real, heights: &[Real]) -> Result<(), Failure> {
    if !(area_mm2.is_finite() && area_mm2 > 0.0) {
        return Err(Failure::input(format!(
            "invalid `--area-mm2` = {area_mm2}: a positive finite number"
        )));
    }
    println!("    h mm   Wilson w mm");
    for &h in heights {
        if !(h.is_finite() && h > 0.0) {
            return Err(Failure::input(format!(
                "invalid `--height-mm` = {h}: a positive finite number"
            )));
        }
        println!("{:>8.3} {:>13.4}", h, wilson::spread_width(area_mm2, h));
    }
    Ok(())
}

fn forces(
    case_path: &Path,
    positions: &Path,
    h_mm: Real,
    out: &Path,
    sets: &[String],
) -> Result<(), Failure> {
    let case = load_case(Some(case_path), sets)?;
    if !(h_mm.is_finite() && h_mm > 0.0) {
        return Err(Failure::input(format!(
            "invalid `--height-mm` = {h_mm}: a positive finite number"
        )));
    }
    let state = csvfiles::read_positions(positions).map_err(Failure::input)?;
    let sim = Simulation::with_state(case.spec(), Some(state)).map_err(simulation_error)?;
    let field = sim
        .field(h_mm * MM, 0.0)
        .map_err(simulation_error)?
        .without_dissipation();
    // Forces in input order: a fresh list over an unsorted copy.
    let mut p = sim.particles.clone();
    let mut list = towspread::neighbor::VerletList::new(sim.list.skin);
    list.rebuild(&mut p);
    let b = field.breakdown(&p, &list);
    let order = p.order_by_id();
    let reorder = |v: &Vec<Real>| order.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let b = towspread::force::ForceBreakdown {
        contact_x: reorder(&b.contact_x),
        contact_y: reorder(&b.contact_y),
        wall_x: reorder(&b.wall_x),
        wall_y: reorder(&b.wall_y),
        tension_x: reorder(&b.tension_x),
        tension_y: reorder(&b.tension_y),
        damping_x: reorder(&b.damping_x),
        damping_y: reorder(&b.damping_y),
        contacts: order.iter().map(|&i| b.contacts[i]).collect(),
    };
    write_atomic(out, csvfiles::forces_csv(&b).as_bytes())
        .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", out.display())))?;
    println!("wrote {} rows to {}", order.len(), out.display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn bench_cmd(
    sizes: &[usize],
    work: f64,
    steps: Option<u64>,
    repeat: usize,
    cases: bool,
    study: Option<usize>,
    (chain_segments, chain_steps): (&[usize], u64),
    json: bool,
) -> Result<(), Failure> {
    if let Some(n) = study {
        for (_, sets) in bench::final_model_study(n) {
            Case::default_case(&sets).map_err(|e| {
                Failure::input(format!(
                    "invalid `--final-particles` = {n} (0 skips the study): {e}"
                ))
            })?;
        }
    }
    let mut report = bench::run_with(sizes, work, steps, repeat, cases, study, !json);
    bench::run_chains(&mut report, chain_segments, chain_steps, !json);
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("bench report serialises")
        );
    }
    Ok(())
}

fn export_lammps_cmd(dir: &Path, sizes: &[usize], check_steps: u64) -> Result<(), Failure> {
    for &n in sizes {
        if n < 2 {
            return Err(Failure::input(format!(
                "invalid `--sizes` = {n}: at least 2 particles"
            )));
        }
        let f = bench::lammps::export(dir, n, check_steps).map_err(Failure::runtime)?;
        println!(
            "N = {n}: {}, {}; check state ({} contacts, {} on the bar): {}, {}, {}",
            f.data.display(),
            f.params.display(),
            f.check_contacts.0,
            f.check_contacts.1,
            f.check_data.display(),
            f.check_positions.display(),
            f.check_case.display()
        );
    }
    Ok(())
}
