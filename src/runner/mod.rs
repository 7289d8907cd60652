//! Running a case: [`Runner`] runs one case's protocol (settling, then
//! every height, or continues it from its checkpoint) and tells its
//! [`Observer`]s; a [`Study`] is a case or its sweep, run in parallel over
//! the values and continued where it stopped. Nothing here prints: the
//! files are written by the [`OutputWriter`] and the [`CheckpointWriter`],
//! what is said on a terminal is up to the caller's observers. A finished
//! run's report can be rewritten from its files ([`rewrite_report`]).

pub mod chains;
mod checkpoints;
mod error;
pub mod fit;
mod merge;
pub mod observer;
mod report;
mod study;
mod writer;

use std::path::{Path, PathBuf};

pub use checkpoints::CheckpointWriter;
pub use error::RunError;
pub use merge::merge_shards;
pub use observer::{Observer, Stage, StageKind};
pub use report::{Rewritten, rewrite_report};
pub use study::is_complete;
pub use study::{
    CASE_COPY, INITIAL_COPY, MEASUREMENTS_COPY, Outcome, Silent, Study, StudyObserver,
};
pub use study::{EnsembleOutcome, SHARD_RECORD, Shard, ShardOutcome, ShardRecord, SweepOutcome};
pub use writer::{Measured, OutputWriter, Outputs};

use crate::case::{Case, ModelKind};
use crate::io::checkpoint::Checkpoint;
use crate::io::summary::Protocol;
use crate::simulation::{HeightResult, InitialState, Simulation, SimulationError};
use crate::solver::{ProgressHook, StopFlag};
use observer::{HeightFailed, HeightFinished, RunFinished, RunStarted, Settled};

/// One case's run into its output folder: settling, then every height
/// (restored from `checkpoint.bin` when continuing), each stage reported
/// to the observers: first the output writer, then the checkpoint writer,
/// then the ones added with [`Runner::observe`].
pub struct Runner {
    case: Case,
    sim: Simulation,
    out: PathBuf,
    restored: Option<Checkpoint>,
    resume_dir: PathBuf,
    stop_after: Option<usize>,
    observers: Observers,
}

impl Runner {
    /// A fresh run of `case` into `out` (from `initial` instead of the
    /// hexagonal bundle when given).
    pub fn new(
        case: Case,
        out: impl Into<PathBuf>,
        initial: Option<InitialState>,
    ) -> Result<Self, RunError> {
        Self::prepare(case, out.into(), initial, false)
    }

    /// The run of `case` in `out`, continued from `out/checkpoint.bin`
    /// after its last finished height; a fresh run when there is none.
    pub fn resume(
        case: Case,
        out: impl Into<PathBuf>,
        initial: Option<InitialState>,
    ) -> Result<Self, RunError> {
        Self::prepare(case, out.into(), initial, true)
    }

    pub(crate) fn prepare(
        case: Case,
        out: PathBuf,
        initial: Option<InitialState>,
        resume: bool,
    ) -> Result<Self, RunError> {
        let mut sim = Simulation::with_state(case.spec(), initial)?;
        let restored = if resume {
            Checkpoint::read(&out).map_err(RunError::Input)?
        } else {
            None
        };
        if let Some(c) = &restored {
            if c.results.len() > case.setup.heights_mm.len() {
                return Err(RunError::Input(format!(
                    "{}: {} heights done, the case has {}",
                    out.display(),
                    c.results.len(),
                    case.setup.heights_mm.len()
                )));
            }
            sim.restore(c.state.clone())
                .map_err(|e| RunError::Input(format!("{}: {e}", out.display())))?;
            sim.settled = Some(c.settled.clone());
        }
        Ok(Self {
            observers: Observers {
                writer: Some(OutputWriter::new(&out, Outputs::default())),
                checkpoints: Some(CheckpointWriter::new(&out)),
                others: Vec::new(),
            },
            case,
            sim,
            resume_dir: out.clone(),
            out,
            restored,
            stop_after: None,
        })
    }

    /// What the output writer writes besides the per-height files.
    pub fn outputs(mut self, outputs: Outputs) -> Self {
        self.observers.writer = Some(OutputWriter::new(&self.out, outputs));
        self
    }

    /// Tell `observer` of every stage (after the writers).
    pub fn observe(mut self, observer: Box<dyn Observer>) -> Self {
        self.observers.others.push(observer);
        self
    }

    /// Stop at the solver's next check once `flag` is set (Ctrl-C).
    pub fn stop(mut self, flag: StopFlag) -> Self {
        self.sim.stop = Some(flag);
        self
    }

    /// Stop as [`Runner::stop`]'s flag would (setting it) once the k-th
    /// height of the case has finished, counted from its first height (a
    /// continued run counts the heights done before too). For tests.
    pub fn stop_after_heights(mut self, k: Option<usize>) -> Self {
        self.stop_after = k;
        if k.is_some() && self.sim.stop.is_none() {
            self.sim.stop = Some(StopFlag::default());
        }
        self
    }

    /// The folder an interrupted run is continued from, named in its
    /// message (the sweep's folder for one of its values; `out` unless set).
    pub fn resume_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.resume_dir = dir.into();
        self
    }

    /// The heights restored from the checkpoint (`None` for a fresh run).
    pub fn restored(&self) -> Option<&[HeightResult]> {
        self.restored.as_ref().map(|c| c.results.as_slice())
    }

    /// The case being run.
    pub fn case(&self) -> &Case {
        &self.case
    }

    /// The run's output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Run the remaining stages; the results of every height of the case.
    pub fn run(mut self) -> Result<Vec<HeightResult>, RunError> {
        let outcome = self.run_stages();
        if let Err(e) = &outcome {
            self.observers.run_failed(e);
        }
        outcome
    }

    fn run_stages(&mut self) -> Result<Vec<HeightResult>, RunError> {
        let interrupted = {
            let (out, whole) = (self.out.display().to_string(), self.resume_dir.clone());
            move |stage: &str| {
                RunError::Interrupted(format!(
                    "interrupted during {stage}; the heights finished before are saved in {out}. Continue with: towspread run --resume {}",
                    whole.display()
                ))
            }
        };
        let protocol = Protocol::of(&self.sim);
        let restored = self.restored.take();
        let Self {
            case,
            sim,
            out,
            stop_after,
            observers,
            ..
        } = self;
        let (case, heights) = (&*case, case.setup.heights_mm.len());
        observers.each(|o| {
            o.run_started(&RunStarted {
                case,
                sim,
                protocol: &protocol,
                out,
                resumed: restored.as_ref().map(|c| c.results.as_slice()),
            })
        })?;
        let stop_rule = sim.relaxer().stop_rule();
        let (settled, mut results) = match restored {
            Some(c) => (c.settled, c.results),
            None => {
                let stage = Stage {
                    kind: StageKind::Settling,
                    label: format!("settling h = {} mm", case.solver.settle_height_mm),
                    stop_rule,
                };
                sim.progress = observers.stage_started(&stage);
                let settled = sim.settle();
                observers.stage_stopped(&stage);
                let settled = match settled {
                    Err(SimulationError::Interrupted { stage, .. }) => {
                        return Err(interrupted(&stage));
                    }
                    other => other?,
                };
                observers.each(|o| {
                    o.settled(&Settled {
                        case,
                        sim,
                        settled: &settled,
                    })
                })?;
                (settled, Vec::new())
            }
        };
        for k in results.len()..heights {
            let stage = Stage {
                kind: StageKind::Height(k),
                label: format!("h = {} mm", case.setup.heights_mm[k]),
                stop_rule,
            };
            sim.progress = observers.stage_started(&stage);
            let mut chain = None;
            let r = if case.model.kind == ModelKind::Chains {
                chains::run_height(case, sim, k).map(|c| {
                    chain = Some((c.tow, c.tow2d));
                    c.result
                })
            } else {
                sim.run_height(k)
            };
            observers.stage_stopped(&stage);
            let mut r = match r {
                Ok(r) => r,
                Err(error) => {
                    observers.each(|o| {
                        o.height_failed(&HeightFailed {
                            case,
                            k,
                            error: &error,
                            settled: &settled,
                            results: &results,
                        })
                    })?;
                    return Err(match error {
                        SimulationError::Interrupted { stage, .. } => interrupted(&stage),
                        other => other.into(),
                    });
                }
            };
            let fields = if case.output.fields {
                let f = crate::fields::of_simulation(
                    sim,
                    sim.spec.heights[k],
                    &case.output.field_settings(),
                )
                .map_err(RunError::runtime)?;
                r.fields = Some(f.summary.clone());
                Some(f)
            } else {
                None
            };
            results.push(r);
            macro_rules! finished {
                ($sim:expr, $chains:expr) => {
                    HeightFinished {
                        case,
                        sim: $sim,
                        k,
                        chains: $chains,
                        result: results.last().expect("just pushed"),
                        fields: fields.as_ref(),
                        settled: &settled,
                        results: &results,
                    }
                };
            }
            match chain {
                None => observers.each(|o| o.height_finished(&finished!(sim, None)))?,
                Some((tow, tow2d)) => {
                    // The writers see the chains' cross-section; the
                    // checkpoint, the 2D state the next height goes on from.
                    let checkpoints = observers.checkpoints.take();
                    let written =
                        observers.each(|o| o.height_finished(&finished!(sim, Some(&tow))));
                    observers.checkpoints = checkpoints;
                    written?;
                    sim.restore(tow2d).map_err(RunError::Runtime)?;
                    if let Some(c) = &mut observers.checkpoints {
                        c.height_finished(&finished!(sim, Some(&tow)))?;
                    }
                }
            }
            if *stop_after == Some(results.len())
                && let Some(s) = &sim.stop
            {
                s.set();
            }
            if sim.stop.as_ref().is_some_and(StopFlag::is_set) && results.len() < heights {
                return Err(interrupted(&format!(
                    "the run after h = {} mm",
                    case.setup.heights_mm[k]
                )));
            }
        }
        observers.finished(case, &settled, &results)?;
        Ok(results)
    }
}

/// A run's observers: the library's writers first, then the others.
struct Observers {
    writer: Option<OutputWriter>,
    checkpoints: Option<CheckpointWriter>,
    others: Vec<Box<dyn Observer>>,
}

impl Observers {
    /// Call `f` on every observer in turn, passing on the output writer's
    /// warnings; the first error ends the round.
    fn each(
        &mut self,
        mut f: impl FnMut(&mut dyn Observer) -> Result<(), RunError>,
    ) -> Result<(), RunError> {
        if let Some(w) = &mut self.writer {
            let r = f(w);
            self.pass_warnings();
            r?;
        }
        if let Some(c) = &mut self.checkpoints {
            f(c)?;
        }
        for o in &mut self.others {
            f(o.as_mut())?;
        }
        Ok(())
    }

    fn pass_warnings(&mut self) {
        let Some(w) = &mut self.writer else { return };
        for m in w.take_warnings() {
            for o in &mut self.others {
                o.warning(&m);
            }
        }
    }

    /// The first progress hook any observer returns for `stage`.
    fn stage_started(&mut self, stage: &Stage) -> Option<ProgressHook> {
        let mut hook = None;
        let _ = self.each(|o| {
            let h = o.stage_started(stage);
            if hook.is_none() {
                hook = h;
            }
            Ok(())
        });
        hook
    }

    fn stage_stopped(&mut self, stage: &Stage) {
        let _ = self.each(|o| {
            o.stage_stopped(stage);
            Ok(())
        });
    }

    fn run_failed(&mut self, error: &RunError) {
        let _ = self.each(|o| {
            o.run_failed(error);
            Ok(())
        });
    }

    /// The end of the run: the writer, then the others with what it wrote.
    fn finished(
        &mut self,
        case: &Case,
        settled: &HeightResult,
        results: &[HeightResult],
    ) -> Result<(), RunError> {
        let mut event = RunFinished {
            case,
            settled,
            results,
            written: None,
        };
        if let Some(w) = &mut self.writer {
            let r = w.run_finished(&event);
            self.pass_warnings();
            r?;
        }
        let written = self.writer.as_ref().and_then(|w| w.written().cloned());
        event.written = written.as_ref();
        if let Some(c) = &mut self.checkpoints {
            c.run_finished(&event)?;
        }
        for o in &mut self.others {
            o.run_finished(&event)?;
        }
        Ok(())
    }
}
