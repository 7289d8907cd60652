//! Colour map and the display of a named per-particle scalar (its quantity,
//! unit and a readable SI prefix), so any column of a particle table can
//! colour a picture.

use plotters::style::RGBColor;

/// Viridis (perceptually uniform, readable in grey and by colour-blind
/// readers), sampled at nine points and interpolated linearly.
const VIRIDIS: [(u8, u8, u8); 9] = [
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
];

/// The colour of `t` ∈ [0, 1] (clamped; NaN maps to grey).
pub fn viridis(t: f64) -> RGBColor {
    if t.is_nan() {
        return RGBColor(160, 160, 160);
    }
    let t = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let k = (t.floor() as usize).min(VIRIDIS.len() - 2);
    let f = t - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    let mix = |x: u8, y: u8| (x as f64 + f * (y as f64 - x as f64)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// How a scalar column is shown: `tension_n` → "tension", unit "N".
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarDisplay {
    /// The column's name as stored.
    pub column: String,
    /// The quantity, for labels ("tension").
    pub quantity: String,
    /// The SI unit of the stored values ("N"; "" when dimensionless).
    pub unit: String,
}

/// Column-name suffixes and the units they stand for.
const UNIT_SUFFIXES: [(&str, &str); 11] = [
    ("_n", "N"),
    ("_pa", "Pa"),
    ("_mpa", "MPa"),
    ("_um2", "µm²"),
    ("_mm", "mm"),
    ("_um", "µm"),
    ("_m", "m"),
    ("_m_s", "m/s"),
    ("_deg", "°"),
    ("_n_per_m", "N/m"),
    ("_s", "s"),
];

impl ScalarDisplay {
    /// Quantity and unit from a column name (`pressure_pa`, `tension_n`,
    /// `contacts`, `volume_fraction`).
    pub fn of(column: &str) -> Self {
        // Longest matching suffix wins (`_n_per_m` before `_m`).
        let best = UNIT_SUFFIXES
            .iter()
            .filter(|(s, _)| column.len() > s.len() && column.ends_with(s))
            .max_by_key(|(s, _)| s.len());
        let (quantity, unit) = match best {
            Some((s, u)) => (&column[..column.len() - s.len()], *u),
            None => (column, ""),
        };
        Self {
            column: column.into(),
            quantity: quantity.replace('_', " "),
            unit: unit.into(),
        }
    }

    /// A factor and unit label that show values of magnitude `max_abs`
    /// with few digits (N → mN, Pa → MPa); other units unchanged.
    pub fn scaled(&self, max_abs: f64) -> (f64, String) {
        if !matches!(self.unit.as_str(), "N" | "Pa" | "N/m") || max_abs.is_nan() || max_abs <= 0.0 {
            return (1.0, self.unit.clone());
        }
        let prefixes = [
            (1e9, "G"),
            (1e6, "M"),
            (1e3, "k"),
            (1.0, ""),
            (1e-3, "m"),
            (1e-6, "µ"),
            (1e-9, "n"),
        ];
        for (f, p) in prefixes {
            if max_abs >= f {
                return (1.0 / f, format!("{p}{}", self.unit));
            }
        }
        (1e9, format!("n{}", self.unit))
    }

    /// "tension (mN)" for a factor/unit pair from [`Self::scaled`].
    pub fn label(&self, unit: &str) -> String {
        if unit.is_empty() {
            self.quantity.clone()
        } else {
            format!("{} ({unit})", self.quantity)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_middle() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 144, 141));
        assert_eq!(viridis(-3.0), viridis(0.0));
        assert_eq!(viridis(f64::NAN), RGBColor(160, 160, 160));
    }

    #[test]
    fn names_give_quantity_and_unit() {
        let t = ScalarDisplay::of("tension_n");
        assert_eq!((t.quantity.as_str(), t.unit.as_str()), ("tension", "N"));
        assert_eq!(t.scaled(3.9e-3), (1e3, "mN".to_string()));
        assert_eq!(t.label("mN"), "tension (mN)");
        let p = ScalarDisplay::of("pressure_pa");
        assert_eq!(p.scaled(2.5e6), (1e-6, "MPa".to_string()));
        let c = ScalarDisplay::of("contacts");
        assert_eq!((c.quantity.as_str(), c.unit.as_str()), ("contacts", ""));
        assert_eq!(c.label(""), "contacts");
        assert_eq!(
            ScalarDisplay::of("volume_fraction").quantity,
            "volume fraction"
        );
        assert_eq!(ScalarDisplay::of("radius_um").unit, "µm");
    }
}
