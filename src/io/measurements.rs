//! Measured spreads (`--measurements FILE.csv`) and their comparison with a
//! run: the deviation table (model − measured, in mm and %) and the mean
//! absolute percentage error.
//!
//! File format (CSV, `#` starts a comment line): a header row with the
//! columns `h_mm` (height h, mm), `spread_mm` (mean measured width, mm),
//! `sd_mm` (its standard deviation, mm; the cell may be empty when unknown)
//! and optionally `label` (free text). Other columns are ignored.
//!
//! Matching: a measured height equal to a model height (to 1e-9 relative)
//! is compared with that height's spread; one between two model heights is
//! compared with the linear interpolation of the two neighbours' spreads
//! (and marked "interpolated"); one outside the model's heights is listed
//! but not compared.

use std::path::Path;

use serde::Serialize;

/// One measured point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Measurement {
    /// Height h, mm.
    pub h_mm: f64,
    /// Measured spread, mm.
    pub spread_mm: f64,
    /// Standard deviation, mm (None: unknown).
    pub sd_mm: Option<f64>,
    /// Optional label of the point.
    pub label: Option<String>,
}

/// Why a measurements file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MeasurementsError {
    /// The file cannot be read.
    #[error("cannot read measurements file {path}: {message}")]
    Read {
        /// The file as given.
        path: String,
        /// Why.
        message: String,
    },
    /// A required column is missing.
    #[error(
        "measurements file {path}: missing column `{column}` (needs h_mm, spread_mm, sd_mm; label optional)"
    )]
    MissingColumn {
        /// The file as given.
        path: String,
        /// The column missing.
        column: String,
    },
    /// A cell does not hold an allowed value.
    #[error("measurements file {path}, row {row}: `{column}` = {value:?}: {allowed}")]
    BadValue {
        /// The file as given.
        path: String,
        /// Data row, from 1.
        row: usize,
        /// Column name.
        column: String,
        /// The cell's text.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The file has no data rows.
    #[error("measurements file {path} has no rows")]
    Empty {
        /// The file as given.
        path: String,
    },
}

/// Parse measurements from CSV text (`origin` names it in messages).
pub fn parse(text: &str, origin: &str) -> Result<Vec<Measurement>, MeasurementsError> {
    let read = |e: csv::Error| MeasurementsError::Read {
        path: origin.into(),
        message: e.to_string(),
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .flexible(true)
        .from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(read)?.clone();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let need = |name: &str| {
        col(name).ok_or_else(|| MeasurementsError::MissingColumn {
            path: origin.into(),
            column: name.into(),
        })
    };
    let (ih, iw, isd) = (need("h_mm")?, need("spread_mm")?, need("sd_mm")?);
    let il = col("label");
    let mut out = Vec::new();
    for (row, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(read)?;
        let bad = |column: &str, value: &str, allowed: &str| MeasurementsError::BadValue {
            path: origin.into(),
            row: row + 1,
            column: column.into(),
            value: value.into(),
            allowed: allowed.into(),
        };
        let positive = |i: usize, name: &str| -> Result<f64, MeasurementsError> {
            let s = rec.get(i).unwrap_or("");
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
                _ => Err(bad(name, s, "a positive number of mm")),
            }
        };
        let h_mm = positive(ih, "h_mm")?;
        let spread_mm = positive(iw, "spread_mm")?;
        let sd = rec.get(isd).unwrap_or("");
        let sd_mm = if sd.is_empty() {
            None
        } else {
            match sd.parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => Some(v),
                _ => {
                    return Err(bad(
                        "sd_mm",
                        sd,
                        "a number of mm ≥ 0, or empty when unknown",
                    ));
                }
            }
        };
        let label = il
            .and_then(|i| rec.get(i))
            .filter(|s| !s.is_empty())
            .map(String::from);
        out.push(Measurement {
            h_mm,
            spread_mm,
            sd_mm,
            label,
        });
    }
    if out.is_empty() {
        return Err(MeasurementsError::Empty {
            path: origin.into(),
        });
    }
    Ok(out)
}

/// Read a measurements file.
pub fn read(path: &Path) -> Result<Vec<Measurement>, MeasurementsError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MeasurementsError::Read {
        path: origin.clone(),
        message: e.to_string(),
    })?;
    parse(&text, &origin)
}

/// How a measured height was matched to the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Matched {
    /// A model height equals the measured height.
    Exact,
    /// Linear interpolation between the two neighbouring model heights.
    Interpolated,
    /// Outside the model's heights: not compared.
    OutsideModelHeights,
}

/// One row of the deviation table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Deviation {
    /// Height h, mm.
    pub h_mm: f64,
    /// Measured spread, mm.
    pub measured_mm: f64,
    /// Standard deviation of the measurement, mm (None: unknown).
    pub sd_mm: Option<f64>,
    /// The measurement's label.
    pub label: Option<String>,
    /// How the model's spread at h was found.
    pub matched: Matched,
    /// The model's spread at h (None when not compared).
    pub model_mm: Option<f64>,
    /// model − measured, mm.
    pub deviation_mm: Option<f64>,
    /// (model − measured) / measured × 100.
    pub deviation_percent: Option<f64>,
    /// |model − measured| ≤ sd (None when sd is unknown or not compared).
    pub within_sd: Option<bool>,
    /// An ensemble's standard deviation over its seeds at h, mm (matched
    /// as the spread is; absent for a single run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_sd_mm: Option<f64>,
    /// (model − measured) / the ensemble's sd: how many seed standard
    /// deviations the measurement lies from the ensemble mean (absent for
    /// a single run, or an sd under 0.01 % of the mean: members in one
    /// state).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deviation_in_model_sd: Option<f64>,
}

/// The comparison of a run with measurements.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Where the measurements came from (the file as given).
    pub source: String,
    /// Which spread of the model is compared.
    pub model_quantity: &'static str,
    /// One row per measurement, in file order.
    pub rows: Vec<Deviation>,
    /// Mean of |deviation_percent| over the compared rows (None: none compared).
    pub mean_absolute_percent_error: Option<f64>,
    /// Rows compared with the model.
    pub compared: usize,
    /// How measured heights are matched to the model's, in words.
    pub matching: &'static str,
}

/// Compare measurements with model spreads `(h_mm, spread_mm)` (any order).
pub fn compare(model: &[(f64, f64)], measured: &[Measurement], source: &str) -> Comparison {
    let rows: Vec<(f64, f64, Option<f64>)> = model.iter().map(|&(h, w)| (h, w, None)).collect();
    compare_rows(
        &rows,
        measured,
        source,
        "spread_mm (w = max(x + a) − min(x − a))",
    )
}

/// Compare measurements with an ensemble's mean spreads and their seed
/// standard deviations `(h_mm, mean_mm, sd_mm)` (any order): each row also
/// gives the ensemble's sd at h and the deviation in units of it.
pub fn compare_ensemble(
    model: &[(f64, f64, f64)],
    measured: &[Measurement],
    source: &str,
) -> Comparison {
    let rows: Vec<(f64, f64, Option<f64>)> =
        model.iter().map(|&(h, w, sd)| (h, w, Some(sd))).collect();
    compare_rows(
        &rows,
        measured,
        source,
        "the ensemble's mean spread_mm (w = max(x + a) − min(x − a)) over its seeds",
    )
}

fn compare_rows(
    model: &[(f64, f64, Option<f64>)],
    measured: &[Measurement],
    source: &str,
    model_quantity: &'static str,
) -> Comparison {
    let mut m: Vec<(f64, f64, Option<f64>)> = model
        .iter()
        .copied()
        .filter(|(h, w, _)| h.is_finite() && w.is_finite())
        .collect();
    m.sort_by(|a, b| a.0.total_cmp(&b.0));
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
    let rows: Vec<Deviation> = measured
        .iter()
        .map(|x| {
            let (matched, model_mm, model_sd_mm) =
                if let Some(&(_, w, sd)) = m.iter().find(|(h, _, _)| same(*h, x.h_mm)) {
                    (Matched::Exact, Some(w), sd)
                } else if let Some(k) = m
                    .windows(2)
                    .position(|p| p[0].0 < x.h_mm && x.h_mm < p[1].0)
                {
                    let ((h0, w0, s0), (h1, w1, s1)) = (m[k], m[k + 1]);
                    let t = (x.h_mm - h0) / (h1 - h0);
                    (
                        Matched::Interpolated,
                        Some(w0 + (w1 - w0) * t),
                        s0.zip(s1).map(|(s0, s1)| s0 + (s1 - s0) * t),
                    )
                } else {
                    (Matched::OutsideModelHeights, None, None)
                };
            let deviation_mm = model_mm.map(|w| w - x.spread_mm);
            Deviation {
                h_mm: x.h_mm,
                measured_mm: x.spread_mm,
                sd_mm: x.sd_mm,
                label: x.label.clone(),
                matched,
                model_mm,
                deviation_mm,
                deviation_percent: deviation_mm.map(|d| 100.0 * d / x.spread_mm),
                within_sd: match (deviation_mm, x.sd_mm) {
                    (Some(d), Some(sd)) => Some(d.abs() <= sd),
                    _ => None,
                },
                model_sd_mm,
                // Members in one state (an sd under 0.01 % of the mean,
                // round-off) give no ratio.
                deviation_in_model_sd: match (deviation_mm, model_sd_mm, model_mm) {
                    (Some(d), Some(sd), Some(w)) if sd > 1e-4 * w.abs() => Some(d / sd),
                    _ => None,
                },
            }
        })
        .collect();
    let compared: Vec<f64> = rows.iter().filter_map(|r| r.deviation_percent).collect();
    Comparison {
        source: source.into(),
        model_quantity,
        mean_absolute_percent_error: if compared.is_empty() {
            None
        } else {
            Some(compared.iter().map(|d| d.abs()).sum::<f64>() / compared.len() as f64)
        },
        compared: compared.len(),
        rows,
        matching: "exact model height, else linear interpolation between the neighbouring model heights; heights outside the model's range are not compared",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_format() {
        let text =
            "# a comment\nh_mm,spread_mm,sd_mm,label\n10,1.89,,untwisted\n 20 , 2.5 , 0.1 ,\n";
        let m = parse(text, "m.csv").unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].h_mm, 10.0);
        assert_eq!(m[0].sd_mm, None);
        assert_eq!(m[0].label.as_deref(), Some("untwisted"));
        assert_eq!(m[1].sd_mm, Some(0.1));
        assert_eq!(m[1].label, None);
        // Without the label column.
        assert_eq!(
            parse("h_mm,spread_mm,sd_mm\n5,1,0.1\n", "x").unwrap().len(),
            1
        );
    }

    #[test]
    fn bad_files_name_the_row_and_column() {
        let e = parse("h_mm,spread_mm\n10,1.89\n", "m.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.csv") && e.contains("sd_mm"), "{e}");
        let e = parse("h_mm,spread_mm,sd_mm\n10,-1,\n", "m.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("row 1") && e.contains("spread_mm") && e.contains("-1"),
            "{e}"
        );
        let e = parse("h_mm,spread_mm,sd_mm\n10,1,x\n", "m.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sd_mm") && e.contains("\"x\""), "{e}");
        assert!(
            parse("h_mm,spread_mm,sd_mm\n", "m.csv")
                .unwrap_err()
                .to_string()
                .contains("no rows")
        );
    }

    #[test]
    fn deviation_table_matches_a_hand_computed_example() {
        let model = [(10.0, 1.70), (5.0, 1.35), (20.0, 2.10)];
        let measured = parse(
            "h_mm,spread_mm,sd_mm,label\n10,1.89,0.05,a\n15,1.80,0.2,b\n40,3.0,,c\n",
            "m.csv",
        )
        .unwrap();
        let c = compare(&model, &measured, "m.csv");
        // h = 10: exact; 1.70 − 1.89 = −0.19 mm = −10.0529 %, outside ±0.05.
        let r = &c.rows[0];
        assert_eq!(r.matched, Matched::Exact);
        assert!((r.model_mm.unwrap() - 1.70).abs() < 1e-12);
        assert!((r.deviation_mm.unwrap() + 0.19).abs() < 1e-12);
        assert!((r.deviation_percent.unwrap() + 10.052910).abs() < 1e-5);
        assert_eq!(r.within_sd, Some(false));
        // h = 15: halfway between 1.70 and 2.10 → 1.90; +0.10 mm = +5.5556 %, within ±0.2.
        let r = &c.rows[1];
        assert_eq!(r.matched, Matched::Interpolated);
        assert!((r.model_mm.unwrap() - 1.90).abs() < 1e-12);
        assert!((r.deviation_percent.unwrap() - 5.555556).abs() < 1e-5);
        assert_eq!(r.within_sd, Some(true));
        // h = 40: outside 5..20, listed but not compared.
        let r = &c.rows[2];
        assert_eq!(r.matched, Matched::OutsideModelHeights);
        assert_eq!(
            (r.model_mm, r.deviation_percent, r.within_sd),
            (None, None, None)
        );
        // Mean absolute % error over the two compared rows.
        assert_eq!(c.compared, 2);
        assert!((c.mean_absolute_percent_error.unwrap() - 7.804233).abs() < 1e-5);
        let none = compare(&model, &measured[2..], "m.csv");
        assert_eq!(none.mean_absolute_percent_error, None);
    }

    #[test]
    fn an_ensemble_is_compared_by_its_mean_and_its_seed_scatter() {
        let model = [(10.0, 1.70, 0.02), (20.0, 2.10, 0.06), (5.0, 1.35, 1e-6)];
        let measured = parse(
            "h_mm,spread_mm,sd_mm,label\n10,1.89,0.05,a\n15,1.80,,b\n5,1.30,,c\n40,3.0,,d\n",
            "m.csv",
        )
        .unwrap();
        let c = compare_ensemble(&model, &measured, "m.csv");
        assert!(c.model_quantity.contains("mean"));
        // h = 10: −0.19 mm is 9.5 seed sds below.
        let r = &c.rows[0];
        assert_eq!(r.model_sd_mm, Some(0.02));
        assert!((r.deviation_in_model_sd.unwrap() + 9.5).abs() < 1e-9);
        assert_eq!(r.within_sd, Some(false));
        // h = 15: mean 1.90 and sd 0.04 interpolated; +0.10 mm is 2.5 sds.
        let r = &c.rows[1];
        assert!((r.model_sd_mm.unwrap() - 0.04).abs() < 1e-12);
        assert!((r.deviation_in_model_sd.unwrap() - 2.5).abs() < 1e-9);
        // A zero sd (or one of round-off, members in one state) gives no
        // ratio; outside the heights gives nothing.
        assert_eq!(c.rows[2].model_sd_mm, Some(1e-6));
        assert_eq!(c.rows[2].deviation_in_model_sd, None);
        assert_eq!(
            (c.rows[3].model_sd_mm, c.rows[3].deviation_in_model_sd),
            (None, None)
        );
        // The means compare as a single run's spreads do.
        let single = compare(&model.map(|(h, w, _)| (h, w)), &measured, "m.csv");
        for (e, s) in c.rows.iter().zip(&single.rows) {
            assert_eq!(
                (e.model_mm, e.deviation_percent),
                (s.model_mm, s.deviation_percent)
            );
            assert_eq!((s.model_sd_mm, s.deviation_in_model_sd), (None, None));
        }
        assert_eq!(
            c.mean_absolute_percent_error,
            single.mean_absolute_percent_error
        );
    }
}
