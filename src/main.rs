//! The `towspread` command line (I/O only; the physics is in the library).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use rayon::prelude::*;

use towspread::case::{Case, CaseError};
use towspread::geometry::BarGeometry;
use towspread::io::checkpoint::{self, Checkpoint};
use towspread::io::measurements::{self, Comparison, Measurement};
use towspread::io::outputs::{self, HeightInfo, RunInfo};
use towspread::io::summary::{Protocol, Summary, Timing, to_json};
use towspread::io::table::NumTable;
use towspread::io::{csvfiles, fieldfiles, height_dir, report, write_atomic};
use towspread::math::{MM, Real};
use towspread::simulation::InitialState;
use towspread::simulation::{HeightResult, Simulation, SimulationError};
use towspread::solver::{ProgressHook, StopFlag};
use towspread::{bench, fields, wilson};

#[derive(Parser)]
#[command(
    name = "towspread",
    version,
    about = "DEM simulation of a fibre tow spreading over a spreader bar"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case (the built-in default when CASE is omitted).
    Run {
        /// Case file (TOML).
        case: Option<PathBuf>,
        /// Output folder (default: out/<case file stem>, out/default for the built-in case).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a case key, value in TOML: --set model.particles=1000
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Print only errors and the final table (no progress bars).
        #[arg(long)]
        quiet: bool,
        /// Measured spreads to compare with (CSV: h_mm, spread_mm, sd_mm, optional label).
        #[arg(long, value_name = "FILE.csv")]
        measurements: Option<PathBuf>,
        /// Write report.html in the output folder at the end (as output.report = true).
        #[arg(long)]
        report: bool,
        /// Continue an interrupted run or sweep in DIR (its case.toml and
        /// checkpoints) from its last finished height; finished sweep
        /// values are kept as they are.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["case", "out", "sets", "initial"])]
        resume: Option<PathBuf>,
        /// Start from this particle configuration instead of the hexagonal
        /// bundle (CSV with columns x_mm, y_mm, radius_um, e.g. a particles.csv).
        #[arg(long, value_name = "FILE.csv")]
        initial: Option<PathBuf>,
    },
    /// Write DIR/report.html for a finished run folder (redrawing its pictures).
    Report {
        /// The run's output folder (holds summary.json).
        dir: PathBuf,
        /// Measured spreads to compare with; updates summary.json's comparison.
        #[arg(long, value_name = "FILE.csv")]
        measurements: Option<PathBuf>,
    },
    /// Validate a case and print the derived setup per height.
    Check {
        case: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Wilson's analytical spread width w = (12 A h)^(1/3).
    Wilson {
        /// Tow cross-section A, mm².
        #[arg(long)]
        area_mm2: Real,
        /// Heights h, mm.
        #[arg(long, num_args = 1.., required = true)]
        height_mm: Vec<Real>,
    },
    /// Static forces on every particle of a given configuration (for
    /// comparison with other DEM codes).
    Forces {
        case: PathBuf,
        /// CSV with columns x_mm, y_mm, radius_um (e.g. a particles.csv).
        #[arg(long)]
        positions: PathBuf,
        /// Height h, mm.
        #[arg(long)]
        height_mm: Real,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Throughput (particle-steps/s) and time to equilibrium.
    Bench {
        /// Particle counts for the throughput runs.
        #[arg(long, num_args = 1.., default_values_t = vec![500usize, 3000, 30000, 300000])]
        sizes: Vec<usize>,
        /// Particle-steps per throughput measurement.
        #[arg(long, default_value_t = 3.0e7)]
        work: f64,
        /// Skip the time-to-equilibrium runs.
        #[arg(long)]
        no_cases: bool,
        /// Particles of the final-model study's time to equilibrium (the
        /// thesis's table 4.3, five cases; 3000 is the real tow, ~2.5 min
        /// on two cores); 0 skips it.
        #[arg(long, default_value_t = 500)]
        final_particles: usize,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Time exactly this many steps at every size (after the usual
        /// warm-up of steps/10), instead of `--work / N`.
        #[arg(long)]
        steps: Option<u64>,
        /// Time every size this many times over, one pile, one run after
        /// the other, and report the best and the median (the machine's
        /// noise in one command).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
        repeat: u64,
        /// Write the benchmark pile of every size as LAMMPS input
        /// (bench/lammps/) into DIR, and run nothing.
        #[arg(long, value_name = "DIR")]
        export_lammps: Option<PathBuf>,
        /// Damped steps before the state exported for the force cross-check.
        #[arg(long, default_value_t = 2000)]
        check_steps: u64,
    },
}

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

/// Whether `dir/summary.json` says its run is complete.
fn is_complete(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["complete"] == true)
}

/// The case as run, saved beside its outputs for `run --resume`.
const CASE_COPY: &str = "case.toml";
/// The `--initial` configuration, copied for `run --resume`.
const INITIAL_COPY: &str = "initial.csv";
/// The `--measurements` file, copied for `run --resume`.
const MEASUREMENTS_COPY: &str = "measurements.csv";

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
        } => match resume {
            Some(dir) => resume_run(&dir, quiet, measurements.as_deref(), report),
            None => run(
                case.as_deref(),
                out,
                &sets,
                quiet,
                measurements.as_deref(),
                report,
                initial.as_deref(),
            ),
        },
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
        } => match export_lammps {
            Some(dir) => export_lammps_cmd(&dir, &sizes, check_steps),
            None => {
                let study = (!no_cases && final_particles > 0).then_some(final_particles);
                bench_cmd(&sizes, work, steps, repeat as usize, !no_cases, study, json)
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

const TABLE_HEADER: &str = "    h mm   beta deg  spread mm  spread95 mm  Wilson mm  thick mm  iterations  conv  max resid  time s";

fn table_row(r: &HeightResult) -> String {
    format!(
        "{:>8.2} {:>10.3} {:>10.4} {:>12.4} {:>10.4} {:>9.4} {:>11} {:>5} {:>10.2e} {:>7.2}",
        r.h_mm,
        r.beta_deg,
        r.spread_mm,
        r.spread95_mm,
        r.wilson_mm,
        r.thickness_mm,
        r.iterations,
        if r.converged { "yes" } else { "NO" },
        r.max_residual,
        r.seconds
    )
}

fn run(
    case_path: Option<&Path>,
    out: Option<PathBuf>,
    sets: &[String],
    quiet: bool,
    measurements_path: Option<&Path>,
    report_flag: bool,
    initial: Option<&Path>,
) -> Result<(), Failure> {
    let mut case = load_case(case_path, sets)?;
    let measured: Option<Vec<Measurement>> = measurements_path
        .map(measurements::read)
        .transpose()
        .map_err(Failure::input)?;
    let show_progress = !quiet && std::io::stdout().is_terminal();
    let out = out.unwrap_or_else(|| {
        let stem = case_path
            .and_then(|p| p.file_stem())
            .and_then(|s| s.to_str())
            .unwrap_or("default");
        PathBuf::from("out").join(stem)
    });
    if out.exists() && !out.is_dir() {
        return Err(Failure::input(format!(
            "output directory {} exists and is not a directory",
            out.display()
        )));
    }
    let initial_state = match initial {
        Some(p) => {
            let state = csvfiles::read_positions(p).map_err(Failure::input)?;
            // The case as run has the file's particle count.
            case.model.particles = state.2.len();
            case.validate()?;
            Some(state)
        }
        None => None,
    };
    start_run(
        &case,
        &out,
        initial_state,
        initial,
        &Resume::No,
        &RunFlags {
            quiet,
            show_progress,
            measured: measured.as_deref(),
            measurements_path,
            report: report_flag,
        },
    )
}

/// Flags of `run` shared by every case of a sweep.
struct RunFlags<'a> {
    quiet: bool,
    show_progress: bool,
    measured: Option<&'a [Measurement]>,
    measurements_path: Option<&'a Path>,
    report: bool,
}

/// Whether a run starts afresh or continues the folder's checkpoints.
#[derive(PartialEq)]
enum Resume {
    No,
    Yes,
}

/// A simulation for `case` in `dir`: restored from `dir/checkpoint.bin`
/// when resuming and there is one (with the stages done), else fresh.
fn prepare(
    case: &Case,
    dir: &Path,
    initial: Option<InitialState>,
    resume: &Resume,
) -> Result<(Simulation, Option<Checkpoint>), Failure> {
    let mut sim = Simulation::with_state(case.spec(), initial).map_err(simulation_error)?;
    if *resume == Resume::No {
        return Ok((sim, None));
    }
    let Some(c) = Checkpoint::read(dir).map_err(Failure::input)? else {
        return Ok((sim, None));
    };
    if c.results.len() > case.setup.heights_mm.len() {
        return Err(Failure::input(format!(
            "{}: {} heights done, the case has {}",
            dir.display(),
            c.results.len(),
            case.setup.heights_mm.len()
        )));
    }
    sim.restore(c.state.clone())
        .map_err(|e| Failure::input(format!("{}: {e}", dir.display())))?;
    sim.settled = Some(c.settled.clone());
    Ok((sim, Some(c)))
}

/// Run a case or its sweep into `out` (afresh, or resuming its folder).
fn start_run(
    case: &Case,
    out: &Path,
    initial_state: Option<InitialState>,
    initial_path: Option<&Path>,
    resume: &Resume,
    flags: &RunFlags,
) -> Result<(), Failure> {
    let &RunFlags {
        quiet,
        show_progress,
        measured,
        measurements_path,
        report: report_flag,
    } = flags;
    let measured = measured.map(<[Measurement]>::to_vec);
    let stop = stop_flag();
    // Saved once every check has passed (a refused case writes nothing).
    let save_case = || -> Result<(), Failure> {
        if *resume == Resume::Yes {
            return Ok(());
        }
        std::fs::create_dir_all(out).map_err(|e| {
            Failure::runtime(format!(
                "cannot create output directory {}: {e}",
                out.display()
            ))
        })?;
        let text = toml::to_string(case).map_err(Failure::runtime)?;
        write_atomic(&out.join(CASE_COPY), text.as_bytes()).map_err(|e| {
            Failure::runtime(format!(
                "cannot write {}: {e}",
                out.join(CASE_COPY).display()
            ))
        })?;
        let copies = [
            (initial_path, INITIAL_COPY),
            (measurements_path, MEASUREMENTS_COPY),
        ];
        for (p, name) in copies {
            let Some(p) = p else { continue };
            std::fs::copy(p, out.join(name)).map_err(|e| {
                Failure::runtime(format!(
                    "cannot copy {} into {}: {e}",
                    p.display(),
                    out.display()
                ))
            })?;
        }
        Ok(())
    };
    let Some(sweep) = case.sweep()? else {
        if *resume == Resume::Yes && is_complete(out) {
            println!("{}: already complete, nothing to resume", out.display());
            return Ok(());
        }
        let (mut sim, restored) = prepare(case, out, initial_state, resume)?;
        save_case()?;
        sim.stop = Some(stop.clone());
        let opts = RunOptions {
            quiet,
            label: "",
            show_progress,
            measured: measured.as_deref(),
            measurements_path,
            report: report_flag,
        };
        return run_case(case, sim, out, &opts, restored).map(|_| ());
    };
    // Every variant is built (and so checked) before anything is written;
    // finished ones (when resuming) are read back instead of run.
    enum Job {
        Done(Vec<HeightResult>),
        Run(Box<(Simulation, Option<Checkpoint>)>),
    }
    let jobs = sweep
        .variants
        .iter()
        .map(|v| {
            let dir = out.join(&v.label);
            if *resume == Resume::Yes && is_complete(&dir) {
                let c = Checkpoint::read(&dir)
                    .map_err(Failure::input)?
                    .ok_or_else(|| {
                        Failure::input(format!(
                            "{}: complete, but no checkpoint.bin",
                            dir.display()
                        ))
                    })?;
                return Ok(Job::Done(c.results));
            }
            let (mut sim, restored) = prepare(&v.case, &dir, initial_state.clone(), resume)?;
            sim.stop = Some(stop.clone());
            Ok(Job::Run(Box::new((sim, restored))))
        })
        .collect::<Result<Vec<_>, Failure>>()?;
    save_case()?;
    if !quiet {
        println!(
            "towspread: {} — sweep of {} over {} values, run {} at a time",
            case.name,
            sweep.key,
            sweep.variants.len(),
            rayon::current_num_threads()
        );
    }
    // Whole-case parallelism: the variants are independent runs (they keep
    // the cores busy; the helper team would only compete with them).
    towspread::team::enable(false, 0);
    let outcomes: Vec<Result<Vec<HeightResult>, Failure>> = sweep
        .variants
        .par_iter()
        .zip(jobs)
        .map(|(v, job)| {
            let (sim, restored) = match job {
                Job::Done(results) => return Ok(results),
                Job::Run(job) => *job,
            };
            let opts = RunOptions {
                quiet: true,
                label: &v.label,
                show_progress: false,
                measured: measured.as_deref(),
                measurements_path,
                report: report_flag,
            };
            run_case(&v.case, sim, &out.join(&v.label), &opts, restored)
        })
        .collect();
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    let mut interrupted = 0;
    for (v, outcome) in sweep.variants.iter().zip(outcomes) {
        match outcome {
            Ok(results) => rows.push((v.value.clone(), results)),
            Err(f) if f.code == INTERRUPTED => interrupted += 1,
            Err(f) => failures.push(format!("{}: {}", v.label, f.message)),
        }
    }
    if interrupted > 0 {
        let mut message = format!(
            "interrupted: {} of {} sweep values finished; the finished heights are saved. Continue with: towspread run --resume {}",
            rows.len(),
            sweep.variants.len(),
            out.display()
        );
        if !failures.is_empty() {
            message.push_str(&format!("\nfailed:\n  {}", failures.join("\n  ")));
        }
        return Err(Failure {
            code: INTERRUPTED,
            message,
        });
    }
    let table = csvfiles::sweep_csv(&sweep.key, &rows);
    write_atomic(&out.join("sweep.csv"), table.as_bytes())
        .map_err(|e| Failure::runtime(format!("cannot write sweep.csv: {e}")))?;
    println!("{:>24} {TABLE_HEADER}", sweep.key);
    for (value, results) in &rows {
        for r in results {
            println!("{value:>24} {}", table_row(r));
        }
    }
    if failures.is_empty() {
        if !quiet {
            println!(
                "results in {} (sweep.csv and one folder per value)",
                out.display()
            );
        }
        Ok(())
    } else {
        Err(Failure::runtime(format!(
            "{} of {} sweep values failed:\n  {}",
            failures.len(),
            sweep.variants.len(),
            failures.join("\n  ")
        )))
    }
}

/// Run one case into `out`: settle, then every height, rewriting the
/// summary after each. `label` prefixes progress lines (sweeps).
/// How one case of a run is run and reported.
struct RunOptions<'a> {
    /// Print only the final table (or, with a label, one line per height).
    quiet: bool,
    /// `key=value` of a sweep member, empty otherwise.
    label: &'a str,
    show_progress: bool,
    measured: Option<&'a [Measurement]>,
    measurements_path: Option<&'a Path>,
    /// Write `report.html` at the end.
    report: bool,
}

fn run_case(
    case: &Case,
    mut sim: Simulation,
    out: &Path,
    opts: &RunOptions,
    restored: Option<Checkpoint>,
) -> Result<Vec<HeightResult>, Failure> {
    let RunOptions {
        quiet,
        label,
        show_progress,
        measured,
        measurements_path,
        report: report_flag,
    } = *opts;
    let run_info = RunInfo::from_case(case, sim.relaxer());
    std::fs::create_dir_all(out).map_err(|e| {
        Failure::runtime(format!(
            "cannot create output directory {}: {e}",
            out.display()
        ))
    })?;
    let protocol = Protocol::of(&sim);
    if !quiet {
        println!(
            "towspread: {} ({} particles, solver {})",
            case.name, case.model.particles, protocol.solver
        );
        println!(
            "stiffness {:.4e} N/m, time step {:.4e} s, restitution {:.3}; output in {}",
            protocol.numerics.stiffness,
            protocol.numerics.time_step,
            protocol.numerics.restitution,
            out.display()
        );
    }
    let started = Instant::now();
    let mut output_time = Duration::ZERO;
    let output_failure = |e: outputs::OutputError| Failure::runtime(format!("cannot write {e}"));
    let write = |path: &Path, text: &str| {
        write_atomic(path, text.as_bytes())
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))
    };
    let summary_full = |results: &[HeightResult],
                        settled: Option<&HeightResult>,
                        complete,
                        comparison: Option<&Comparison>,
                        timing: Option<Timing>| {
        to_json(&Summary {
            program: "towspread",
            version: env!("CARGO_PKG_VERSION"),
            case,
            protocol: protocol.clone(),
            settled,
            results,
            complete,
            measurements: comparison,
            timing,
        })
    };
    let summary_of = |results: &[HeightResult], settled: Option<&HeightResult>, complete| {
        summary_full(results, settled, complete, None, None)
    };
    let stop_rule = sim.relaxer().stop_rule();
    let bar = |stage: String| show_progress.then(|| StageProgress::new(stage, stop_rule));
    let interrupted = |stage: &str| {
        let whole = if label.is_empty() {
            out.to_path_buf()
        } else {
            out.parent().unwrap_or(out).to_path_buf()
        };
        Failure {
            code: INTERRUPTED,
            message: format!(
                "interrupted during {stage}; the heights finished before are saved in {}. Continue with: towspread run --resume {}",
                out.display(),
                whole.display()
            ),
        }
    };
    let checkpoint = |sim: &Simulation, settled: &HeightResult, results: &[HeightResult]| {
        Checkpoint {
            settled: settled.clone(),
            results: results.to_vec(),
            state: sim.state(),
        }
        .write(out)
        .map_err(|e| {
            Failure::runtime(format!(
                "cannot write {}: {e}",
                out.join(checkpoint::FILE_NAME).display()
            ))
        })
    };
    let (settled, mut results) = match restored {
        Some(c) => {
            if !quiet {
                println!(
                    "resuming after {} of {} heights",
                    c.results.len(),
                    case.setup.heights_mm.len()
                );
                println!("{TABLE_HEADER}");
                for r in &c.results {
                    println!("{}", table_row(r));
                }
            }
            (c.settled, c.results)
        }
        None => {
            let progress = bar(format!("settling h = {} mm", case.solver.settle_height_mm));
            sim.progress = progress.as_ref().map(StageProgress::hook);
            let settled = sim.settle();
            if let Some(p) = progress {
                p.finish();
            }
            let settled = match settled {
                Err(SimulationError::Interrupted { stage, .. }) => return Err(interrupted(&stage)),
                other => other.map_err(simulation_error)?,
            };
            checkpoint(&sim, &settled, &[])?;
            if !quiet {
                println!(
                    "settled at h = {} mm: spread {:.4} mm after {} iterations ({:.2} s)",
                    settled.h_mm, settled.spread_mm, settled.iterations, settled.seconds
                );
                println!("{TABLE_HEADER}");
            }
            (settled, Vec::new())
        }
    };
    let stop_after = stop_after_heights();
    for k in results.len()..case.setup.heights_mm.len() {
        let progress = bar(format!("h = {} mm", case.setup.heights_mm[k]));
        sim.progress = progress.as_ref().map(StageProgress::hook);
        let r = sim.run_height(k);
        if let Some(p) = progress {
            p.finish();
        }
        let mut r = match r {
            Ok(r) => r,
            Err(e) => {
                write(
                    &out.join("summary.json"),
                    &summary_of(&results, Some(&settled), false),
                )?;
                // The finished heights' spread picture and ParaView collection
                // are still useful; the run's own error is the one to report.
                let infos: Vec<HeightInfo> = results.iter().map(HeightInfo::of).collect();
                if let Err(o) = outputs::run_outputs(out, &infos, &run_info, None) {
                    eprintln!("warning: cannot write {o}");
                }
                if let SimulationError::Interrupted { stage, .. } = &e {
                    return Err(interrupted(stage));
                }
                return Err(simulation_error(e));
            }
        };
        let dir = out.join(height_dir(r.h_mm));
        std::fs::create_dir_all(&dir)
            .map_err(|e| Failure::runtime(format!("cannot create {}: {e}", dir.display())))?;
        let pictures = run_info.plots || run_info.vtk;
        let mut field_columns = None;
        let mut particles_text = None;
        if case.output.particles || pictures {
            let records = sim.records(r.h_mm * MM).map_err(simulation_error)?;
            particles_text = Some(csvfiles::particles_csv(&records));
        }
        if case.output.particles
            && let Some(text) = &particles_text
        {
            write(&dir.join("particles.csv"), text)?;
        }
        if case.output.history {
            write(&dir.join("history.csv"), &csvfiles::history_csv(&r.history))?;
        }
        if !r.converged {
            eprintln!(
                "warning: {label} h = {} mm did not converge within solver.max_steps = {}",
                r.h_mm, case.solver.max_steps
            );
        }
        if case.output.fields {
            let f = fields::of_simulation(&sim, sim.spec.heights[k], &case.output.field_settings())
                .map_err(Failure::runtime)?;
            write(&dir.join("fields.csv"), &fieldfiles::fields_csv(&f))?;
            write(&dir.join("cg.csv"), &fieldfiles::cg_csv(&f.cg))?;
            field_columns = Some(fieldfiles::field_columns(&f));
            r.fields = Some(f.summary);
        }
        if pictures {
            let t0 = Instant::now();
            let table = particles_text
                .as_deref()
                .map(|text| NumTable::parse(text, "particles"))
                .transpose()
                .map_err(Failure::runtime)?
                .map(|mut t| {
                    // The Voronoi fields, when computed, are scalars to show too.
                    for (name, values) in field_columns.take().unwrap_or_default() {
                        t.names.push(name);
                        t.columns.push(values);
                    }
                    t
                });
            let history = outputs::history_rows(&r.history);
            outputs::height_outputs(
                &dir,
                table.as_ref(),
                Some(&history),
                &run_info,
                &HeightInfo::of(&r),
            )
            .map_err(output_failure)?;
            output_time += t0.elapsed();
        }
        if !quiet {
            println!("{}", table_row(&r));
        } else if !label.is_empty() {
            println!("{label:>24} {}", table_row(&r));
        }
        results.push(r);
        write(&out.join("spread.csv"), &csvfiles::spread_csv(&results))?;
        write(
            &out.join("summary.json"),
            &summary_of(&results, Some(&settled), false),
        )?;
        checkpoint(&sim, &settled, &results)?;
        if stop_after == Some(results.len())
            && let Some(s) = &sim.stop
        {
            s.set();
        }
        if sim.stop.as_ref().is_some_and(StopFlag::is_set)
            && results.len() < case.setup.heights_mm.len()
        {
            return Err(interrupted(&format!(
                "the run after h = {} mm",
                case.setup.heights_mm[k]
            )));
        }
    }
    let t0 = Instant::now();
    let source = measurements_path.map(outputs::source_name);
    let comparison = measured.as_ref().map(|m| {
        let model: Vec<(f64, f64)> = results.iter().map(|r| (r.h_mm, r.spread_mm)).collect();
        measurements::compare(
            &model,
            m,
            &measurements_path.expect("given").display().to_string(),
        )
    });
    let infos: Vec<HeightInfo> = results.iter().map(HeightInfo::of).collect();
    outputs::run_outputs(out, &infos, &run_info, measured.zip(source.as_deref()))
        .map_err(output_failure)?;
    output_time += t0.elapsed();
    let timing = Timing {
        total_seconds: started.elapsed().as_secs_f64(),
        output_seconds: output_time.as_secs_f64(),
    };
    write(
        &out.join("summary.json"),
        &summary_full(
            &results,
            Some(&settled),
            true,
            comparison.as_ref(),
            Some(timing),
        ),
    )?;
    let report_path = if report_flag || case.output.report {
        Some(report::write_report(out).map_err(Failure::runtime)?)
    } else {
        None
    };
    if quiet && label.is_empty() {
        println!("{TABLE_HEADER}");
        for r in &results {
            println!("{}", table_row(r));
        }
    }
    if let Some(c) = &comparison {
        print_comparison(c);
    }
    if !quiet {
        println!(
            "done in {:.2} s (pictures and ParaView files {:.2} s); results in {}{}",
            started.elapsed().as_secs_f64(),
            output_time.as_secs_f64(),
            out.display(),
            report_path
                .map(|p| format!("; report {}", p.display()))
                .unwrap_or_default()
        );
    }
    Ok(results)
}

/// `run --resume DIR`: the case as run (DIR/case.toml), continued from
/// the checkpoints in DIR (or its sweep folders).
fn resume_run(
    dir: &Path,
    quiet: bool,
    measurements_path: Option<&Path>,
    report_flag: bool,
) -> Result<(), Failure> {
    let copy = dir.join(CASE_COPY);
    if !copy.is_file() {
        return Err(Failure::input(format!(
            "{} is not a resumable run folder (no {CASE_COPY}: written by towspread run)",
            dir.display()
        )));
    }
    let case = Case::from_file(&copy, &[])?;
    // The measurements given to the first run, unless others are given now.
    let saved = dir.join(MEASUREMENTS_COPY);
    let measurements_path = measurements_path.or(saved.is_file().then_some(saved.as_path()));
    let measured: Option<Vec<Measurement>> = measurements_path
        .map(measurements::read)
        .transpose()
        .map_err(Failure::input)?;
    let initial_copy = dir.join(INITIAL_COPY);
    let initial = if initial_copy.is_file() {
        Some(csvfiles::read_positions(&initial_copy).map_err(Failure::input)?)
    } else {
        None
    };
    start_run(
        &case,
        dir,
        initial,
        None,
        &Resume::Yes,
        &RunFlags {
            quiet,
            show_progress: !quiet && std::io::stdout().is_terminal(),
            measured: measured.as_deref(),
            measurements_path,
            report: report_flag,
        },
    )
}

/// The deviation table on the terminal.
fn print_comparison(c: &Comparison) {
    println!("measured ({}):", c.source);
    println!("    h mm  measured mm     sd mm   model mm  model-meas mm  deviation  matched");
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    for r in &c.rows {
        println!(
            "{:>8.2} {:>12.4} {:>9} {:>10} {:>14} {:>10}  {:?}{}",
            r.h_mm,
            r.measured_mm,
            opt(r.sd_mm, 3),
            opt(r.model_mm, 4),
            opt(r.deviation_mm, 4),
            r.deviation_percent
                .map_or("-".to_string(), |p| format!("{p:+.2}%")),
            r.matched,
            r.label
                .as_deref()
                .map(|l| format!("  ({l})"))
                .unwrap_or_default()
        );
    }
    match c.mean_absolute_percent_error {
        Some(e) => println!(
            "mean absolute % error over {} point(s): {e:.2}%",
            c.compared
        ),
        None => println!("no measured height within the model's heights: nothing compared"),
    }
}

/// A progress bar for one stage (settling or a height): iterations, the
/// stopping measure against its tolerance and an ETA from how fast the
/// measure falls on a log scale.
struct StageProgress {
    bar: indicatif::ProgressBar,
    tolerance: f64,
    measure: &'static str,
}

/// Positions of a stage's bar (log-scale distance to the tolerance).
const BAR_STEPS: u64 = 1000;

impl StageProgress {
    fn new(stage: String, (tolerance, measure): (f64, &'static str)) -> Self {
        let bar = indicatif::ProgressBar::new(BAR_STEPS);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>18} {elapsed:>4} [{bar:30}] ETA {eta:>4}  {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(stage);
        bar.set_message("starting");
        bar.enable_steady_tick(Duration::from_millis(250));
        Self {
            bar,
            tolerance,
            measure,
        }
    }

    /// The solver callback: moves the bar by log(m0/m) / log(m0/tol).
    fn hook(&self) -> ProgressHook {
        let bar = self.bar.clone();
        let (tol, what) = (self.tolerance, self.measure);
        // (ln of the first measure, smoothed ln of the measure): the FIRE
        // residual jumps by decades from one call to the next, so the bar
        // follows an exponential average of its logarithm.
        let state: Mutex<Option<(f64, f64)>> = Mutex::new(None);
        ProgressHook::new(1000, move |iteration, m| {
            let mut s = state.lock().expect("progress state");
            if m.is_finite() && m > 0.0 {
                let l = m.ln();
                let (l0, smooth) = match *s {
                    None => (l.max(tol.ln() + 1.0), l),
                    Some((l0, prev)) => (l0, 0.8 * prev + 0.2 * l),
                };
                *s = Some((l0, smooth));
                let f = ((l0 - smooth) / (l0 - tol.ln())).clamp(0.0, 1.0);
                let pos = (f * BAR_STEPS as f64) as u64;
                if pos > bar.position() {
                    bar.set_position(pos);
                }
            }
            bar.set_message(format!(
                "iteration {iteration}, {what} {m:.2e} (stops below {tol:.0e})"
            ));
        })
    }

    fn finish(self) {
        self.bar.finish_and_clear();
    }
}

/// `towspread report DIR`: redraw the pictures of a finished run from its
/// files, optionally compare with measurements, write report.html.
fn report_cmd(dir: &Path, measurements_path: Option<&Path>) -> Result<(), Failure> {
    let sp = dir.join("summary.json");
    let text = std::fs::read_to_string(&sp)
        .map_err(|e| Failure::input(format!("cannot read {}: {e}", sp.display())))?;
    let mut summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Failure::input(format!("{}: not a towspread summary: {e}", sp.display())))?;
    let measured = measurements_path
        .map(measurements::read)
        .transpose()
        .map_err(Failure::input)?;
    let mut run = RunInfo::from_summary(&summary)
        .map_err(|e| Failure::input(format!("{}: {e}", sp.display())))?;
    run.vtk = false;
    let mut infos = Vec::new();
    for r in summary["results"].as_array().into_iter().flatten() {
        let h = HeightInfo::from_json(r).map_err(Failure::input)?;
        let hd = dir.join(height_dir(h.h_mm));
        let table = match hd.join("particles.csv") {
            p if p.exists() => Some(NumTable::read(&p).map_err(Failure::input)?),
            _ => None,
        };
        let history = match hd.join("history.csv") {
            p if p.exists() => {
                let o = p.display().to_string();
                let t = NumTable::read(&p).map_err(Failure::input)?;
                Some(towspread::io::table::history_rows(&t, &o).map_err(Failure::input)?)
            }
            _ => None,
        };
        outputs::height_outputs(&hd, table.as_ref(), history.as_deref(), &run, &h)
            .map_err(|e| Failure::runtime(format!("cannot write {e}")))?;
        infos.push(h);
    }
    let points = match (&measured, measurements_path) {
        (Some(m), Some(p)) => {
            let model: Vec<(f64, f64)> = infos.iter().map(|h| (h.h_mm, h.spread_mm)).collect();
            let c = measurements::compare(&model, m, &p.display().to_string());
            print_comparison(&c);
            summary["measurements"] = serde_json::to_value(&c).expect("comparison serialises");
            let mut text = serde_json::to_string_pretty(&summary).expect("summary serialises");
            text.push('\n');
            write_atomic(&sp, text.as_bytes())
                .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", sp.display())))?;
            Some((m.clone(), outputs::source_name(p)))
        }
        _ => outputs::measurements_from_summary(&summary),
    };
    outputs::run_outputs(
        dir,
        &infos,
        &run,
        points.as_ref().map(|(m, s)| (m.as_slice(), s.as_str())),
    )
    .map_err(|e| Failure::runtime(format!("cannot write {e}")))?;
    let path = report::write_report(dir).map_err(Failure::runtime)?;
    println!("wrote {}", path.display());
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

fn bench_cmd(
    sizes: &[usize],
    work: f64,
    steps: Option<u64>,
    repeat: usize,
    cases: bool,
    study: Option<usize>,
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
    let report = bench::run_with(sizes, work, steps, repeat, cases, study, !json);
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
