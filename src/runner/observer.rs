//! What a [`super::Runner`] reports while it runs, and to whom: the
//! [`Observer`] hooks, called in the order of the run, and the events they
//! are given.

use std::path::{Path, PathBuf};

use crate::case::Case;
use crate::fields::Fields;
use crate::io::measurements::Comparison;
use crate::io::summary::Protocol;
use crate::math::Real;
use crate::simulation::{HeightResult, Simulation, SimulationError};
use crate::solver::ProgressHook;

use super::RunError;

/// Told of every step of one run: its start, each stage (settling, then
/// every height) and its end. The output files, the checkpoints and, in
/// the command line, the terminal are observers. A hook that returns an
/// error ends the run with it (and the hooks after it are not called).
pub trait Observer: Send {
    /// The run starts: the case, its numerics, where it writes; with the
    /// heights finished before when it continues from a checkpoint.
    fn run_started(&mut self, _run: &RunStarted) -> Result<(), RunError> {
        Ok(())
    }

    /// A stage starts; an observer that follows the solver returns a hook
    /// (the first one returned is given to the solver).
    fn stage_started(&mut self, _stage: &Stage) -> Option<ProgressHook> {
        None
    }

    /// The solver is done with the stage, whether it finished or failed
    /// (the hooks that follow say which).
    fn stage_stopped(&mut self, _stage: &Stage) {}

    /// Settling has finished.
    fn settled(&mut self, _event: &Settled) -> Result<(), RunError> {
        Ok(())
    }

    /// A height has finished (with its fields when the case asks for them).
    fn height_finished(&mut self, _event: &HeightFinished) -> Result<(), RunError> {
        Ok(())
    }

    /// A height failed (diverged or was interrupted) after the heights
    /// before it had finished.
    fn height_failed(&mut self, _event: &HeightFailed) -> Result<(), RunError> {
        Ok(())
    }

    /// Every height has finished.
    fn run_finished(&mut self, _event: &RunFinished) -> Result<(), RunError> {
        Ok(())
    }

    /// The run ends with `error` (after any other hook).
    fn run_failed(&mut self, _error: &RunError) {}

    /// Something worth saying that does not stop the run.
    fn warning(&mut self, _message: &str) {}
}

/// The start of a run.
pub struct RunStarted<'a> {
    /// The case as run.
    pub case: &'a Case,
    /// The simulation the run starts from (fresh, or restored from a
    /// checkpoint).
    pub sim: &'a Simulation,
    /// How the run is made.
    pub protocol: &'a Protocol,
    /// The run's output folder.
    pub out: &'a Path,
    /// The heights finished before, when the run continues from a
    /// checkpoint; `None` for a fresh run.
    pub resumed: Option<&'a [HeightResult]>,
}

/// Which stage of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageKind {
    /// The initial settling stage.
    Settling,
    /// The k-th height of the case (from 0).
    Height(usize),
}

/// One stage of a run: settling, or one height.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// Settling or which height.
    pub kind: StageKind,
    /// "settling h = 1 mm", "h = 5 mm".
    pub label: String,
    /// The solver's stopping tolerance and the measure it bounds.
    pub stop_rule: (Real, &'static str),
}

/// Settling has finished.
pub struct Settled<'a> {
    /// The case as run.
    pub case: &'a Case,
    /// The simulation after settling.
    pub sim: &'a Simulation,
    /// The settling stage's result.
    pub settled: &'a HeightResult,
}

/// A height has finished.
pub struct HeightFinished<'a> {
    /// The case as run.
    pub case: &'a Case,
    /// The simulation at the height's equilibrium.
    pub sim: &'a Simulation,
    /// The height's index in the case.
    pub k: usize,
    /// The relaxed chains, when the case runs the chain model (`sim` then
    /// holds their cross-section at the top of the bar, except for the
    /// checkpoint writer, which sees the 2D state to continue from).
    pub chains: Option<&'a crate::models::chains::ChainTow>,
    /// The height's result (the last of `results`).
    pub result: &'a HeightResult,
    /// Its continuum fields, when the case asks for them.
    pub fields: Option<&'a Fields>,
    /// The settling stage's result.
    pub settled: &'a HeightResult,
    /// Every height finished so far, this one included.
    pub results: &'a [HeightResult],
}

/// A height has failed.
pub struct HeightFailed<'a> {
    /// The case as run.
    pub case: &'a Case,
    /// The failed height's index in the case.
    pub k: usize,
    /// Why it failed.
    pub error: &'a SimulationError,
    /// The settling stage's result.
    pub settled: &'a HeightResult,
    /// The heights finished before.
    pub results: &'a [HeightResult],
}

/// Every height has finished.
pub struct RunFinished<'a> {
    /// The case as run.
    pub case: &'a Case,
    /// The settling stage's result.
    pub settled: &'a HeightResult,
    /// Every height's result, in order.
    pub results: &'a [HeightResult],
    /// What the run's output writer wrote at the end (for the observers
    /// after it; `None` to the writer itself, or without one).
    pub written: Option<&'a Written>,
}

/// What the output writer wrote at the end of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Written {
    /// Seconds spent on the pictures and ParaView files.
    pub output_seconds: f64,
    /// `report.html`, when written.
    pub report: Option<PathBuf>,
    /// The comparison with measured spreads, when given.
    pub comparison: Option<Comparison>,
}
