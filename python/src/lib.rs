//! `towspread._towspread`: the towspread library driven from Python. The
//! package `towspread` (python/towspread/) wraps it; every run goes through
//! the library's `Study` (and `fit`), as `towspread run` and
//! `towspread fit` do, so the numbers are the command line's bit for bit.

mod capture;
mod case;
mod drive;
mod errors;

use std::path::PathBuf;

use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString};

use towspread::io::measurements;
use towspread::runner::fit::{Evaluation, FitSpec, fit};
use towspread::runner::{Measured, Outcome, Study};
use towspread::simulation::HeightResult;
use towspread::solver::StopFlag;

use capture::{Column, RunCapture, Shared, StudyCapture, Table};
use case::PyCase;

/// A JSON value (the library's serialised results) as Python objects.
fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|v| json_to_py(py, v))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, v) in o {
                d.set_item(k, json_to_py(py, v)?)?;
            }
            d.into_any()
        }
    })
}

/// Anything the library serialises, as Python objects.
fn to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(v)
        .map_err(|e| errors::RunError::new_err(format!("cannot convert a result: {e}")))?;
    json_to_py(py, &value)
}

/// Named columns as a dict of NumPy arrays (text columns as lists).
fn table_to_py<'py>(py: Python<'py>, table: Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, column) in table {
        match column {
            Column::F(v) => d.set_item(name, v.into_pyarray(py))?,
            Column::I(v) => d.set_item(name, v.into_pyarray(py))?,
            Column::B(v) => d.set_item(name, v.into_pyarray(py))?,
            Column::S(v) => d.set_item(name, PyList::new(py, v)?)?,
        }
    }
    Ok(d)
}

fn result_to_py<'py>(py: Python<'py>, r: &HeightResult) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, r)
}

/// One run's capture as a dict: protocol, settled, heights (result,
/// particles, history, fields, coarse, coarse_shape), error.
fn run_to_py<'py>(py: Python<'py>, run: RunCapture) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match &run.protocol {
        Some(p) => d.set_item("protocol", json_to_py(py, p)?)?,
        None => d.set_item("protocol", py.None())?,
    }
    match &run.settled {
        Some(s) => d.set_item("settled", result_to_py(py, s)?)?,
        None => d.set_item("settled", py.None())?,
    }
    let heights = PyList::empty(py);
    for h in run.heights {
        let hd = PyDict::new(py);
        hd.set_item("result", result_to_py(py, &h.result)?)?;
        hd.set_item("particles", table_to_py(py, h.particles)?)?;
        hd.set_item("history", table_to_py(py, h.history)?)?;
        match h.fields {
            Some(f) => hd.set_item("fields", table_to_py(py, f)?)?,
            None => hd.set_item("fields", py.None())?,
        }
        match h.coarse {
            Some((c, (nx, ny))) => {
                hd.set_item("coarse", table_to_py(py, c)?)?;
                hd.set_item("coarse_shape", (ny, nx))?;
            }
            None => {
                hd.set_item("coarse", py.None())?;
                hd.set_item("coarse_shape", py.None())?;
            }
        }
        heights.append(hd)?;
    }
    d.set_item("heights", heights)?;
    d.set_item("error", run.error)?;
    Ok(d)
}

/// Run a case, its ensemble or its sweep into `out`, as `towspread run
/// CASE --out OUT [--measurements M] [--initial I] [--report]` does.
/// `progress(done, total, status, lines, warnings)` is called from this
/// thread while it runs; `follow` asks for the solver's progress and the
/// lines of each stage.
#[pyfunction]
#[pyo3(signature = (case, out, progress, measurements = None, initial = None, report = false, follow = true))]
#[allow(clippy::too_many_arguments)]
fn _run<'py>(
    py: Python<'py>,
    case: PyRef<'py, PyCase>,
    out: PathBuf,
    progress: Bound<'py, PyAny>,
    measurements: Option<PathBuf>,
    initial: Option<PathBuf>,
    report: bool,
    follow: bool,
) -> PyResult<Bound<'py, PyDict>> {
    // The study as `towspread run` builds it (cli/src/main.rs `study`).
    let mut study = Study::new(case.case.clone(), &out);
    drop(case);
    if let Some(p) = &measurements {
        study = study.measurements(p).map_err(errors::run)?;
    }
    if out.exists() && !out.is_dir() {
        return Err(errors::input(format!(
            "output directory {} exists and is not a directory",
            out.display()
        )));
    }
    if let Some(p) = &initial {
        study = study.initial(p).map_err(errors::run)?;
    }
    let study = study.report(report);
    let the_case = study.case().clone();
    let sweep = the_case.sweep().map_err(errors::case)?;
    let total: usize = the_case
        .variants()
        .map_err(errors::case)?
        .iter()
        .map(|v| v.case.members().len() * (1 + v.case.setup.heights_mm.len()))
        .sum();
    let stop = StopFlag::default();
    // The study's relaxers watch the flag (and say how to continue).
    let shared = Shared::new(true, follow, total, true, None);
    let study = study.stop(stop.clone());
    let observer = StudyCapture(shared.clone());
    let (outcome, pending) = drive::drive(py, &shared, &progress, &stop, || study.run(&observer))?;
    let outcome = drive::finish(py, outcome, pending)?;
    let d = PyDict::new(py);
    let runs = PyDict::new(py);
    for (label, run) in shared.take_runs() {
        runs.set_item(label, run_to_py(py, run)?)?;
    }
    d.set_item("runs", runs)?;
    let variants: Vec<(String, String)> = sweep
        .as_ref()
        .map(|s| {
            s.variants
                .iter()
                .map(|v| (v.label.clone(), v.value.clone()))
                .collect()
        })
        .unwrap_or_default();
    d.set_item("variants", variants)?;
    d.set_item("relaxer", sweep.as_ref().and_then(|s| s.relaxer.clone()))?;
    match outcome {
        Outcome::Case(_) => {
            d.set_item("kind", "case")?;
            d.set_item("failures", PyList::empty(py))?;
            d.set_item("error", py.None())?;
        }
        Outcome::Ensemble(e) => {
            d.set_item("kind", "ensemble")?;
            d.set_item("seeds", the_case.ensemble_seeds())?;
            d.set_item("jitter", the_case.member_jitter())?;
            d.set_item("statistics", to_py(py, &e.heights)?)?;
            d.set_item(
                "members",
                e.members.iter().map(|(m, _)| m.clone()).collect::<Vec<_>>(),
            )?;
            d.set_item("comparison", to_py(py, &e.comparison)?)?;
            d.set_item("error", e.error().map(|e| e.message().to_owned()))?;
            d.set_item("failures", e.failures)?;
        }
        Outcome::Sweep(s) => {
            d.set_item("kind", "sweep")?;
            d.set_item("key", &s.key)?;
            d.set_item(
                "rows",
                s.rows.iter().map(|(v, _)| v.clone()).collect::<Vec<_>>(),
            )?;
            let ensembles = PyList::empty(py);
            for (value, heights) in &s.ensembles {
                ensembles.append((value, to_py(py, heights)?))?;
            }
            d.set_item("ensembles", ensembles)?;
            d.set_item("error", s.error().map(|e| e.message().to_owned()))?;
            d.set_item("failures", s.failures)?;
        }
        Outcome::AlreadyComplete | Outcome::Shard(_) => {
            return Err(errors::RunError::new_err(
                "internal error: a fresh study ended as a continued or sharded one",
            ));
        }
    }
    Ok(d)
}

/// Fit `key` of `case` to measured spreads, as `towspread fit` does: the
/// measurements from a file (`path`) or CSV text (`text`, named `origin`).
#[pyfunction]
#[pyo3(signature = (case, key, lo, hi, out, progress, path = None, text = None, origin = "measurements".to_owned(), tolerance = None, max_evaluations = 30, follow = true))]
#[allow(clippy::too_many_arguments)]
fn _fit<'py>(
    py: Python<'py>,
    case: PyRef<'py, PyCase>,
    key: String,
    lo: f64,
    hi: f64,
    out: PathBuf,
    progress: Bound<'py, PyAny>,
    path: Option<PathBuf>,
    text: Option<String>,
    origin: String,
    tolerance: Option<f64>,
    max_evaluations: u64,
    follow: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let the_case = case.case.clone();
    drop(case);
    let points = match (&path, &text) {
        (Some(p), None) => Measured::read(p).map_err(errors::run)?.points,
        (None, Some(t)) => {
            measurements::parse(t, &origin).map_err(|e| errors::input(e.to_string()))?
        }
        _ => {
            return Err(errors::input(
                "fit: give the measurements as a file or as rows, one of them",
            ));
        }
    };
    let spec = FitSpec {
        tolerance: tolerance.unwrap_or(0.01 * (hi - lo).abs()),
        range: (lo, hi),
        key,
        max_evaluations,
    };
    let stop = StopFlag::default();
    // Brent's search may make one evaluation more than its iterations: no
    // total is shown.
    let shared = Shared::new(false, follow, 0, false, Some(stop.clone()));
    let observer = StudyCapture(shared.clone());
    let said = {
        let shared = shared.clone();
        let key = spec.key.clone();
        move |e: &Evaluation| {
            {
                let mut p = shared.progress();
                p.done += 1;
                p.version += 1;
            }
            if follow {
                shared.say(format!(
                    "{key} = {:<12.6} objective {:.4e} mm²  spreads {:?} mm",
                    e.value,
                    e.objective,
                    e.spreads_mm
                        .iter()
                        .map(|w| (w * 1e4).round() / 1e4)
                        .collect::<Vec<_>>()
                ));
            }
        }
    };
    // The library's fit has no stop flag of its own: a stop ends the
    // evaluation running at its next stage (the observer's error), whose
    // error ends the search.
    let (outcome, pending) = drive::drive(py, &shared, &progress, &stop, || {
        fit(&the_case, &points, &spec, &out, &observer, &said)
    })?;
    let outcome = drive::finish(py, outcome, pending)?;
    to_py(py, &outcome)
}

/// Wilson's spread width w = (12 A h)^(1/3), mm, for a tow cross-section
/// A (mm²) at heights h (mm), as `towspread wilson` gives it.
#[pyfunction]
fn wilson_width(area_mm2: f64, h_mm: f64) -> PyResult<f64> {
    if !(area_mm2.is_finite() && area_mm2 > 0.0) {
        return Err(errors::input(format!(
            "invalid `--area-mm2` = {area_mm2}: a positive finite number"
        )));
    }
    if !(h_mm.is_finite() && h_mm > 0.0) {
        return Err(errors::input(format!(
            "invalid `--height-mm` = {h_mm}: a positive finite number"
        )));
    }
    Ok(towspread::wilson::spread_width(area_mm2, h_mm))
}

/// The native part of the `towspread` package.
#[pymodule]
fn _towspread(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyCase>()?;
    m.add("InputError", py.get_type::<errors::InputError>())?;
    m.add("CaseError", py.get_type::<errors::CaseError>())?;
    m.add("RunError", py.get_type::<errors::RunError>())?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    m.add_function(wrap_pyfunction!(_fit, m)?)?;
    m.add_function(wrap_pyfunction!(wilson_width, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DEFAULT_CASE", towspread::case::DEFAULT_CASE)?;
    Ok(())
}
