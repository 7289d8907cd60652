//! The `towspread` command line (I/O only; the physics is in the library).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};
use rayon::prelude::*;

use towspread::case::{Case, CaseError};
use towspread::geometry::BarGeometry;
use towspread::io::summary::{Protocol, Summary, to_json};
use towspread::io::{csvfiles, fieldfiles, height_dir, write_atomic};
use towspread::math::{MM, Real};
use towspread::simulation::{HeightResult, Simulation, SimulationError};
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
        /// Print only errors and the final table.
        #[arg(long)]
        quiet: bool,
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
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Time exactly this many steps at every size (after the usual
        /// warm-up of steps/10), instead of `--work / N`.
        #[arg(long)]
        steps: Option<u64>,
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

impl From<CaseError> for Failure {
    fn from(e: CaseError) -> Self {
        Self::input(e)
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            case,
            out,
            sets,
            quiet,
        } => run(case.as_deref(), out, &sets, quiet),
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
            json,
            steps,
            export_lammps,
            check_steps,
        } => match export_lammps {
            Some(dir) => export_lammps_cmd(&dir, &sizes, check_steps),
            None => {
                bench_cmd(&sizes, work, steps, !no_cases, json);
                Ok(())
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
) -> Result<(), Failure> {
    let case = load_case(case_path, sets)?;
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
    let Some(sweep) = case.sweep()? else {
        let sim = Simulation::new(case.spec()).map_err(simulation_error)?;
        return run_case(&case, sim, &out, quiet, "").map(|_| ());
    };
    // Every variant is built (and so checked) before anything is written.
    let sims = sweep
        .variants
        .iter()
        .map(|v| Simulation::new(v.case.spec()).map_err(simulation_error))
        .collect::<Result<Vec<_>, _>>()?;
    if !quiet {
        println!(
            "towspread: {} — sweep of {} over {} values, run {} at a time",
            case.name,
            sweep.key,
            sweep.variants.len(),
            rayon::current_num_threads()
        );
    }
    // Whole-case parallelism: the variants are independent runs.
    let outcomes: Vec<Result<Vec<HeightResult>, Failure>> = sweep
        .variants
        .par_iter()
        .zip(sims)
        .map(|(v, sim)| run_case(&v.case, sim, &out.join(&v.label), true, &v.label))
        .collect();
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for (v, outcome) in sweep.variants.iter().zip(outcomes) {
        match outcome {
            Ok(results) => rows.push((v.value.clone(), results)),
            Err(f) => failures.push(format!("{}: {}", v.label, f.message)),
        }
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
fn run_case(
    case: &Case,
    mut sim: Simulation,
    out: &Path,
    quiet: bool,
    label: &str,
) -> Result<Vec<HeightResult>, Failure> {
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
    let write = |path: &Path, text: &str| {
        write_atomic(path, text.as_bytes())
            .map_err(|e| Failure::runtime(format!("cannot write {}: {e}", path.display())))
    };
    let summary_of = |results: &[HeightResult], settled: Option<&HeightResult>, complete| {
        to_json(&Summary {
            program: "towspread",
            version: env!("CARGO_PKG_VERSION"),
            case,
            protocol: protocol.clone(),
            settled,
            results,
            complete,
        })
    };
    let settled = sim.settle().map_err(simulation_error)?;
    if !quiet {
        println!(
            "settled at h = {} mm: spread {:.4} mm after {} iterations ({:.2} s)",
            settled.h_mm, settled.spread_mm, settled.iterations, settled.seconds
        );
        println!("{TABLE_HEADER}");
    }
    let mut results: Vec<HeightResult> = Vec::new();
    for k in 0..case.setup.heights_mm.len() {
        let mut r = match sim.run_height(k) {
            Ok(r) => r,
            Err(e) => {
                write(
                    &out.join("summary.json"),
                    &summary_of(&results, Some(&settled), false),
                )?;
                return Err(simulation_error(e));
            }
        };
        let dir = out.join(height_dir(r.h_mm));
        std::fs::create_dir_all(&dir)
            .map_err(|e| Failure::runtime(format!("cannot create {}: {e}", dir.display())))?;
        if case.output.particles {
            let records = sim.records(r.h_mm * MM).map_err(simulation_error)?;
            write(
                &dir.join("particles.csv"),
                &csvfiles::particles_csv(&records),
            )?;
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
            r.fields = Some(f.summary);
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
    }
    write(
        &out.join("summary.json"),
        &summary_of(&results, Some(&settled), true),
    )?;
    if quiet && label.is_empty() {
        println!("{TABLE_HEADER}");
        for r in &results {
            println!("{}", table_row(r));
        }
    } else if !quiet {
        println!(
            "done in {:.2} s; results in {}",
            started.elapsed().as_secs_f64(),
            out.display()
        );
    }
    Ok(results)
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

fn bench_cmd(sizes: &[usize], work: f64, steps: Option<u64>, cases: bool, json: bool) {
    let report = bench::run_with(sizes, work, steps, cases, !json);
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).expect("bench report serialises")
        );
    }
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
