//! What a run shows on the terminal: the header lines, a progress bar per
//! stage, the table of the heights, warnings, the comparison with
//! measurements and the closing line.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use towspread::case::{Case, Sweep, Variant};
use towspread::ensemble::HeightStatistics;
use towspread::io::measurements::Comparison;
use towspread::runner::observer::{HeightFinished, RunFinished, RunStarted, Settled};
use towspread::runner::{EnsembleOutcome, Observer, RunError, ShardOutcome, Stage};
use towspread::runner::{StudyObserver, SweepOutcome};
use towspread::simulation::HeightResult;
use towspread::solver::ProgressHook;

pub const TABLE_HEADER: &str = "    h mm   beta deg  spread mm  spread95 mm  Wilson mm  thick mm  iterations  conv  max resid  time s";

pub fn table_row(r: &HeightResult) -> String {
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

/// A line per bar of a line of bars under the height's row (none for
/// the thesis's one bar).
pub fn bar_lines(r: &HeightResult) -> Vec<String> {
    let bars = r.chains.as_ref().map_or(&[][..], |c| &c.bars[..]);
    if bars.len() < 2 {
        return Vec::new();
    }
    bars.iter()
        .enumerate()
        .map(|(k, b)| {
            format!(
                "{:>12} {k} ({}, z = {} mm, R = {} mm, wrap {:.3}°): spread {:.4} mm, depth {:.4} mm, push {:.4} N",
                "bar",
                b.side,
                b.z_mm,
                b.radius_mm,
                b.wrap_deg,
                b.spread_mm,
                b.depth_mm,
                b.force_n
            )
        })
        .collect()
}

/// How much of a run the terminal shows.
#[derive(Clone, Copy)]
pub struct Show {
    /// Only errors and the final table.
    pub quiet: bool,
    /// A progress bar per stage.
    pub progress: bool,
}

/// A warning on standard error, once per message in this process (the
/// members of an ensemble share their relaxer's warning).
fn warn_once(message: &str) {
    static SAID: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());
    let mut said = SAID.lock().unwrap_or_else(|e| e.into_inner());
    if !said.iter().any(|m| m == message) {
        eprintln!("warning: {message}");
        said.push(message.to_owned());
    }
}

/// The terminal for a study: the sweep's header line, one [`Terminal`]
/// per run.
pub struct StudyTerminal(pub Show);

impl StudyObserver for StudyTerminal {
    fn ensemble_started(&self, case: &Case, parallel: usize) {
        let choice = case.solver_choice();
        if let Some(w) = &choice.warning {
            warn_once(w);
        }
        if !self.0.quiet {
            let seeds = case.ensemble_seeds();
            println!(
                "towspread: {} — ensemble of {} seeds ({} to {}, initial bundle jitter {}), run {} at a time",
                case.name,
                seeds.len(),
                seeds[0],
                seeds[seeds.len() - 1],
                case.member_jitter(),
                parallel.min(seeds.len())
            );
            println!("relaxer: {}", choice.reason);
        }
    }

    fn sweep_started(&self, case: &Case, sweep: &Sweep, parallel: usize) {
        if !self.0.quiet {
            println!(
                "towspread: {} — sweep of {} over {} values, run {} at a time",
                case.name,
                sweep.key,
                sweep.variants.len(),
                parallel
            );
            if let Some(r) = &sweep.relaxer {
                println!("relaxer: {r}");
            }
        }
    }

    fn run_observer(&self, variant: Option<&Variant>) -> Option<Box<dyn Observer>> {
        Some(Box::new(match variant {
            None => Terminal::new(self.0, String::new()),
            // The values of a sweep say one line per height.
            Some(v) => Terminal::new(
                Show {
                    quiet: true,
                    progress: false,
                },
                v.label.clone(),
            ),
        }))
    }
}

/// The table of a finished sweep (and where its results are).
pub fn print_sweep(s: &SweepOutcome, quiet: bool, out: &std::path::Path) {
    if s.ensembles.is_empty() {
        println!("{:>24} {TABLE_HEADER}", s.key);
        for (value, results) in &s.rows {
            for r in results {
                println!("{value:>24} {}", table_row(r));
            }
        }
    } else {
        println!("{:>24} {ENSEMBLE_HEADER}", s.key);
        for (value, heights) in &s.ensembles {
            for h in heights {
                println!("{value:>24} {}", ensemble_row(h));
            }
        }
    }
    if s.failures.is_empty() && !quiet {
        println!(
            "results in {} (sweep.csv and one folder per value)",
            out.display()
        );
    }
}

/// A fit's answer: the value with its uncertainty, the residuals, the files.
pub fn print_fit(f: &towspread::runner::fit::FitOutcome, out: &std::path::Path) {
    let uncertainty = f.uncertainty.map_or_else(
        || " (no uncertainty: fit with --seeds N)".to_string(),
        |u| format!(" ± {u:.3}"),
    );
    println!(
        "fitted {} = {:.4}{uncertainty}; sum of squared residuals {:.3e} mm² after {} evaluations ({})",
        f.key,
        f.value,
        f.objective,
        f.evaluations.len(),
        f.stopped
    );
    println!("    h mm  measured mm  model mm  residual mm");
    for r in &f.residuals {
        println!(
            "{:>8.2} {:>12.4} {:>9.4} {:>12.4}",
            r.h_mm, r.measured_mm, r.model_mm, r.residual_mm
        );
    }
    println!(
        "results in {} (fit.csv, fit.json, objective picture, one folder per evaluation)",
        out.display()
    );
}

/// The table of a finished shard (and how to join it).
pub fn print_shard(s: &ShardOutcome, quiet: bool, out: &std::path::Path) {
    println!("{:>24} {TABLE_HEADER}", "run");
    for (label, results) in &s.rows {
        let label = if label.is_empty() {
            "(the case)"
        } else {
            label
        };
        for r in results {
            println!("{label:>24} {}", table_row(r));
        }
    }
    if s.failures.is_empty() && !quiet {
        println!(
            "shard {}/{} ({} runs) in {}; join the shards with: towspread merge OUT DIR...",
            s.shard.index,
            s.shard.count,
            s.runs,
            out.display()
        );
    }
}

/// The columns of an ensemble's table.
pub const ENSEMBLE_HEADER: &str = "    h mm  members  spread mm (mean ± sd)     min mm     max mm  spread95 mm (mean ± sd)  thick mm  Wilson mm";

/// One height of an ensemble's table.
pub fn ensemble_row(h: &HeightStatistics) -> String {
    format!(
        "{:>8.2} {:>8} {:>12.4} ± {:<8.4} {:>10.4} {:>10.4} {:>14.4} ± {:<8.4} {:>9.4} {:>10.4}",
        h.h_mm,
        if h.converged == h.members {
            h.members.to_string()
        } else {
            format!("{}/{}*", h.converged, h.members)
        },
        h.spread_mm.mean,
        h.spread_mm.sd,
        h.spread_mm.min,
        h.spread_mm.max,
        h.spread95_mm.mean,
        h.spread95_mm.sd,
        h.thickness_mm.mean,
        h.wilson_mm
    )
}

/// The table of a finished ensemble (and where its results are).
pub fn print_ensemble(e: &EnsembleOutcome, quiet: bool, out: &std::path::Path) {
    println!("{ENSEMBLE_HEADER}");
    for h in &e.heights {
        println!("{}", ensemble_row(h));
    }
    if e.heights.iter().any(|h| h.converged < h.members) {
        println!("* converged / finished members");
    }
    if let Some(c) = &e.comparison {
        print_comparison(c);
    }
    if e.failures.is_empty() && !quiet {
        println!(
            "results in {} (ensemble.csv, summary.json and one folder per seed)",
            out.display()
        );
    }
}

/// The terminal for one run; `label` (`key=value`) prefixes the lines of
/// a sweep's value.
pub struct Terminal {
    show: Show,
    label: String,
    bar: Option<StageProgress>,
    started: Instant,
    out: PathBuf,
}

impl Terminal {
    fn new(show: Show, label: String) -> Self {
        Self {
            show,
            label,
            bar: None,
            started: Instant::now(),
            out: PathBuf::new(),
        }
    }
}

impl Observer for Terminal {
    fn run_started(&mut self, run: &RunStarted) -> Result<(), RunError> {
        let (case, protocol) = (run.case, run.protocol);
        self.out = run.out.to_path_buf();
        if !self.show.quiet {
            println!(
                "towspread: {} ({} particles, solver {})",
                case.name, case.model.particles, protocol.solver
            );
            println!("relaxer: {}", protocol.choice.reason);
            println!(
                "stiffness {:.4e} N/m, time step {:.4e} s, restitution {:.3}; output in {}",
                protocol.numerics.stiffness,
                protocol.numerics.time_step,
                protocol.numerics.restitution,
                run.out.display()
            );
        }
        if let Some(w) = &protocol.choice.warning {
            warn_once(w);
        }
        self.started = Instant::now();
        if let Some(done) = run.resumed
            && !self.show.quiet
        {
            println!(
                "resuming after {} of {} heights",
                done.len(),
                case.setup.heights_mm.len()
            );
            println!("{TABLE_HEADER}");
            for r in done {
                println!("{}", table_row(r));
            }
        }
        Ok(())
    }

    fn stage_started(&mut self, stage: &Stage) -> Option<ProgressHook> {
        if !self.show.progress {
            return None;
        }
        let bar = StageProgress::new(stage.label.clone(), stage.stop_rule);
        let hook = bar.hook();
        self.bar = Some(bar);
        Some(hook)
    }

    fn stage_stopped(&mut self, _stage: &Stage) {
        if let Some(bar) = self.bar.take() {
            bar.finish();
        }
    }

    fn settled(&mut self, s: &Settled) -> Result<(), RunError> {
        if !self.show.quiet {
            let settled = s.settled;
            println!(
                "settled at h = {} mm: spread {:.4} mm after {} iterations ({:.2} s)",
                settled.h_mm, settled.spread_mm, settled.iterations, settled.seconds
            );
            println!("{TABLE_HEADER}");
        }
        Ok(())
    }

    fn height_finished(&mut self, h: &HeightFinished) -> Result<(), RunError> {
        let r = h.result;
        if !r.converged {
            eprintln!(
                "warning: {} h = {} mm did not converge within solver.max_steps = {}",
                self.label, r.h_mm, h.case.solver.max_steps
            );
        }
        if !self.show.quiet {
            println!("{}", table_row(r));
            for line in bar_lines(r) {
                println!("{line}");
            }
        } else if !self.label.is_empty() {
            println!("{:>24} {}", self.label, table_row(r));
        }
        Ok(())
    }

    fn run_finished(&mut self, run: &RunFinished) -> Result<(), RunError> {
        if self.show.quiet && self.label.is_empty() {
            println!("{TABLE_HEADER}");
            for r in run.results {
                println!("{}", table_row(r));
            }
        }
        let written = run.written.cloned().unwrap_or_default();
        if let Some(c) = &written.comparison {
            print_comparison(c);
        }
        if !self.show.quiet {
            println!(
                "done in {:.2} s (pictures and ParaView files {:.2} s); results in {}{}",
                self.started.elapsed().as_secs_f64(),
                written.output_seconds,
                self.out.display(),
                written
                    .report
                    .map(|p| format!("; report {}", p.display()))
                    .unwrap_or_default()
            );
        }
        Ok(())
    }

    fn run_failed(&mut self, _error: &RunError) {
        if let Some(bar) = self.bar.take() {
            bar.finish();
        }
    }

    fn warning(&mut self, message: &str) {
        eprintln!("warning: {message}");
    }
}

/// The deviation table on the terminal.
pub fn print_comparison(c: &Comparison) {
    // An ensemble's rows carry its seeds' sd.
    let ensemble = c.rows.iter().any(|r| r.model_sd_mm.is_some());
    println!("measured ({}):", c.source);
    if ensemble {
        println!(
            "    h mm  measured mm     sd mm  model mean mm  model sd mm  model-meas mm  deviation  in model sd  matched"
        );
    } else {
        println!("    h mm  measured mm     sd mm   model mm  model-meas mm  deviation  matched");
    }
    let opt = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    for r in &c.rows {
        let model = if ensemble {
            format!("{:>14} {:>12}", opt(r.model_mm, 4), opt(r.model_sd_mm, 4))
        } else {
            format!("{:>10}", opt(r.model_mm, 4))
        };
        let in_sd = if ensemble {
            format!(
                " {:>12}",
                r.deviation_in_model_sd
                    .map_or("-".to_string(), |z| format!("{z:+.1}"))
            )
        } else {
            String::new()
        };
        println!(
            "{:>8.2} {:>12.4} {:>9} {} {:>14} {:>10}{}  {:?}{}",
            r.h_mm,
            r.measured_mm,
            opt(r.sd_mm, 3),
            model,
            opt(r.deviation_mm, 4),
            r.deviation_percent
                .map_or("-".to_string(), |p| format!("{p:+.2}%")),
            in_sd,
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
