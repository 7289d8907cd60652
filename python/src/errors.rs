//! The exceptions: the library's errors as Python sees them.

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use towspread::case::CaseError as LibCaseError;
use towspread::runner::RunError as LibRunError;

pyo3::create_exception!(
    towspread,
    InputError,
    PyValueError,
    "Bad input (a case, a file given, an output folder): nothing was run; the command line's exit code 2."
);
pyo3::create_exception!(
    towspread,
    CaseError,
    InputError,
    "A case that cannot be used: the message names the key, the value and what is allowed, word for word as `towspread run --set key=value` says it."
);
pyo3::create_exception!(
    towspread,
    RunError,
    PyRuntimeError,
    "A run that failed (it diverged, or a file could not be written; the heights finished before are kept): the command line's exit code 1."
);

/// A case error as `CaseError`, with the library's message.
pub fn case(e: LibCaseError) -> PyErr {
    CaseError::new_err(e.to_string())
}

/// Bad input other than a case.
pub fn input(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// A run's error by its kind: bad input, a failed run, a stop.
pub fn run(e: LibRunError) -> PyErr {
    match e {
        LibRunError::Input(m) => InputError::new_err(m),
        LibRunError::Runtime(m) => RunError::new_err(m),
        LibRunError::Interrupted(m) => PyKeyboardInterrupt::new_err(m),
    }
}
