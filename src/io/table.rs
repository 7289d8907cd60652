//! Numeric tables read back from the run's CSV files, for pictures, VTK and
//! the report. A particle table keeps every column of `particles.csv` by
//! name, so a per-particle field added there later (pressure, volume
//! fraction …) is at once a scalar that can colour the cross-section and an
//! array in the VTK file.

use std::path::Path;

/// Why a table cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The table cannot be read.
    #[error("cannot read {origin}: {message}")]
    Read {
        /// Where the table came from.
        origin: String,
        /// Why.
        message: String,
    },
    /// A required column is missing.
    #[error("{origin}: missing column `{column}`")]
    MissingColumn {
        /// Where the table came from.
        origin: String,
        /// The column missing.
        column: String,
    },
    /// A cell is not a number.
    #[error("{origin}, row {row}: `{column}` = {value:?} is not a number")]
    BadValue {
        /// Where the table came from.
        origin: String,
        /// Data row, from 1.
        row: usize,
        /// Column name.
        column: String,
        /// The cell's text.
        value: String,
    },
}

/// A CSV of numbers: named columns of equal length (empty cells are NaN).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NumTable {
    /// Column names, in file order.
    pub names: Vec<String>,
    /// Columns, one per name, of equal length.
    pub columns: Vec<Vec<f64>>,
}

impl NumTable {
    /// Parse CSV text with a header row; every cell must be a number or empty.
    pub fn parse(text: &str, origin: &str) -> Result<Self, TableError> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(text.as_bytes());
        let read_err = |e: csv::Error| TableError::Read {
            origin: origin.into(),
            message: e.to_string(),
        };
        let names: Vec<String> = rdr
            .headers()
            .map_err(read_err)?
            .iter()
            .map(String::from)
            .collect();
        let mut columns = vec![Vec::new(); names.len()];
        for (row, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(read_err)?;
            for (k, col) in columns.iter_mut().enumerate() {
                let cell = rec.get(k).unwrap_or("");
                let v = if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse::<f64>().map_err(|_| TableError::BadValue {
                        origin: origin.into(),
                        row: row + 1,
                        column: names[k].clone(),
                        value: cell.into(),
                    })?
                };
                col.push(v);
            }
        }
        Ok(Self { names, columns })
    }

    /// Read and parse a CSV file.
    pub fn read(path: &Path) -> Result<Self, TableError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| TableError::Read {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &origin)
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// The column named `name`, if any.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.columns[k].as_slice())
    }

    /// A column that must be there.
    pub fn require(&self, name: &str, origin: &str) -> Result<&[f64], TableError> {
        self.get(name).ok_or_else(|| TableError::MissingColumn {
            origin: origin.into(),
            column: name.into(),
        })
    }
}

/// The columns of a particle table that are positions, not scalars.
pub const POSITION_COLUMNS: [&str; 2] = ["x_mm", "y_mm"];

/// Resolve a scalar name against a table's columns: the exact column name
/// (`tension_n`), or the name without its unit suffix (`tension`).
pub fn resolve_scalar<'a>(names: &'a [String], wanted: &str) -> Option<&'a str> {
    let candidates = || {
        names
            .iter()
            .filter(|n| !POSITION_COLUMNS.contains(&n.as_str()))
    };
    if let Some(n) = candidates().find(|n| *n == wanted) {
        return Some(n);
    }
    candidates()
        .find(|n| {
            let q = crate::plot::colour::ScalarDisplay::of(n);
            q.quantity.replace(' ', "_") == wanted && !q.unit.is_empty()
        })
        .map(String::as_str)
}

/// The scalar names a particle table offers (for messages).
pub fn scalar_names(names: &[String]) -> Vec<String> {
    names
        .iter()
        .filter(|n| !POSITION_COLUMNS.contains(&n.as_str()))
        .map(|n| {
            let q = crate::plot::colour::ScalarDisplay::of(n);
            if q.unit.is_empty() {
                n.clone()
            } else {
                q.quantity.replace(' ', "_")
            }
        })
        .collect()
}

/// One row of `history.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryRow {
    /// Iteration.
    pub iteration: f64,
    /// Spread, mm.
    pub spread_mm: f64,
    /// NaN under FIRE.
    pub energy_ratio: f64,
    /// Largest residual force over the reference load.
    pub residual: f64,
}

/// The rows of a `history.csv` table.
pub fn history_rows(t: &NumTable, origin: &str) -> Result<Vec<HistoryRow>, TableError> {
    let it = t.require("iteration", origin)?;
    let w = t.require("spread_mm", origin)?;
    let e = t.require("energy_ratio", origin)?;
    let r = t.require("residual", origin)?;
    Ok((0..t.rows())
        .map(|k| HistoryRow {
            iteration: it[k],
            spread_mm: w[k],
            energy_ratio: e[k],
            residual: r[k],
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_numbers_nan_and_comments() {
        let t = NumTable::parse("# note\na,b\n1,2.5\n3,\n", "t").unwrap();
        assert_eq!(t.names, vec!["a", "b"]);
        assert_eq!(t.rows(), 2);
        assert_eq!(t.get("a").unwrap(), &[1.0, 3.0]);
        assert!(t.get("b").unwrap()[1].is_nan());
        let e = NumTable::parse("a\nx\n", "f.csv").unwrap_err().to_string();
        assert!(e.contains("f.csv") && e.contains("\"x\""), "{e}");
        assert!(t.require("c", "t").unwrap_err().to_string().contains("`c`"));
    }

    #[test]
    fn scalars_resolve_with_or_without_unit() {
        let names: Vec<String> = ["x_mm", "y_mm", "radius_um", "tension_n", "contacts"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(resolve_scalar(&names, "tension"), Some("tension_n"));
        assert_eq!(resolve_scalar(&names, "tension_n"), Some("tension_n"));
        assert_eq!(resolve_scalar(&names, "contacts"), Some("contacts"));
        assert_eq!(resolve_scalar(&names, "radius"), Some("radius_um"));
        assert_eq!(resolve_scalar(&names, "x"), None);
        assert_eq!(resolve_scalar(&names, "pressure"), None);
        assert_eq!(scalar_names(&names), vec!["radius", "tension", "contacts"]);
    }
}
