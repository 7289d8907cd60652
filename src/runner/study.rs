//! A study: a case, its ensemble, or every value of its sweep (each an
//! ensemble when the case has one), each run into its own folder (in
//! parallel), continued where it stopped.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::case::{Case, Sweep, Variant};
use crate::ensemble::{self, HeightStatistics};
use crate::io::checkpoint::Checkpoint;
use crate::io::measurements::Comparison;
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

    /// An ensemble (of a case without a sweep) starts, `parallel` members
    /// at a time.
    fn ensemble_started(&self, _case: &Case, _parallel: usize) {}

    /// The observer of one run: the case's own (`None`), or one value of
    /// its sweep or member of its ensemble (label `key=value`, `seed=<s>`
    /// or `key=value/seed=<s>`).
    fn run_observer(&self, variant: Option<&Variant>) -> Option<Box<dyn Observer>>;
}

/// A study observer that observes nothing: no run is told of its stages.
pub struct Silent;

impl StudyObserver for Silent {
    fn run_observer(&self, _: Option<&Variant>) -> Option<Box<dyn Observer>> {
        None
    }
}

/// How a study ended (its errors aside).
#[derive(Debug, PartialEq)]
pub enum Outcome {
    /// Continuing a run that had already finished: nothing was run.
    AlreadyComplete,
    /// The case's results, one per height.
    Case(Vec<HeightResult>),
    /// An ensemble's outcome.
    Ensemble(EnsembleOutcome),
    /// A sweep's outcome, value by value.
    Sweep(SweepOutcome),
    /// A shard's outcome, run by run.
    Shard(ShardOutcome),
}

/// The values of a sweep that finished and the ones that failed.
#[derive(Debug, PartialEq)]
pub struct SweepOutcome {
    /// Dotted key swept.
    pub key: String,
    /// How many values the sweep has.
    pub values: usize,
    /// How many runs it has (values × ensemble members).
    pub runs: usize,
    /// Each finished value (as text) with its results, in the sweep's
    /// order (without an ensemble).
    pub rows: Vec<(String, Vec<HeightResult>)>,
    /// Each value (as text) with its ensemble's statistics per height, in
    /// the sweep's order (with an ensemble).
    pub ensembles: Vec<(String, Vec<HeightStatistics>)>,
    /// "label: why" of each run that failed.
    pub failures: Vec<String>,
}

impl SweepOutcome {
    /// The error of a sweep whose runs did not all finish.
    pub fn error(&self) -> Option<RunError> {
        failed(&self.failures, self.runs)
    }
}

/// A shard's runs that finished and the ones that failed.
#[derive(Debug, PartialEq)]
pub struct ShardOutcome {
    /// Which shard of how many.
    pub shard: Shard,
    /// How many runs the shard holds.
    pub runs: usize,
    /// Each finished run (its label) with its results, in the study's order.
    pub rows: Vec<(String, Vec<HeightResult>)>,
    /// "label: why" of each run that failed.
    pub failures: Vec<String>,
}

impl ShardOutcome {
    /// The error of a shard whose runs did not all finish.
    pub fn error(&self) -> Option<RunError> {
        failed(&self.failures, self.runs)
    }
}

/// An ensemble's members that finished, its statistics and its failures.
#[derive(Debug, PartialEq)]
pub struct EnsembleOutcome {
    /// Each finished member (its seed, as text) with its results, in seed order.
    pub members: Vec<(String, Vec<HeightResult>)>,
    /// How many members the ensemble has.
    pub runs: usize,
    /// The statistics per height over the finished members.
    pub heights: Vec<HeightStatistics>,
    /// The means compared with the measurements given.
    pub comparison: Option<Comparison>,
    /// "seed=<s>: why" of each member that failed.
    pub failures: Vec<String>,
}

impl EnsembleOutcome {
    /// The error of an ensemble whose members did not all finish.
    pub fn error(&self) -> Option<RunError> {
        failed(&self.failures, self.runs)
    }
}

fn failed(failures: &[String], runs: usize) -> Option<RunError> {
    (!failures.is_empty()).then(|| {
        RunError::Runtime(format!(
            "{} of {runs} runs failed:\n  {}",
            failures.len(),
            failures.join("\n  ")
        ))
    })
}

/// The comparison of an ensemble's mean spreads (with their seed
/// scatter) with measurements.
pub fn ensemble_comparison(heights: &[HeightStatistics], m: &Measured) -> Comparison {
    let model: Vec<(f64, f64, f64)> = heights
        .iter()
        .map(|h| (h.h_mm, h.spread_mm.mean, h.spread_mm.sd))
        .collect();
    crate::io::measurements::compare_ensemble(&model, &m.points, &m.path.display().to_string())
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
    shard: Option<Shard>,
}

/// One of `count` shards of a study (`index` from 1): the runs whose
/// place in the study's order is `index − 1` modulo `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// Which shard, 1 … `count`.
    pub index: usize,
    /// How many shards the study is split into.
    pub count: usize,
}

impl Shard {
    /// `i/n` as given on a command line (`--shard 2/8`).
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let bad = || {
            RunError::Input(format!(
                "--shard {text}: give i/n with 1 ≤ i ≤ n, e.g. --shard 2/8"
            ))
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if !(1..=count).contains(&index) {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether the run at place `k` of the study's order is this shard's.
    pub fn holds(&self, k: usize) -> bool {
        k % self.count == self.index - 1
    }
}

/// What a shard's folder says of itself (`shard.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShardRecord {
    /// Which shard of how many.
    pub shard: Shard,
    /// The labels of its runs (their folders; empty: the folder itself).
    pub runs: Vec<String>,
}

/// The file a shard's folder describes itself in.
pub const SHARD_RECORD: &str = "shard.json";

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
            shard: None,
        }
    }

    /// Run only the runs of `shard` (its folder a normal output folder
    /// with its runs and `shard.json`; `towspread merge` joins the shards).
    pub fn shard(mut self, shard: Shard) -> Self {
        self.shard = Some(shard);
        self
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
        let record = dir.join(SHARD_RECORD);
        if record.is_file() {
            let text = std::fs::read_to_string(&record).map_err(|e| RunError::read(&record, e))?;
            let r: ShardRecord = serde_json::from_str(&text).map_err(|e| {
                RunError::Input(format!("{}: not a shard record: {e}", record.display()))
            })?;
            study.shard = Some(r.shard);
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

    /// Run the case, its ensemble, or every value of its sweep (each an
    /// ensemble when the case has one), all runs in parallel: each into
    /// its folder (`out/<key=value>/`, `out/seed=<s>/`, or both nested),
    /// then `out/sweep.csv` and each ensemble's `ensemble.csv` and
    /// `summary.json`.
    pub fn run(self, observer: &dyn StudyObserver) -> Result<Outcome, RunError> {
        let sweep = self.case.sweep()?;
        let ensemble = match &sweep {
            Some(s) => s.variants.iter().any(|v| !v.case.ensemble.is_single()),
            None => !self.case.ensemble.is_single(),
        };
        if sweep.is_none() && !ensemble && self.shard.is_none() {
            if self.resume && is_complete(&self.out) {
                return Ok(Outcome::AlreadyComplete);
            }
            let mut runner = self.runner(&self.case, self.out.clone())?;
            self.save_case()?;
            if let Some(o) = observer.run_observer(None) {
                runner = runner.observe(o);
            }
            return runner.run().map(Outcome::Case);
        }
        if sweep.is_none() && self.shard.is_none() && self.resume && is_complete(&self.out) {
            return Ok(Outcome::AlreadyComplete);
        }
        // The groups: the sweep's values, or the case alone; each group's
        // runs: its ensemble's members, or the group's case alone.
        let groups: Vec<Variant> = match &sweep {
            Some(s) => s.variants.clone(),
            None => vec![Variant {
                label: String::new(),
                value: String::new(),
                case: self.case.clone(),
            }],
        };
        let mut units = Vec::new();
        for (g, group) in groups.iter().enumerate() {
            for member in group.case.members() {
                let mut dir = self.out.join(&group.label);
                if !member.label.is_empty() {
                    dir.push(&member.label);
                }
                let label = [group.label.as_str(), member.label.as_str()]
                    .iter()
                    .filter(|l| !l.is_empty())
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("/");
                units.push((g, Variant { label, ..member }, dir));
            }
        }
        if let Some(shard) = self.shard {
            units = units
                .into_iter()
                .enumerate()
                .filter(|(k, _)| shard.holds(*k))
                .map(|(_, u)| u)
                .collect();
        }
        // Every run is built (and so checked) before anything is written;
        // finished ones (when resuming) are read back instead of run.
        enum Job {
            Done(Vec<HeightResult>),
            Run(Box<Runner>),
        }
        let jobs = units
            .iter()
            .map(|(_, unit, dir)| {
                if self.resume && is_complete(dir) {
                    let c = Checkpoint::read(dir)
                        .map_err(RunError::Input)?
                        .ok_or_else(|| {
                            RunError::Input(format!(
                                "{}: complete, but no checkpoint.bin",
                                dir.display()
                            ))
                        })?;
                    return Ok(Job::Done(c.results));
                }
                Ok(Job::Run(Box::new(self.runner(&unit.case, dir.clone())?)))
            })
            .collect::<Result<Vec<_>, RunError>>()?;
        self.save_case()?;
        if let Some(shard) = self.shard {
            let record = ShardRecord {
                shard,
                runs: units.iter().map(|(_, u, _)| u.label.clone()).collect(),
            };
            let path = self.out.join(SHARD_RECORD);
            let text = serde_json::to_string_pretty(&record).map_err(RunError::runtime)? + "\n";
            write_atomic(&path, text.as_bytes()).map_err(|e| RunError::write(&path, e))?;
        }
        let parallel = rayon::current_num_threads();
        match &sweep {
            Some(s) => observer.sweep_started(&self.case, s, parallel),
            None => observer.ensemble_started(&self.case, parallel),
        }
        // Whole-case parallelism: the runs are independent (they keep the
        // cores busy; the helper team would only compete with them).
        crate::team::enable(false, 0);
        let outcomes: Vec<Result<Vec<HeightResult>, RunError>> = units
            .par_iter()
            .zip(jobs)
            .map(|((_, unit, _), job)| {
                let mut runner = match job {
                    Job::Done(results) => return Ok(results),
                    Job::Run(runner) => *runner,
                };
                if let Some(o) = observer.run_observer(Some(unit)) {
                    runner = runner.observe(o);
                }
                runner.run()
            })
            .collect();
        let mut finished: Vec<Vec<(Variant, Vec<HeightResult>)>> = vec![Vec::new(); groups.len()];
        let mut failures = Vec::new();
        let mut interrupted = 0;
        for ((g, unit, _), outcome) in units.iter().zip(outcomes) {
            match outcome {
                Ok(results) => finished[*g].push((unit.clone(), results)),
                Err(RunError::Interrupted(_)) => interrupted += 1,
                Err(e) => failures.push(format!("{}: {}", unit.label, e.message())),
            }
        }
        let done: usize = finished.iter().map(Vec::len).sum();
        if interrupted > 0 {
            let mut message = format!(
                "interrupted: {done} of {} runs finished; the finished heights are saved. Continue with: towspread run --resume {}",
                units.len(),
                self.out.display()
            );
            if !failures.is_empty() {
                message.push_str(&format!("\nfailed:\n  {}", failures.join("\n  ")));
            }
            return Err(RunError::Interrupted(message));
        }
        if let Some(shard) = self.shard {
            // A shard's runs only: the study's tables come with the merge.
            return Ok(Outcome::Shard(ShardOutcome {
                shard,
                runs: units.len(),
                rows: finished
                    .into_iter()
                    .flatten()
                    .map(|(u, r)| (u.label, r))
                    .collect(),
                failures,
            }));
        }
        // Each ensemble's comparison with the measurements (in its folder's
        // summary.json; the outcome carries a lone ensemble's).
        let mut comparisons = Vec::new();
        let ensembles = if ensemble {
            let mut rows = Vec::new();
            for (group, members) in groups.iter().zip(&finished) {
                if members.is_empty() {
                    continue;
                }
                let (heights, comparison) = self.write_ensemble(group, members)?;
                rows.push((group.value.clone(), heights));
                comparisons.push(comparison);
            }
            rows
        } else {
            Vec::new()
        };
        let Some(sweep) = sweep else {
            let heights = ensembles
                .into_iter()
                .next()
                .map(|(_, h)| h)
                .unwrap_or_default();
            let comparison = comparisons.into_iter().next().flatten();
            return Ok(Outcome::Ensemble(EnsembleOutcome {
                members: finished
                    .into_iter()
                    .flatten()
                    .map(|(m, r)| (m.value, r))
                    .collect(),
                runs: units.len(),
                heights,
                comparison,
                failures,
            }));
        };
        // Without an ensemble, each value's one run.
        let rows: Vec<(String, Vec<HeightResult>)> = if ensemble {
            Vec::new()
        } else {
            groups
                .iter()
                .zip(finished)
                .filter_map(|(g, f)| f.into_iter().next().map(|(_, r)| (g.value.clone(), r)))
                .collect()
        };
        let table = if ensemble {
            csvfiles::ensemble_csv(Some(&sweep.key), &ensembles)
        } else {
            csvfiles::sweep_csv(&sweep.key, &rows)
        };
        write_atomic(&self.out.join("sweep.csv"), table.as_bytes())
            .map_err(|e| RunError::Runtime(format!("cannot write sweep.csv: {e}")))?;
        Ok(Outcome::Sweep(SweepOutcome {
            key: sweep.key,
            values: sweep.variants.len(),
            runs: units.len(),
            rows,
            ensembles,
            failures,
        }))
    }

    /// An ensemble's files: `ensemble.csv` and `summary.json` (its
    /// statistics per height and its members) in the group's folder.
    fn write_ensemble(
        &self,
        group: &Variant,
        members: &[(Variant, Vec<HeightResult>)],
    ) -> Result<(Vec<HeightStatistics>, Option<Comparison>), RunError> {
        let dir = self.out.join(&group.label);
        let results: Vec<&[HeightResult]> = members.iter().map(|(_, r)| r.as_slice()).collect();
        let heights = ensemble::statistics(&results);
        let seeds = group.case.ensemble_seeds();
        let complete = members.len() == seeds.len()
            && members
                .iter()
                .all(|(_, r)| r.len() == group.case.setup.heights_mm.len());
        let csv = csvfiles::ensemble_csv(None, &[(String::new(), heights.clone())]);
        write_atomic(&dir.join("ensemble.csv"), csv.as_bytes())
            .map_err(|e| RunError::write(&dir.join("ensemble.csv"), e))?;
        let measured = self.outputs.measured.as_ref();
        let comparison = measured.map(|m| ensemble_comparison(&heights, m));
        let source = measured.map(|m| crate::io::outputs::source_name(&m.path));
        let points: Vec<(f64, f64)> = results
            .iter()
            .flat_map(|r| r.iter().map(|r| (r.h_mm, r.spread_mm)))
            .collect();
        crate::io::outputs::ensemble_outputs(
            &dir,
            &crate::io::outputs::EnsembleInfo::from_case(&group.case),
            &heights,
            results.len(),
            &points,
            measured.map(|m| m.points.as_slice()).zip(source.as_deref()),
        )
        .map_err(|e| RunError::Runtime(e.to_string()))?;
        let mut summary = serde_json::json!({
            "name": group.case.name,
            "ensemble": {
                "seeds": seeds,
                "bundle_jitter": group.case.member_jitter(),
                "finished": members.iter().map(|(m, _)| &m.value).collect::<Vec<_>>(),
            },
            "heights": heights,
            "complete": complete,
        });
        if let Some(c) = &comparison {
            summary["measurements"] = serde_json::to_value(c).map_err(RunError::runtime)?;
        }
        let text = serde_json::to_string_pretty(&summary).map_err(RunError::runtime)? + "\n";
        write_atomic(&dir.join("summary.json"), text.as_bytes())
            .map_err(|e| RunError::write(&dir.join("summary.json"), e))?;
        if self.outputs.report || group.case.output.report {
            crate::io::report::write_report(&dir).map_err(RunError::Runtime)?;
        }
        Ok((heights, comparison))
    }
}
