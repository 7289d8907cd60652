//! Fitting one key to measured spreads (`towspread fit`): the value of the
//! key in a range that minimises the sum of squared differences between
//! the model's spreads (an ensemble's means with `ensemble.seeds` > 1)
//! and the measured ones over the measured heights, found by Brent's
//! bounded 1D search (the `argmin` crate). Each evaluation is a run (or
//! ensemble) of its own into `OUT/eval_<k>/`; its uncertainty comes from
//! the ensemble's scatter (docs/guide.md "Fitting").

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use argmin::core::{CostFunction, Error as ArgminError, Executor, State};
use argmin::solver::brent::BrentOpt;

use crate::case::Case;
use crate::io::measurements::Measurement;
use crate::math::Real;

use super::{Outcome, RunError, Study, StudyObserver};

/// What to fit and how closely.
#[derive(Clone, Debug, PartialEq)]
pub struct FitSpec {
    /// The dotted key to fit (`model.cohesion`).
    pub key: String,
    /// The range searched, [lo, hi].
    pub range: (Real, Real),
    /// The search stops when it has the minimum to within this (in the
    /// key's units).
    pub tolerance: Real,
    /// Most evaluations (runs or ensembles) the search may make.
    pub max_evaluations: u64,
}

/// One evaluation of the objective.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// The key's value.
    pub value: Real,
    /// Σ (w − w_measured)² over the heights, mm².
    pub objective: Real,
    /// The model's spread per measured height (an ensemble's mean), mm.
    pub spreads_mm: Vec<Real>,
    /// The standard error of each mean (sd/√n; 0 for a single run), mm.
    pub standard_errors_mm: Vec<Real>,
    /// Its folder.
    pub dir: PathBuf,
}

/// One measured height against the fitted model.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Residual {
    /// Height h, mm.
    pub h_mm: Real,
    /// Measured mean spread, mm.
    pub measured_mm: Real,
    /// The model's spread at the fitted value, mm.
    pub model_mm: Real,
    /// model − measured, mm.
    pub residual_mm: Real,
}

/// The fit's answer.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FitOutcome {
    /// The fitted key.
    pub key: String,
    /// The fitted value.
    pub value: Real,
    /// Its standard uncertainty from the ensemble's scatter (None without
    /// an ensemble, or where the spreads do not move with the key).
    pub uncertainty: Option<Real>,
    /// The objective there, mm².
    pub objective: Real,
    /// The residuals there, per measured height.
    pub residuals: Vec<Residual>,
    /// Every evaluation, in the order made.
    pub evaluations: Vec<Evaluation>,
    /// Why the search stopped.
    pub stopped: String,
}

/// The measured heights (sorted) and their mean measured spreads, mm.
fn measured_heights(points: &[Measurement]) -> Vec<(Real, Real)> {
    let mut by_h: Vec<(Real, Vec<Real>)> = Vec::new();
    for m in points {
        match by_h.iter_mut().find(|(h, _)| *h == m.h_mm) {
            Some((_, v)) => v.push(m.spread_mm),
            None => by_h.push((m.h_mm, vec![m.spread_mm])),
        }
    }
    by_h.sort_by(|a, b| a.0.total_cmp(&b.0));
    by_h.into_iter()
        .map(|(h, v)| (h, v.iter().sum::<Real>() / v.len() as Real))
        .collect()
}

/// The objective as argmin sees it: each call a run of the case.
struct Objective<'a> {
    case: &'a Case,
    key: &'a str,
    measured: &'a [(Real, Real)],
    out: &'a Path,
    observer: &'a dyn StudyObserver,
    on_evaluation: &'a (dyn Fn(&Evaluation) + Sync),
    evaluations: Mutex<Vec<Evaluation>>,
    /// The first error of a run (argmin's own error type would lose it).
    failure: Mutex<Option<RunError>>,
}

impl Objective<'_> {
    fn evaluate(&self, value: Real) -> Result<Evaluation, RunError> {
        let k = self.evaluations.lock().expect("not poisoned").len();
        let label = format!("{}={value}", self.key);
        let case =
            self.case
                .with_value(self.key, toml::Value::Float(value), &format!("fit {label}"))?;
        let dir = self.out.join(format!("eval_{k}"));
        let outcome = Study::new(case, &dir).run(self.observer)?;
        let (spreads, errors): (Vec<Real>, Vec<Real>) = match outcome {
            Outcome::Case(results) => results.iter().map(|r| (r.spread_mm, 0.0)).unzip(),
            Outcome::Ensemble(e) => {
                if let Some(err) = e.error() {
                    return Err(err);
                }
                e.heights
                    .iter()
                    .map(|h| {
                        (
                            h.spread_mm.mean,
                            h.spread_mm.sd / (h.members as Real).sqrt(),
                        )
                    })
                    .unzip()
            }
            other => {
                return Err(RunError::Runtime(format!(
                    "fit {label}: not one run or ensemble: {other:?}"
                )));
            }
        };
        let objective = spreads
            .iter()
            .zip(self.measured)
            .map(|(w, (_, m))| (w - m).powi(2))
            .sum();
        let e = Evaluation {
            value,
            objective,
            spreads_mm: spreads,
            standard_errors_mm: errors,
            dir,
        };
        (self.on_evaluation)(&e);
        self.evaluations
            .lock()
            .expect("not poisoned")
            .push(e.clone());
        Ok(e)
    }
}

impl CostFunction for Objective<'_> {
    type Param = Real;
    type Output = Real;

    fn cost(&self, value: &Real) -> Result<Real, ArgminError> {
        match self.evaluate(*value) {
            Ok(e) => Ok(e.objective),
            Err(err) => {
                let message = err.message().to_string();
                self.failure
                    .lock()
                    .expect("not poisoned")
                    .get_or_insert(err);
                Err(ArgminError::msg(message))
            }
        }
    }
}

/// Fit `spec.key` of `case` (its heights replaced by the measured ones)
/// to the measurements `points`, each evaluation into `out/eval_<k>/`
/// (its runs told to `observer`, the evaluation to `on_evaluation`).
pub fn fit(
    case: &Case,
    points: &[Measurement],
    spec: &FitSpec,
    out: &Path,
    observer: &dyn StudyObserver,
    on_evaluation: &(dyn Fn(&Evaluation) + Sync),
) -> Result<FitOutcome, RunError> {
    let (lo, hi) = spec.range;
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return Err(RunError::Input(format!(
            "fit --range {lo} {hi}: give LO < HI, both finite"
        )));
    }
    if !(spec.tolerance.is_finite() && spec.tolerance > 0.0) {
        return Err(RunError::Input(format!(
            "fit --tolerance {}: a positive number (in the key's units)",
            spec.tolerance
        )));
    }
    if case.sweep.is_some() {
        return Err(RunError::Input(
            "fit: the case has a [sweep]; fit one key of a case without one".into(),
        ));
    }
    let measured = measured_heights(points);
    if measured.is_empty() {
        return Err(RunError::Input(
            "fit: the measurements hold no point".into(),
        ));
    }
    let heights = toml::Value::Array(
        measured
            .iter()
            .map(|(h, _)| toml::Value::Float(*h))
            .collect(),
    );
    let mut case = case.with_value("setup.heights_mm", heights, "fit: the measured heights")?;
    // Only the numbers matter to the search: no pictures, fields or
    // ParaView files for its evaluations.
    case.output.plots = false;
    case.output.vtk = false;
    case.output.fields = false;
    case.output.report = false;
    // Both ends must be valid values of the key (refused before any run).
    for v in [lo, hi] {
        case.with_value(
            &spec.key,
            toml::Value::Float(v),
            &format!("fit {}={v}", spec.key),
        )?;
    }
    std::fs::create_dir_all(out).map_err(|e| RunError::write(out, e))?;
    let objective = Objective {
        case: &case,
        key: &spec.key,
        measured: &measured,
        out,
        observer,
        on_evaluation,
        evaluations: Mutex::new(Vec::new()),
        failure: Mutex::new(None),
    };
    // Brent's stop: |x − midpoint| ≤ 2 tol − (b − a)/2 with tol = eps |x|
    // + t; a zero relative part makes the tolerance absolute.
    let solver = BrentOpt::new(lo, hi).set_tolerance(0.0, 0.5 * spec.tolerance);
    let run = Executor::new(objective, solver)
        .configure(|s| s.max_iters(spec.max_evaluations))
        .run();
    let (objective, stopped, best) = match run {
        Ok(r) => {
            let stopped = r
                .state()
                .get_termination_reason()
                .map_or_else(|| "stopped".to_string(), |t| t.text().to_string());
            let best = r.state().get_best_param().copied();
            (
                r.problem.problem.expect("the problem comes back"),
                stopped,
                best,
            )
        }
        Err(e) => {
            return Err(RunError::Runtime(format!("fit {}: {e}", spec.key)));
        }
    };
    if let Some(err) = objective.failure.lock().expect("not poisoned").take() {
        return Err(err);
    }
    let evaluations = objective.evaluations.into_inner().expect("not poisoned");
    // The best evaluation made (Brent's best, which is one of them).
    let at = best.unwrap_or(Real::NAN);
    let fitted = evaluations
        .iter()
        .min_by(|a, b| {
            a.objective
                .total_cmp(&b.objective)
                .then((a.value - at).abs().total_cmp(&(b.value - at).abs()))
        })
        .cloned()
        .ok_or_else(|| RunError::Runtime(format!("fit {}: no evaluation", spec.key)))?;
    let uncertainty = uncertainty(&evaluations, &fitted);
    let outcome = FitOutcome {
        key: spec.key.clone(),
        value: fitted.value,
        uncertainty,
        objective: fitted.objective,
        residuals: measured
            .iter()
            .zip(&fitted.spreads_mm)
            .map(|(&(h_mm, measured_mm), &model_mm)| Residual {
                h_mm,
                measured_mm,
                model_mm,
                residual_mm: model_mm - measured_mm,
            })
            .collect(),
        evaluations,
        stopped,
    };
    write_fit(out, &outcome, &measured, &case, spec)?;
    Ok(outcome)
}

/// `fit.csv` (every evaluation: value, objective, the spread per
/// measured height), `fit.json` (the outcome) and the objective picture.
fn write_fit(
    out: &Path,
    outcome: &FitOutcome,
    measured: &[(Real, Real)],
    case: &Case,
    spec: &FitSpec,
) -> Result<(), RunError> {
    use std::fmt::Write as _;
    let mut csv = format!("{},objective_mm2", spec.key);
    for (h, _) in measured {
        let _ = write!(csv, ",spread_mm_h{h}");
    }
    csv.push('\n');
    for e in &outcome.evaluations {
        let _ = write!(csv, "{},{:.9e}", e.value, e.objective);
        for w in &e.spreads_mm {
            let _ = write!(csv, ",{w:.6}");
        }
        csv.push('\n');
    }
    let path = out.join("fit.csv");
    crate::io::write_atomic(&path, csv.as_bytes()).map_err(|e| RunError::write(&path, e))?;
    let path = out.join("fit.json");
    let text = serde_json::to_string_pretty(outcome).map_err(RunError::runtime)? + "\n";
    crate::io::write_atomic(&path, text.as_bytes()).map_err(|e| RunError::write(&path, e))?;
    let plot = crate::plot::objective::ObjectivePlot {
        key: spec.key.clone(),
        points: outcome
            .evaluations
            .iter()
            .map(|e| (e.value, e.objective))
            .collect(),
        best: (outcome.value, outcome.objective),
        range: spec.range,
    };
    crate::io::outputs::objective_outputs(out, &plot, case.output.formats())
        .map_err(|e| RunError::Runtime(e.to_string()))?;
    Ok(())
}

/// The fitted value's standard uncertainty from the scatter of the
/// ensemble means: with g_h = ∂w_h/∂v and the means' standard errors σ_h
/// at the fit, a least-squares fit moves by δv = −Σ g_h ε_h / Σ g_h², so
/// σ_v² = Σ g_h² σ_h² / (Σ g_h²)². g_h is the least-squares slope of w_h
/// over every evaluation: a path-dependent pile's spreads jump from one
/// value to the next by as much as their scatter, so the slope between
/// the two nearest evaluations would be mostly noise (measured: 10× too
/// steep on a 60-particle cohesive tow).
fn uncertainty(evaluations: &[Evaluation], fitted: &Evaluation) -> Option<Real> {
    if fitted.standard_errors_mm.iter().all(|&s| s == 0.0) || evaluations.len() < 2 {
        return None;
    }
    let n = evaluations.len() as Real;
    let mean_v = evaluations.iter().map(|e| e.value).sum::<Real>() / n;
    let var_v: Real = evaluations.iter().map(|e| (e.value - mean_v).powi(2)).sum();
    if var_v.is_nan() || var_v <= 0.0 {
        return None;
    }
    let g: Vec<Real> = (0..fitted.spreads_mm.len())
        .map(|h| {
            let mean_w = evaluations.iter().map(|e| e.spreads_mm[h]).sum::<Real>() / n;
            evaluations
                .iter()
                .map(|e| (e.value - mean_v) * (e.spreads_mm[h] - mean_w))
                .sum::<Real>()
                / var_v
        })
        .collect();
    let g2: Real = g.iter().map(|g| g * g).sum();
    if g2.is_nan() || g2 <= 0.0 {
        return None;
    }
    let var: Real = g
        .iter()
        .zip(&fitted.standard_errors_mm)
        .map(|(g, s)| g * g * s * s)
        .sum::<Real>()
        / (g2 * g2);
    Some(var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn evaluation(value: Real, spreads: &[Real], errors: &[Real]) -> Evaluation {
        Evaluation {
            value,
            objective: 0.0,
            spreads_mm: spreads.to_vec(),
            standard_errors_mm: errors.to_vec(),
            dir: PathBuf::new(),
        }
    }

    /// One height, w = 2 − 0.1 v, a mean known to ± 0.01 mm: the value is
    /// known to ± 0.01/0.1 = 0.1; two heights of equal slope and error to
    /// 0.1/√2; a jump at one evaluation moves the slope by its share only.
    #[test]
    fn the_uncertainty_follows_the_scatter_through_the_slope() {
        let e = [
            evaluation(1.0, &[1.9], &[0.01]),
            evaluation(2.0, &[1.8], &[0.01]),
            evaluation(3.0, &[1.7], &[0.01]),
        ];
        let u = uncertainty(&e, &e[1]).unwrap();
        assert!((u - 0.1).abs() < 1e-9, "{u}");
        let e2 = [
            evaluation(1.0, &[1.9, 2.9], &[0.01, 0.01]),
            evaluation(2.0, &[1.8, 2.8], &[0.01, 0.01]),
            evaluation(3.0, &[1.7, 2.7], &[0.01, 0.01]),
        ];
        let u2 = uncertainty(&e2, &e2[1]).unwrap();
        assert!((u2 - 0.1 / 2f64.sqrt()).abs() < 1e-9, "{u2}");
        let jumpy = [
            evaluation(1.0, &[1.9], &[0.01]),
            evaluation(2.0, &[1.8], &[0.01]),
            evaluation(2.1, &[1.6], &[0.01]),
            evaluation(3.0, &[1.7], &[0.01]),
        ];
        let u3 = uncertainty(&jumpy, &jumpy[1]).unwrap();
        assert!(u3 > 0.05 && u3 < 0.2, "{u3}");
        // A single run has no scatter to go by.
        let single = [
            evaluation(1.0, &[1.9], &[0.0]),
            evaluation(2.0, &[1.8], &[0.0]),
        ];
        assert_eq!(uncertainty(&single, &single[0]), None);
    }

    #[test]
    fn measured_heights_are_sorted_and_averaged() {
        let m = |h: Real, w: Real| Measurement {
            h_mm: h,
            spread_mm: w,
            sd_mm: None,
            label: None,
        };
        let got = measured_heights(&[m(10.0, 1.8), m(5.0, 1.5), m(10.0, 2.0)]);
        assert_eq!(got, [(5.0, 1.5), (10.0, 1.9)]);
    }
}
