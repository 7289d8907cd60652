//! Why a run or a study did not finish: bad input, a failed run, or a stop.

use crate::case::CaseError;
use crate::simulation::SimulationError;

/// An error of a [`super::Runner`] or a [`super::Study`], by what caused it
/// (the command line maps them to exit codes 2, 1 and 130).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RunError {
    /// Bad input: a case, a file given, a folder to resume (nothing run).
    #[error("{0}")]
    Input(String),
    /// A run that failed: it diverged, or a file could not be written
    /// (the heights finished before are kept).
    #[error("{0}")]
    Runtime(String),
    /// Stopped through the stop flag (Ctrl-C); the message says how to
    /// continue.
    #[error("{0}")]
    Interrupted(String),
}

impl RunError {
    /// An [`RunError::Input`] with the message of `e`.
    pub fn input(e: impl std::fmt::Display) -> Self {
        Self::Input(e.to_string())
    }

    /// A [`RunError::Runtime`] with the message of `e`.
    pub fn runtime(e: impl std::fmt::Display) -> Self {
        Self::Runtime(e.to_string())
    }

    /// The message alone.
    pub fn message(&self) -> &str {
        match self {
            Self::Input(m) | Self::Runtime(m) | Self::Interrupted(m) => m,
        }
    }

    /// "cannot write PATH: why".
    pub(crate) fn write(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self::Runtime(format!("cannot write {}: {e}", path.display()))
    }

    pub(crate) fn read(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Self::Input(format!("cannot read {}: {e}", path.display()))
    }
}

impl From<CaseError> for RunError {
    fn from(e: CaseError) -> Self {
        Self::input(e)
    }
}

impl From<SimulationError> for RunError {
    /// A bad geometry is bad input; anything else a failed run (an
    /// interruption is turned into [`RunError::Interrupted`] by the runner,
    /// which knows where the run can be continued).
    fn from(e: SimulationError) -> Self {
        match e {
            SimulationError::Geometry(g) => Self::input(g),
            other => Self::runtime(other),
        }
    }
}

impl From<crate::io::outputs::OutputError> for RunError {
    fn from(e: crate::io::outputs::OutputError) -> Self {
        Self::Runtime(format!("cannot write {e}"))
    }
}
