//! The command line's arguments and their help texts (clap).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use towspread::math::Real;

#[derive(Parser)]
#[command(
    name = "towspread",
    version,
    about = "DEM simulation of a fibre tow spreading over a spreader bar"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
        /// Run an ensemble of N seeds (model.seed and the ones after it),
        /// in parallel, as ensemble.seeds = N: one folder per seed, the
        /// statistics per height in ensemble.csv and summary.json.
        #[arg(long, value_name = "N", conflicts_with = "resume")]
        seeds: Option<u32>,
        /// Run only shard I of N of the study's runs (sweep values ×
        /// ensemble members, every N-th from the I-th), e.g. as a job
        /// array's task; join the shards with `towspread merge`.
        #[arg(long, value_name = "I/N", conflicts_with = "resume")]
        shard: Option<String>,
    },
    /// Fit one key of a case to measured spreads: Brent's bounded search
    /// over --range for the least sum of squared differences at the
    /// measured heights (ensemble means with --seeds); prints the value,
    /// its uncertainty from the ensemble's scatter and the residuals.
    Fit {
        /// Case file (TOML; the built-in default when omitted).
        case: Option<PathBuf>,
        /// Measured spreads (CSV: h_mm, spread_mm, sd_mm, optional label).
        #[arg(long, value_name = "FILE.csv")]
        measurements: PathBuf,
        /// The key to fit, e.g. model.cohesion.
        #[arg(long, value_name = "KEY")]
        param: String,
        /// The range searched.
        #[arg(long, num_args = 2, value_names = ["LO", "HI"], allow_negative_numbers = true)]
        range: Vec<f64>,
        /// Stop when the minimum is known to within this (the key's units;
        /// default 1 % of the range).
        #[arg(long)]
        tolerance: Option<f64>,
        /// Most evaluations (runs or ensembles).
        #[arg(long, default_value_t = 30)]
        max_evaluations: u64,
        /// Fit ensemble means of N seeds (and give the value's uncertainty).
        #[arg(long, value_name = "N")]
        seeds: Option<u32>,
        /// Override a case key, value in TOML.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output folder (default: out/fit_<key>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print only errors and the result.
        #[arg(long)]
        quiet: bool,
    },
    /// Join the shard folders of one study (each from `run --shard I/N`)
    /// into OUT, as if it had run in one piece, and write its tables.
    Merge {
        /// The new folder of the whole study.
        out: PathBuf,
        /// The shard folders, every shard once.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Print only errors and the final table.
        #[arg(long)]
        quiet: bool,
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
        /// Segment counts for the 3D chain model's throughput runs (none: skip them).
        #[arg(long, num_args = 0.., default_values_t = vec![10000usize, 100000])]
        chain_segments: Vec<usize>,
        /// Steps per chain throughput run.
        #[arg(long, default_value_t = 200)]
        chain_steps: u64,
    },
}
