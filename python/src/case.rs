//! `towspread.Case`: a case file with its `--set` overrides, loaded and
//! validated by the library exactly as the command line loads it.

use std::path::PathBuf;

use pyo3::exceptions::{PyKeyError, PyTypeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use towspread::case::{Case, CaseError, DEFAULT_CASE};

use crate::errors;

/// The origin the library names the built-in default case by.
const DEFAULT_ORIGIN: &str = "built-in default case";

/// A case: the TOML text it came from, where from, and the `--set`
/// overrides applied to it in order (the case is always
/// `Case::from_toml(text, origin, sets)`, as `towspread run CASE --set …`
/// builds it).
#[pyclass(module = "towspread", name = "Case")]
#[derive(Clone)]
pub struct PyCase {
    text: String,
    origin: String,
    sets: Vec<String>,
    pub(crate) case: Case,
}

impl PyCase {
    fn load(text: String, origin: String, sets: Vec<String>) -> PyResult<Self> {
        let case = Case::from_toml(&text, &origin, &sets).map_err(errors::case)?;
        Ok(Self {
            text,
            origin,
            sets,
            case,
        })
    }

    /// This case with one more `--set` argument (`key=value`), validated.
    pub(crate) fn with_set(&self, arg: String) -> PyResult<Self> {
        let mut sets = self.sets.clone();
        sets.push(arg);
        Self::load(self.text.clone(), self.origin.clone(), sets)
    }
}

/// The text `value` stands for on the command line: a `str` as given (as
/// the shell passes `--set key=value`), anything else as its TOML literal.
fn set_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if let Ok(s) = value.cast::<PyString>() {
        return s.extract::<String>();
    }
    Ok(toml_value(value)?.to_string())
}

/// A Python value as a TOML value (bool, int, float, str, list, tuple,
/// dict, and NumPy scalars and arrays through `tolist()`).
fn toml_value(value: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = value.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if value.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(value.extract::<i64>()?));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract::<f64>()?));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err("a case table's keys are strings"))?;
            table.insert(key, toml_value(&v)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items = value
            .try_iter()?
            .map(|v| toml_value(&v?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    if value.hasattr("tolist")? {
        return toml_value(&value.call_method0("tolist")?);
    }
    Err(PyTypeError::new_err(format!(
        "a case value is a bool, int, float, str, list or dict, not {}",
        value.get_type().name()?
    )))
}

/// A TOML value as a Python object.
pub(crate) fn toml_to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|v| toml_to_py(py, v))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, v) in t {
                d.set_item(k, toml_to_py(py, v)?)?;
            }
            d.into_any()
        }
    })
}

#[pymethods]
impl PyCase {
    /// Read and validate a case file, with optional `--set` arguments
    /// (`"key=value"`, applied in order).
    #[staticmethod]
    #[pyo3(signature = (path, sets = None))]
    fn from_file(path: PathBuf, sets: Option<Vec<String>>) -> PyResult<Self> {
        // As `Case::from_file`: the file's text, named by the path as given.
        let text = std::fs::read_to_string(&path).map_err(|source| {
            errors::case(CaseError::Read {
                path: path.display().to_string(),
                source,
            })
        })?;
        Self::load(text, path.display().to_string(), sets.unwrap_or_default())
    }

    /// The built-in default case (`cases/default.toml`: the simplified
    /// model at z_c = 96.2 mm), with optional `--set` arguments.
    #[staticmethod]
    #[pyo3(signature = (sets = None))]
    fn default(sets: Option<Vec<String>>) -> PyResult<Self> {
        Self::load(
            DEFAULT_CASE.to_owned(),
            DEFAULT_ORIGIN.to_owned(),
            sets.unwrap_or_default(),
        )
    }

    /// A case from TOML text; `origin` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "case text".to_owned(), sets = None))]
    fn from_toml(text: String, origin: String, sets: Option<Vec<String>>) -> PyResult<Self> {
        Self::load(text, origin, sets.unwrap_or_default())
    }

    /// Set one key, as `--set key=value` does, and return the case (the
    /// same object). A `str` value is taken as the command line takes it
    /// (TOML, or a bare string when it is not TOML: `"damped"`,
    /// `"[5, 10]"`); any other value as its TOML literal. A value the case
    /// does not allow raises `CaseError` with the command line's message
    /// and leaves the case as it was.
    fn set<'py>(
        mut slf: PyRefMut<'py, Self>,
        key: &str,
        value: &Bound<'py, PyAny>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let arg = format!("{key}={}", set_text(value)?);
        *slf = slf.with_set(arg)?;
        Ok(slf)
    }

    /// The value of a dotted key of the case as run (every default filled
    /// in), e.g. `case.get("model.particles")`.
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let table = toml::Table::try_from(&self.case)
            .map_err(|e| errors::input(format!("cannot serialise the case: {e}")))?;
        let mut here = &toml::Value::Table(table);
        for part in key.split('.') {
            here = here
                .get(part)
                .ok_or_else(|| PyKeyError::new_err(key.to_owned()))?;
        }
        toml_to_py(py, here)
    }

    /// The case as run, as a dict of its tables.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let table = toml::Table::try_from(&self.case)
            .map_err(|e| errors::input(format!("cannot serialise the case: {e}")))?;
        toml_to_py(py, &toml::Value::Table(table))
    }

    /// The case as run, as TOML (what a run saves as `case.toml`).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.case)
            .map_err(|e| errors::input(format!("cannot serialise the case: {e}")))
    }

    /// A copy (setting a key on it leaves this case alone).
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// Pickling: the case is rebuilt from its text, origin and overrides.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, (String, String, Vec<String>))> {
        let rebuild = slf.get_type().getattr("from_toml")?;
        let me = slf.borrow();
        Ok((
            rebuild,
            (me.text.clone(), me.origin.clone(), me.sets.clone()),
        ))
    }

    /// The case's `name`.
    #[getter]
    fn name(&self) -> String {
        self.case.name.clone()
    }

    /// `setup.heights_mm`: the heights run, mm.
    #[getter]
    fn heights_mm(&self) -> Vec<f64> {
        self.case.setup.heights_mm.clone()
    }

    /// `model.particles`.
    #[getter]
    fn particles(&self) -> usize {
        self.case.model.particles
    }

    /// Where the case came from: the file as given, "built-in default
    /// case" or the `origin` of `from_toml`.
    #[getter]
    fn origin(&self) -> String {
        self.origin.clone()
    }

    /// The `--set` arguments applied, in order.
    #[getter]
    fn sets(&self) -> Vec<String> {
        self.sets.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Case({:?} from {:?}, sets={:?})",
            self.case.name, self.origin, self.sets
        )
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<Self>()
            .is_ok_and(|o| o.borrow().case == self.case)
    }
}
