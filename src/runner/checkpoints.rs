//! `checkpoint.bin`, rewritten after settling and after every height: what
//! a stopped run continues from.

use std::path::{Path, PathBuf};

use crate::io::checkpoint::{self, Checkpoint};
use crate::simulation::{HeightResult, Simulation};

use super::RunError;
use super::observer::{HeightFinished, Observer, Settled};

/// The [`Observer`] that keeps a run's checkpoint in its output folder.
pub struct CheckpointWriter {
    out: PathBuf,
}

impl CheckpointWriter {
    /// A writer for the output folder `out`.
    pub fn new(out: &Path) -> Self {
        Self {
            out: out.to_path_buf(),
        }
    }

    fn write(
        &self,
        sim: &Simulation,
        settled: &HeightResult,
        results: &[HeightResult],
    ) -> Result<(), RunError> {
        Checkpoint {
            settled: settled.clone(),
            results: results.to_vec(),
            state: sim.state(),
        }
        .write(&self.out)
        .map_err(|e| RunError::write(&self.out.join(checkpoint::FILE_NAME), e))
    }
}

impl Observer for CheckpointWriter {
    fn settled(&mut self, s: &Settled) -> Result<(), RunError> {
        self.write(s.sim, s.settled, &[])
    }

    fn height_finished(&mut self, h: &HeightFinished) -> Result<(), RunError> {
        self.write(h.sim, h.settled, h.results)
    }
}
