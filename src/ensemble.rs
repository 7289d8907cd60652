//! Ensembles (docs/model.md §6.9): a case run with several seeds, and per
//! height the mean, standard deviation, minimum and maximum of its
//! spreads over the members — the scatter a single run hides. Physics
//! only: the runner writes the files (`ensemble.csv`, `summary.json`).

use crate::math::Real;
use crate::simulation::HeightResult;

/// Mean, sample standard deviation, minimum and maximum of a set of numbers.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Statistic {
    /// Mean.
    pub mean: Real,
    /// Sample standard deviation (n − 1 in the denominator; 0 for one value).
    pub sd: Real,
    /// Smallest value.
    pub min: Real,
    /// Largest value.
    pub max: Real,
}

impl Statistic {
    /// The statistic of `values` (not empty).
    pub fn of(values: &[Real]) -> Self {
        assert!(!values.is_empty(), "a statistic of no values");
        let n = values.len() as Real;
        let mean = values.iter().sum::<Real>() / n;
        let sd = if values.len() > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<Real>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Self {
            mean,
            sd,
            min: values.iter().cloned().fold(Real::INFINITY, Real::min),
            max: values.iter().cloned().fold(Real::NEG_INFINITY, Real::max),
        }
    }
}

/// One height of an ensemble, over the members that finished it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeightStatistics {
    /// Height h, mm.
    pub h_mm: Real,
    /// Members that finished the height.
    pub members: usize,
    /// Members whose relaxer met its tolerance.
    pub converged: usize,
    /// Spread w, mm.
    pub spread_mm: Statistic,
    /// Narrowest window holding 95 % of the disks, mm.
    pub spread95_mm: Statistic,
    /// Thickness t, mm.
    pub thickness_mm: Statistic,
    /// Wilson's spread at this height (the same for every member), mm.
    pub wilson_mm: Real,
}

/// The statistics per height of the members' results (each member's
/// heights in the case's order; a member that stopped early counts for
/// the heights it finished).
pub fn statistics(members: &[&[HeightResult]]) -> Vec<HeightStatistics> {
    let heights = members.iter().map(|m| m.len()).max().unwrap_or(0);
    (0..heights)
        .map(|k| {
            let at: Vec<&HeightResult> = members.iter().filter_map(|m| m.get(k)).collect();
            let of = |f: fn(&HeightResult) -> Real| {
                Statistic::of(&at.iter().map(|r| f(r)).collect::<Vec<_>>())
            };
            HeightStatistics {
                h_mm: at[0].h_mm,
                members: at.len(),
                converged: at.iter().filter(|r| r.converged).count(),
                spread_mm: of(|r| r.spread_mm),
                spread95_mm: of(|r| r.spread95_mm),
                thickness_mm: of(|r| r.thickness_mm),
                wilson_mm: at[0].wilson_mm,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_statistic_of_known_numbers() {
        let s = Statistic::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.mean, 5.0);
        // Σ(v − 5)² = 32, over n − 1 = 7.
        assert!((s.sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-15);
        assert_eq!((s.min, s.max), (2.0, 9.0));
        let one = Statistic::of(&[1.5]);
        assert_eq!((one.mean, one.sd, one.min, one.max), (1.5, 0.0, 1.5, 1.5));
    }
}
