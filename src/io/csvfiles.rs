//! CSV outputs and the positions reader.

use std::fmt::Write as _;
use std::path::Path;

use crate::ensemble::HeightStatistics;
use crate::math::Real;
use crate::simulation::{HeightResult, InitialState, ParticleRecord};
use crate::solver::HistoryPoint;

/// `particles.csv`: one row per filament (particle), in filament order.
pub fn particles_csv(records: &[ParticleRecord]) -> String {
    let mut s = String::from("x_mm,y_mm,radius_um,fx_n,fy_n,tension_n,contacts\n");
    for r in records {
        let _ = writeln!(
            s,
            "{:.9e},{:.9e},{:.6},{:.6e},{:.6e},{:.6e},{}",
            r.x * 1e3,
            r.y * 1e3,
            r.radius * 1e6,
            r.fx,
            r.fy,
            r.tension,
            r.contacts
        );
    }
    s
}

/// `spread.csv`: one row per height.
pub fn spread_csv(results: &[HeightResult]) -> String {
    let mut s = String::from(
        "h_mm,beta_deg,spread_mm,spread95_mm,spread99_mm,thickness_mm,layers,wilson_mm,contacts,iterations,converged,max_residual,max_overlap,seconds\n",
    );
    for r in results {
        let _ = writeln!(
            s,
            "{},{:.4},{:.6},{:.6},{:.6},{:.6},{:.3},{:.6},{},{},{},{:.3e},{:.3e},{:.3}",
            r.h_mm,
            r.beta_deg,
            r.spread_mm,
            r.spread95_mm,
            r.spread99_mm,
            r.thickness_mm,
            r.layers,
            r.wilson_mm,
            r.contacts,
            r.iterations,
            r.converged,
            r.max_residual,
            r.max_overlap,
            r.seconds
        );
    }
    s
}

/// A swept value as one CSV field: quoted (inner quotes doubled) where it
/// holds a comma or a quote, as a line of bars does.
fn field(value: &str) -> std::borrow::Cow<'_, str> {
    if value.contains([',', '"', '\n']) {
        format!("\"{}\"", value.replace('"', "\"\"")).into()
    } else {
        value.into()
    }
}

/// `sweep.csv`: one row per (swept value, height).
pub fn sweep_csv(key: &str, rows: &[(String, Vec<HeightResult>)]) -> String {
    let mut s = format!(
        "{key},h_mm,spread_mm,spread95_mm,thickness_mm,wilson_mm,contacts,iterations,converged,max_residual,seconds\n"
    );
    for (value, results) in rows {
        let value = field(value);
        for r in results {
            let _ = writeln!(
                s,
                "{value},{},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.3e},{:.3}",
                r.h_mm,
                r.spread_mm,
                r.spread95_mm,
                r.thickness_mm,
                r.wilson_mm,
                r.contacts,
                r.iterations,
                r.converged,
                r.max_residual,
                r.seconds
            );
        }
    }
    s
}

/// `ensemble.csv`: one row per height (with `key,value` columns first for
/// the ensembles of a sweep, one block per value).
pub fn ensemble_csv(key: Option<&str>, rows: &[(String, Vec<HeightStatistics>)]) -> String {
    let mut s = String::new();
    if let Some(k) = key {
        let _ = write!(s, "{k},");
    }
    s.push_str(
        "h_mm,members,converged,spread_mean_mm,spread_sd_mm,spread_min_mm,spread_max_mm,\
         spread95_mean_mm,spread95_sd_mm,thickness_mean_mm,thickness_sd_mm,wilson_mm\n",
    );
    for (value, heights) in rows {
        for h in heights {
            if key.is_some() {
                let _ = write!(s, "{},", field(value));
            }
            let _ = writeln!(
                s,
                "{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
                h.h_mm,
                h.members,
                h.converged,
                h.spread_mm.mean,
                h.spread_mm.sd,
                h.spread_mm.min,
                h.spread_mm.max,
                h.spread95_mm.mean,
                h.spread95_mm.sd,
                h.thickness_mm.mean,
                h.thickness_mm.sd,
                h.wilson_mm
            );
        }
    }
    s
}

/// `history.csv`: the relaxation's history at one height (thesis fig. 4.7).
pub fn history_csv(history: &[HistoryPoint]) -> String {
    let mut s = String::from("iteration,spread_mm,energy_ratio,residual\n");
    for h in history {
        // The energy ratio is undefined for FIRE: an empty cell, never "NaN".
        let ratio = if h.energy_ratio.is_finite() {
            format!("{:.4e}", h.energy_ratio)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "{},{:.6},{},{:.4e}",
            h.iteration,
            h.spread * 1e3,
            ratio,
            h.residual
        );
    }
    s
}

/// Why a positions file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum PositionsError {
    /// The file cannot be read.
    #[error("cannot read positions file {path}: {message}")]
    Read {
        /// The file as given.
        path: String,
        /// Why.
        message: String,
    },
    /// A required column is missing.
    #[error("positions file {path}: missing column `{column}` (needs x_mm, y_mm, radius_um)")]
    MissingColumn {
        /// The file as given.
        path: String,
        /// The column missing.
        column: String,
    },
    /// A cell is not a positive finite number.
    #[error(
        "positions file {path}, row {row}: `{column}` = {value:?} is not a positive finite number"
    )]
    BadValue {
        /// The file as given.
        path: String,
        /// Data row, from 1.
        row: usize,
        /// Column name.
        column: String,
        /// The cell's text.
        value: String,
    },
    /// The file has no data rows.
    #[error("positions file {path} has no rows")]
    Empty {
        /// The file as given.
        path: String,
    },
}

/// Read `x_mm, y_mm, radius_um` (other columns ignored) in SI units.
pub fn read_positions(path: &Path) -> Result<InitialState, PositionsError> {
    let p = path.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| PositionsError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?;
    let headers = rdr
        .headers()
        .map_err(|e| PositionsError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?
        .clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| PositionsError::MissingColumn {
                path: p.clone(),
                column: name.into(),
            })
    };
    let (ix, iy, ir) = (col("x_mm")?, col("y_mm")?, col("radius_um")?);
    let (mut x, mut y, mut r) = (Vec::new(), Vec::new(), Vec::new());
    for (row, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| PositionsError::Read {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let get = |i: usize, name: &str, positive: bool| -> Result<Real, PositionsError> {
            let s = rec.get(i).unwrap_or("");
            match s.parse::<Real>() {
                Ok(v) if v.is_finite() && (!positive || v > 0.0) => Ok(v),
                _ => Err(PositionsError::BadValue {
                    path: p.clone(),
                    row: row + 1,
                    column: name.into(),
                    value: s.into(),
                }),
            }
        };
        x.push(get(ix, "x_mm", false)? * 1e-3);
        y.push(get(iy, "y_mm", false)? * 1e-3);
        r.push(get(ir, "radius_um", true)? * 1e-6);
    }
    if x.is_empty() {
        return Err(PositionsError::Empty { path: p });
    }
    Ok((x, y, r))
}

/// `towspread forces` output: one row per input row, every number the
/// shortest decimal that reads back exactly (for comparisons with other codes).
pub fn forces_csv(b: &crate::force::ForceBreakdown) -> String {
    let mut s = String::from(
        "fx_contact_n,fy_contact_n,fx_wall_n,fy_wall_n,fx_tension_n,fy_tension_n,fx_total_n,fy_total_n\n",
    );
    for i in 0..b.contact_x.len() {
        let (tx, ty) = b.total(i);
        let _ = writeln!(
            s,
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            b.contact_x[i],
            b.contact_y[i],
            b.wall_x[i],
            b.wall_y[i],
            b.tension_x[i],
            b.tension_y[i],
            tx,
            ty
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A swept line of bars holds commas and quotes: its field reads back
    /// whole with a CSV reader, while a plain number stays bare.
    #[test]
    fn a_swept_value_with_commas_is_one_quoted_field() {
        let value = r#"[{ z_mm = -20, side = "above" }, { z_mm = 20 }]"#;
        let text = sweep_csv("bars", &[(value.to_string(), Vec::new())]);
        assert!(text.starts_with("bars,h_mm,"));
        let line = format!("{},10\n", field(value));
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line.as_bytes());
        let row = reader.records().next().unwrap().unwrap();
        assert_eq!((&row[0], &row[1]), (value, "10"));
        assert_eq!(field("30.4"), "30.4");
    }
}
