//! What is measured on a configuration (docs/model.md §7): spread, robust
//! spreads, thickness, layers, contacts, overlaps, tensions, force balance.

use crate::force::pairs::{Pair, PairVisitor, visit_pairs};
use crate::force::{ForceBreakdown, ForceField};
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::particles::Particles;

/// Spread `w = max(x_i + a_i) − min(x_i − a_i)` (§4.2.5).
pub fn spread(p: &Particles) -> Real {
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    for i in 0..p.len() {
        lo = lo.min(p.x[i] - p.radius[i]);
        hi = hi.max(p.x[i] + p.radius[i]);
    }
    hi - lo
}

/// Width of the narrowest lateral window holding the disks of a fraction
/// `fraction` of the particles (robust against a few strays).
pub fn spread_holding(p: &Particles, fraction: Real) -> Real {
    let n = p.len();
    if n == 0 {
        return 0.0;
    }
    let mut lo: Vec<(Real, Real)> = (0..n).map(|i| (p.x[i], p.radius[i])).collect();
    lo.sort_by(|a, b| a.0.total_cmp(&b.0));
    let k = ((fraction * n as Real).ceil() as usize).clamp(1, n);
    let mut best = Real::INFINITY;
    for s in 0..=n - k {
        // Disk edges of the k consecutive centres; radii differ only a little.
        let left = lo[s..s + k]
            .iter()
            .map(|(x, a)| x - a)
            .fold(Real::INFINITY, Real::min);
        let right = lo[s..s + k]
            .iter()
            .map(|(x, a)| x + a)
            .fold(Real::NEG_INFINITY, Real::max);
        best = best.min(right - left);
        if k == n {
            break;
        }
    }
    best
}

/// Thickness of the tow on the bar: `max(y_i + a_i)` (the bar is y = 0).
pub fn thickness(p: &Particles) -> Real {
    (0..p.len())
        .map(|i| p.y[i] + p.radius[i])
        .fold(0.0, Real::max)
}

/// Mean particle radius ⟨a⟩, m.
pub fn mean_radius(p: &Particles) -> Real {
    p.radius.iter().sum::<Real>() / p.len() as Real
}

/// Equivalent number of hexagonal layers at the thickest point:
/// `1 + (thickness − 2ā)/(√3 ā)`.
pub fn layers(p: &Particles) -> Real {
    let a = mean_radius(p);
    1.0 + (thickness(p) - 2.0 * a) / (3f64.sqrt() * a)
}

/// Every overlap of the current state, particle by particle in storage
/// order: `visit(i, Some(j), δ)` for each listed pair with
/// δ = a_i + a_j − r > 0, then `visit(i, None, δ)` for the bar when
/// δ = a_i − y_i > 0.
pub fn for_each_overlap(
    p: &Particles,
    list: &VerletList,
    mut visit: impl FnMut(usize, Option<usize>, Real),
) {
    struct Overlaps<'a, V> {
        y: &'a [Real],
        radius: &'a [Real],
        visit: V,
    }
    impl<V: FnMut(usize, Option<usize>, Real)> PairVisitor for Overlaps<'_, V> {
        fn pair(&mut self, pair: &Pair) {
            let overlap = pair.overlap_hypot();
            if overlap > 0.0 {
                (self.visit)(pair.i, Some(pair.j), overlap);
            }
        }
        fn end_row(&mut self, i: usize) {
            let overlap = self.radius[i] - self.y[i];
            if overlap > 0.0 {
                (self.visit)(i, None, overlap);
            }
        }
    }
    let mut overlaps = Overlaps {
        y: &p.y,
        radius: &p.radius,
        visit: &mut visit,
    };
    visit_pairs(p, list, 0..p.len(), Real::INFINITY, &mut overlaps);
}

/// Largest overlap as a fraction of the radius: δ/ā_ij for pairs (ā_ij the
/// mean of the two radii) and δ/a_i at the bar.
pub fn max_overlap(p: &Particles, list: &VerletList) -> Real {
    let mut worst: Real = 0.0;
    for_each_overlap(p, list, |i, j, d| {
        let scale = match j {
            Some(j) => 0.5 * (p.radius[i] + p.radius[j]),
            None => p.radius[i],
        };
        worst = worst.max(d / scale);
    });
    worst
}

/// Force balance and contact statistics of an equilibrium.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Balance {
    /// Particle–particle contacts.
    pub contacts: usize,
    /// Particles touching the bar.
    pub bar_contacts: usize,
    /// Σ bar normal force, N.
    pub bar_reaction_n: Real,
    /// Σ tension y-forces, N (negative: pulls the tow onto the bar).
    pub tension_y_n: Real,
    /// Σ of all x-forces, N (zero at equilibrium).
    pub net_x_n: Real,
    /// Largest |F_i| (static forces) over the mean external load per particle.
    pub max_residual: Real,
    /// Mean |tension force| per particle, N: the reference load.
    pub mean_load_n: Real,
    /// Width of the bar contact: max − min x of the particles touching the bar, plus one diameter, m.
    pub contact_width: Real,
}

/// Static force balance of configuration `p` under `field` (dissipation off).
pub fn balance(field: &ForceField, p: &Particles, list: &VerletList) -> (Balance, ForceBreakdown) {
    let b = field.without_dissipation().breakdown(p, list);
    let n = p.len();
    let mut out = Balance::default();
    let mut load = 0.0;
    let mut worst: Real = 0.0;
    let (mut lo, mut hi) = (Real::INFINITY, Real::NEG_INFINITY);
    for i in 0..n {
        let (fx, fy) = b.total(i);
        out.net_x_n += fx;
        out.bar_reaction_n += b.wall_y[i];
        out.tension_y_n += b.tension_y[i];
        load += b.tension_x[i].hypot(b.tension_y[i]);
        worst = worst.max(fx.hypot(fy));
        if p.y[i] < p.radius[i] {
            out.bar_contacts += 1;
            lo = lo.min(p.x[i] - p.radius[i]);
            hi = hi.max(p.x[i] + p.radius[i]);
        }
    }
    out.contacts = (b.contacts.iter().map(|&c| c as usize).sum::<usize>() - out.bar_contacts) / 2;
    out.mean_load_n = load / n as Real;
    out.max_residual = if out.mean_load_n > 0.0 {
        worst / out.mean_load_n
    } else {
        Real::INFINITY
    };
    out.contact_width = if out.bar_contacts > 0 { hi - lo } else { 0.0 };
    (out, b)
}

/// Min / mean / max of the particle tensions and the slack count.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TensionStats {
    /// Smallest particle tension, N.
    pub min_n: Real,
    /// Mean particle tension, N.
    pub mean_n: Real,
    /// Largest particle tension, N.
    pub max_n: Real,
    /// Number of slack particles (tension ≤ 0).
    pub slack: usize,
}

/// Tension statistics of the particles.
pub fn tension_stats(p: &Particles) -> TensionStats {
    let n = p.len() as Real;
    TensionStats {
        min_n: p.tension.iter().cloned().fold(Real::INFINITY, Real::min),
        mean_n: p.tension.iter().sum::<Real>() / n,
        max_n: p
            .tension
            .iter()
            .cloned()
            .fold(Real::NEG_INFINITY, Real::max),
        slack: p.tension.iter().filter(|&&t| t <= 0.0).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_of_a_row() {
        // 10 disks of radius 1 in a row, touching, plus one stray far right.
        let mut x: Vec<Real> = (0..10).map(|i| 2.0 * i as Real).collect();
        x.push(100.0);
        let n = x.len();
        let p = Particles::new(x, vec![1.0; n], vec![1.0; n], vec![1.0; n]);
        assert_eq!(spread(&p), 102.0);
        // 10 of 11 disks (≥ 90 %) fit in 20.
        assert_eq!(spread_holding(&p, 0.9), 20.0);
        assert_eq!(thickness(&p), 2.0);
        assert!((layers(&p) - 1.0).abs() < 1e-12);
    }
}
