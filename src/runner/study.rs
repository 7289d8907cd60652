//! A study: a case, or every value of its sweep, each run into its own
//! folder (in parallel), continued where it stopped.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::case::{Case, Sweep, Variant};
use crate::io::checkpoint::Checkpoint;
use crate::io::{csvfiles, write_atomic};
use crate::simulation::{HeightResult, InitialState};
use crate::solver::StopFlag;

use super::{Measured, Observer, Outputs, RunError, Runner};

/// The case as run, saved beside its outputs for continuing it.
pub const CASE_COPY: &str = "case.toml";
/// The initial configuration, copied for continuing the run.
pub const INITIAL_COPY: &str = "initial.csv";
/// The measurements file, copied for continuing the run.
pub const MEASUREMENTS_COPY: &str = "measurements.csv";

/// Whether `dir/summary.json` says its run is complete.
pub fn is_complete(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["complete"] == true)
}

/// Told of a study and asked for the observers of its runs; called from
/// the threads that run the values of a sweep.
pub trait StudyObserver: Sync {
    /// A sweep starts, `parallel` values at a time (after every value has
    /// been checked and the case saved).
    fn sweep_started(&self, _case: &Case, _sweep: &Sweep, _parallel: usize) {}

    /// The observer of one run: the case's own (`None`), or one value of
    /// its sweep.
    fn run_observer(&self, variant: Option<&Variant>) -> Option<Box<dyn Observer>>;
}

/// How a study ended (its errors aside).
#[derive(Debug, PartialEq)]
pub enum Outcome {
    /// Continuing a run that had already finished: nothing was run.
    AlreadyComplete,
    /// The case's results, one per height.
    Case(Vec<HeightResult>),
    /// A sweep's outcome, value by value.
    Sweep(SweepOutcome),
}

/// The values of a sweep that finished and the ones that failed.
#[derive(Debug, PartialEq)]
pub struct SweepOutcome {
    /// Dotted key swept.
    pub key: String,
    /// How many values the sweep has.
    pub values: usize,
    /// Each finished value (as text) with its results, in the sweep's order.
    pub rows: Vec<(String, Vec<HeightResult>)>,
    /// "label: why" of each value that failed.
    pub failures: Vec<String>,
}

impl SweepOutcome {
    /// The error of a sweep whose values did not all finish.
    pub fn error(&self) -> Option<RunError> {
        (!self.failures.is_empty()).then(|| {
            RunError::Runtime(format!(
                "{} of {} sweep values failed:\n  {}",
                self.failures.len(),
                self.values,
                self.failures.join("\n  ")
            ))
        })
    }
}

/// A case or its sweep, to run into `out`.
pub struct Study {
    case: Case,
    out: PathBuf,
    initial: Option<InitialState>,
    initial_path: Option<PathBuf>,
    outputs: Outputs,
    resume: bool,
    stop: Option<StopFlag>,
    stop_after: Option<usize>,
}

impl Study {
    /// A fresh study of `case` into `out`.
    pub fn new(case: Case, out: impl Into<PathBuf>) -> Self {
        Self {
            case,
            out: out.into(),
            initial: None,
            initial_path: None,
            outputs: Outputs::default(),
            resume: false,
            stop: None,
            stop_after: None,
        }
    }

    /// Continue the study in `dir` (its `case.toml`, checkpoints and copied
    /// files) from its last finished heights; finished sweep values are
    /// read back. `measurements` replaces the ones given at the start.
    pub fn resume(dir: &Path, measurements: Option<&Path>) -> Result<Self, RunError> {
        let copy = dir.join(CASE_COPY);
        if !copy.is_file() {
            return Err(RunError::Input(format!(
                "{} is not a resumable run folder (no {CASE_COPY}: written by towspread run)",
                dir.display()
            )));
        }
        let mut study = Self::new(Case::from_file(&copy, &[])?, dir);
        study.resume = true;
        // The measurements given to the first run, unless others are given now.
        let saved = dir.join(MEASUREMENTS_COPY);
        if let Some(p) = measurements.or(saved.is_file().then_some(saved.as_path())) {
            study.outputs.measured = Some(Measured::read(p)?);
        }
        let initial = dir.join(INITIAL_COPY);
        if initial.is_file() {
            study.initial = Some(csvfiles::read_positions(&initial).map_err(RunError::input)?);
        }
        Ok(study)
    }

    /// Start from the configuration in `path` (columns x_mm, y_mm,
    /// radius_um) instead of the hexagonal bundle: the case as run has its
    /// particle count.
    pub fn initial(mut self, path: &Path) -> Result<Self, RunError> {
        let state = csvfiles::read_positions(path).map_err(RunError::input)?;
        self.case.model.particles = state.2.len();
        self.case.validate()?;
        self.initial = Some(state);
        self.initial_path = Some(path.to_path_buf());
        Ok(self)
    }

    /// Compare with the measured spreads in `path`.
    pub fn measurements(mut self, path: &Path) -> Result<Self, RunError> {
        self.outputs.measured = Some(Measured::read(path)?);
        Ok(self)
    }

    /// Write `report.html` at the end of every run.
    pub fn report(mut self, report: bool) -> Self {
        self.outputs.report = report;
        self
    }

    /// Stop every run at the solver's next check once `flag` is set.
    pub fn stop(mut self, flag: StopFlag) -> Self {
        self.stop = Some(flag);
        self
    }

    /// See [`Runner::stop_after_heights`] (for each run).
    pub fn stop_after_heights(mut self, k: Option<usize>) -> Self {
        self.stop_after = k;
        if k.is_some() && self.stop.is_none() {
            self.stop = Some(StopFlag::default());
        }
        self
    }

    /// The case (with its sweep, if any).
    pub fn case(&self) -> &Case {
        &self.case
    }

    /// The output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }

    fn runner(&self, case: &Case, dir: PathBuf) -> Result<Runner, RunError> {
        let mut runner = Runner::prepare(case.clone(), dir, self.initial.clone(), self.resume)?
            .outputs(self.outputs.clone())
            .resume_dir(&self.out)
            .stop_after_heights(self.stop_after);
        if let Some(s) = &self.stop {
            runner = runner.stop(s.clone());
        }
        Ok(runner)
    }

    /// Save the case as run (and the files it was given) for continuing it;
    /// once every check has passed (a refused case writes nothing).
    fn save_case(&self) -> Result<(), RunError> {
        if self.resume {
            return Ok(());
        }
        let out = &self.out;
        std::fs::create_dir_all(out).map_err(|e| {
            RunError::Runtime(format!(
                "cannot create output directory {}: {e}",
                out.display()
            ))
        })?;
        let text = toml::to_string(&self.case).map_err(RunError::runtime)?;
        let copy = out.join(CASE_COPY);
        write_atomic(&copy, text.as_bytes()).map_err(|e| RunError::write(&copy, e))?;
        let copies = [
            (self.initial_path.as_deref(), INITIAL_COPY),
            (
                self.outputs.measured.as_ref().map(|m| m.path.as_path()),
                MEASUREMENTS_COPY,
            ),
        ];
        for (p, name) in copies {
            let Some(p) = p else { continue };
            std::fs::copy(p, out.join(name)).map_err(|e| {
                RunError::Runtime(format!(
                    "cannot copy {} into {}: {e}",
                    p.display(),
                    out.display()
                ))
            })?;
        }
        Ok(())
    }

    /// Run the case, or every value of its sweep in parallel (each into
    /// `out/<key=value>`, then `out/sweep.csv`).
    pub fn run(self, observer: &dyn StudyObserver) -> Result<Outcome, RunError> {
        let Some(sweep) = self.case.sweep()? else {
            if self.resume && is_complete(&self.out) {
                return Ok(Outcome::AlreadyComplete);
            }
            let mut runner = self.runner(&self.case, self.out.clone())?;
            self.save_case()?;
            if let Some(o) = observer.run_observer(None) {
                runner = runner.observe(o);
            }
            return runner.run().map(Outcome::Case);
        };
        // Every value is built (and so checked) before anything is written;
        // finished ones (when resuming) are read back instead of run.
        enum Job {
            Done(Vec<HeightResult>),
            Run(Box<Runner>),
        }
        let jobs = sweep
            .variants
            .iter()
            .map(|v| {
                let dir = self.out.join(&v.label);
                if self.resume && is_complete(&dir) {
                    let c = Checkpoint::read(&dir)
                        .map_err(RunError::Input)?
                        .ok_or_else(|| {
                            RunError::Input(format!(
                                "{}: complete, but no checkpoint.bin",
                                dir.display()
                            ))
                        })?;
                    return Ok(Job::Done(c.results));
                }
                Ok(Job::Run(Box::new(self.runner(&v.case, dir)?)))
            })
            .collect::<Result<Vec<_>, RunError>>()?;
        self.save_case()?;
        observer.sweep_started(&self.case, &sweep, rayon::current_num_threads());
        // Whole-case parallelism: the values are independent runs (they
        // keep the cores busy; the helper team would only compete with them).
        crate::team::enable(false, 0);
        let outcomes: Vec<Result<Vec<HeightResult>, RunError>> = sweep
            .variants
            .par_iter()
            .zip(jobs)
            .map(|(v, job)| {
                let mut runner = match job {
                    Job::Done(results) => return Ok(results),
                    Job::Run(runner) => *runner,
                };
                if let Some(o) = observer.run_observer(Some(v)) {
                    runner = runner.observe(o);
                }
                runner.run()
            })
            .collect();
        let mut rows = Vec::new();
        let mut failures = Vec::new();
        let mut interrupted = 0;
        for (v, outcome) in sweep.variants.iter().zip(outcomes) {
            match outcome {
                Ok(results) => rows.push((v.value.clone(), results)),
                Err(RunError::Interrupted(_)) => interrupted += 1,
                Err(e) => failures.push(format!("{}: {}", v.label, e.message())),
            }
        }
        if interrupted > 0 {
            let mut message = format!(
                "interrupted: {} of {} sweep values finished; the finished heights are saved. Continue with: towspread run --resume {}",
                rows.len(),
                sweep.variants.len(),
                self.out.display()
            );
            if !failures.is_empty() {
                message.push_str(&format!("\nfailed:\n  {}", failures.join("\n  ")));
            }
            return Err(RunError::Interrupted(message));
        }
        let table = csvfiles::sweep_csv(&sweep.key, &rows);
        write_atomic(&self.out.join("sweep.csv"), table.as_bytes())
            .map_err(|e| RunError::Runtime(format!("cannot write sweep.csv: {e}")))?;
        Ok(Outcome::Sweep(SweepOutcome {
            key: sweep.key,
            values: sweep.variants.len(),
            rows,
            failures,
        }))
    }
}
