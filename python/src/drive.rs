//! Running the library's code off the interpreter: the work runs on a
//! worker of the thread pool (as the command line runs it, with the
//! helper team for a single run) while the calling thread, with the GIL
//! released between looks, polls for signals (Ctrl-C sets the library's
//! stop flag) and hands the progress to Python.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::mpsc::{RecvTimeoutError, channel};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use pyo3::prelude::*;

use towspread::runner::RunError;
use towspread::solver::StopFlag;

use crate::capture::Shared;

/// How often the calling thread looks at signals and progress.
const POLL: Duration = Duration::from_millis(100);

/// The thread pool every run runs on (RAYON_NUM_THREADS threads, as the
/// command line's), built once per process.
fn pool() -> &'static rayon::ThreadPool {
    static POOL: OnceLock<rayon::ThreadPool> = OnceLock::new();
    POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .thread_name(|k| format!("towspread-{k}"))
            .build()
            .expect("thread pool")
    })
}

/// Hand what the runs said since the last look to `progress` (a callable
/// `(done, total, status, lines, warnings)`, `lines` as `(done, line)`
/// pairs), if anything changed.
fn report(shared: &Shared, progress: &Bound<'_, PyAny>, seen: &mut u64) -> PyResult<()> {
    let (done, total, status, lines, warnings) = {
        let mut p = shared.progress();
        if p.version == *seen {
            return Ok(());
        }
        *seen = p.version;
        (
            p.done,
            p.total,
            p.status(),
            std::mem::take(&mut p.lines),
            std::mem::take(&mut p.warnings),
        )
    };
    progress.call1((done, total, status, lines, warnings))?;
    Ok(())
}

/// Run `work` on the pool with the GIL released; `Err` of the outer
/// result: the work panicked. The second value is a Python error raised
/// while it ran (a signal's, or the progress callable's), after which
/// `stop` was set and the work was waited for.
pub fn drive<R: Send>(
    py: Python<'_>,
    shared: &Arc<Shared>,
    progress: &Bound<'_, PyAny>,
    stop: &StopFlag,
    work: impl FnOnce() -> R + Send,
) -> PyResult<(R, Option<PyErr>)> {
    let (tx, rx) = channel();
    let rx = Mutex::new(rx);
    std::thread::scope(|s| {
        s.spawn(move || {
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                pool().install(|| {
                    // As the command line: the per-step regions of a single
                    // run go to the helper team (TOWSPREAD_TEAM=0 leaves
                    // them on rayon); a study of several runs turns it off.
                    let threads = rayon::current_num_threads();
                    let team = std::env::var("TOWSPREAD_TEAM").map_or(true, |v| v != "0");
                    towspread::team::enable(team && threads > 1, threads - 1);
                    work()
                })
            }));
            let _ = tx.send(outcome);
        });
        let mut pending: Option<PyErr> = None;
        let mut seen = u64::MAX;
        loop {
            let got = py.detach(|| {
                rx.lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .recv_timeout(POLL)
            });
            match got {
                Ok(outcome) => {
                    if pending.is_none()
                        && let Err(e) = report(shared, progress, &mut seen)
                    {
                        pending = Some(e);
                    }
                    return match outcome {
                        Ok(r) => Ok((r, pending)),
                        Err(panic) => {
                            let why = panic
                                .downcast_ref::<String>()
                                .cloned()
                                .or_else(|| panic.downcast_ref::<&str>().map(|s| (*s).to_owned()))
                                .unwrap_or_else(|| "unknown".into());
                            Err(crate::errors::RunError::new_err(format!(
                                "internal error: the run panicked: {why}"
                            )))
                        }
                    };
                }
                Err(RecvTimeoutError::Timeout) => {
                    if pending.is_some() {
                        continue;
                    }
                    let looked = py
                        .check_signals()
                        .and_then(|()| report(shared, progress, &mut seen));
                    if let Err(e) = looked {
                        stop.set();
                        pending = Some(e);
                    }
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(crate::errors::RunError::new_err(
                        "internal error: the run's thread ended without an answer",
                    ));
                }
            }
        }
    })
}

/// The Python error of a run: a stop asked for from Python (Ctrl-C)
/// raises that error, with the library's message when it is a
/// `KeyboardInterrupt` and the library stopped; otherwise the run's own.
pub fn finish<T>(
    py: Python<'_>,
    outcome: Result<T, RunError>,
    pending: Option<PyErr>,
) -> PyResult<T> {
    match (outcome, pending) {
        (Err(RunError::Interrupted(m)), Some(e))
            if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) =>
        {
            Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(m))
        }
        (_, Some(e)) => Err(e),
        (Err(e), None) => Err(crate::errors::run(e)),
        (Ok(v), None) => Ok(v),
    }
}
