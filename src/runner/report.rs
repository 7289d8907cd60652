//! A finished run's report, afresh: its pictures redrawn from its files,
//! optionally compared with measurements, and `report.html`.

use std::path::{Path, PathBuf};

use crate::io::measurements::{self, Comparison};
use crate::io::outputs::{self, HeightInfo, RunInfo};
use crate::io::table::{self, NumTable};
use crate::io::{height_dir, report, write_atomic};

use super::RunError;

/// What [`rewrite_report`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Rewritten {
    /// `report.html`.
    pub report: PathBuf,
    /// The comparison with the measurements given (also written into
    /// `summary.json`).
    pub comparison: Option<Comparison>,
}

/// Redraw the pictures of the finished run in `dir` from its files,
/// compare with the measured spreads in `measurements` when given (updating
/// `summary.json`'s comparison), and write `dir/report.html`.
pub fn rewrite_report(dir: &Path, measurements: Option<&Path>) -> Result<Rewritten, RunError> {
    let sp = dir.join("summary.json");
    let text = std::fs::read_to_string(&sp)
        .map_err(|e| RunError::Input(format!("cannot read {}: {e}", sp.display())))?;
    let mut summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| RunError::Input(format!("{}: not a towspread summary: {e}", sp.display())))?;
    if summary.get("ensemble").is_some() {
        return rewrite_ensemble_report(dir, summary, measurements);
    }
    let measured = measurements
        .map(measurements::read)
        .transpose()
        .map_err(RunError::input)?;
    let mut run = RunInfo::from_summary(&summary)
        .map_err(|e| RunError::Input(format!("{}: {e}", sp.display())))?;
    run.vtk = false;
    let mut infos = Vec::new();
    for r in summary["results"].as_array().into_iter().flatten() {
        let h = HeightInfo::from_json(r).map_err(RunError::Input)?;
        let hd = dir.join(height_dir(h.h_mm));
        let table = match hd.join("particles.csv") {
            p if p.exists() => Some(NumTable::read(&p).map_err(RunError::input)?),
            _ => None,
        };
        let history = match hd.join("history.csv") {
            p if p.exists() => {
                let o = p.display().to_string();
                let t = NumTable::read(&p).map_err(RunError::input)?;
                Some(table::history_rows(&t, &o).map_err(RunError::input)?)
            }
            _ => None,
        };
        outputs::height_outputs(&hd, table.as_ref(), history.as_deref(), &run, &h)?;
        infos.push(h);
    }
    let mut comparison = None;
    let points = match (&measured, measurements) {
        (Some(m), Some(p)) => {
            let model: Vec<(f64, f64)> = infos.iter().map(|h| (h.h_mm, h.spread_mm)).collect();
            let c = measurements::compare(&model, m, &p.display().to_string());
            summary["measurements"] = serde_json::to_value(&c).expect("comparison serialises");
            comparison = Some(c);
            let mut text = serde_json::to_string_pretty(&summary).expect("summary serialises");
            text.push('\n');
            write_atomic(&sp, text.as_bytes()).map_err(|e| RunError::write(&sp, e))?;
            Some((m.clone(), outputs::source_name(p)))
        }
        _ => outputs::measurements_from_summary(&summary),
    };
    outputs::run_outputs(
        dir,
        &infos,
        &run,
        points.as_ref().map(|(m, s)| (m.as_slice(), s.as_str())),
    )?;
    let report = report::write_report(dir).map_err(RunError::Runtime)?;
    Ok(Rewritten { report, comparison })
}

/// [`rewrite_report`] of an ensemble's folder: its means compared with
/// `measurements` when given (with the seeds' sd; into `summary.json`),
/// its picture redrawn from its members' `summary.json`, `report.html`.
fn rewrite_ensemble_report(
    dir: &Path,
    mut summary: serde_json::Value,
    measurements: Option<&Path>,
) -> Result<Rewritten, RunError> {
    let sp = dir.join("summary.json");
    let bad = |e: String| RunError::Input(format!("{}: {e}", sp.display()));
    let heights: Vec<crate::ensemble::HeightStatistics> =
        serde_json::from_value(summary["heights"].clone())
            .map_err(|e| bad(format!("its heights cannot be read: {e}")))?;
    let mut comparison = None;
    let points = match measurements {
        Some(p) => {
            let m = super::Measured::read(p)?;
            let c = super::study::ensemble_comparison(&heights, &m);
            summary["measurements"] = serde_json::to_value(&c).expect("comparison serialises");
            comparison = Some(c);
            let mut text = serde_json::to_string_pretty(&summary).expect("summary serialises");
            text.push('\n');
            write_atomic(&sp, text.as_bytes()).map_err(|e| RunError::write(&sp, e))?;
            Some((m.points, outputs::source_name(p)))
        }
        None => outputs::measurements_from_summary(&summary),
    };
    // The members that finished, from their own summaries.
    let mut info = None;
    let mut member_points = Vec::new();
    let finished: Vec<String> = summary["ensemble"]["finished"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_str().map(str::to_owned))
        .collect();
    for seed in &finished {
        let msp = dir.join(format!("seed={seed}")).join("summary.json");
        let text = std::fs::read_to_string(&msp)
            .map_err(|e| RunError::Input(format!("cannot read {}: {e}", msp.display())))?;
        let member: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
            RunError::Input(format!("{}: not a towspread summary: {e}", msp.display()))
        })?;
        if info.is_none() {
            let run = RunInfo::from_summary(&member)
                .map_err(|e| RunError::Input(format!("{}: {e}", msp.display())))?;
            info = Some(outputs::EnsembleInfo::of_member(&run));
        }
        for r in member["results"].as_array().into_iter().flatten() {
            let h = HeightInfo::from_json(r).map_err(RunError::Input)?;
            member_points.push((h.h_mm, h.spread_mm));
        }
    }
    if let Some(info) = &info {
        outputs::ensemble_outputs(
            dir,
            info,
            &heights,
            finished.len(),
            &member_points,
            points.as_ref().map(|(m, s)| (m.as_slice(), s.as_str())),
        )?;
    }
    let report = report::write_report(dir).map_err(RunError::Runtime)?;
    Ok(Rewritten { report, comparison })
}
