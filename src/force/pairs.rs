//! The one pair visitor (docs/model.md §4.1): every loop over the
//! particle pairs of the Verlet list — the forces, the energy, the force
//! breakdown, the contact list of the fields, the cohesion reference, the
//! overlaps and FIRE's coarse preconditioner — walks the list here, with
//! the same walk and touching test; the force loop, the force breakdown
//! and the contact list share the contact geometry ([`Pair::touch`]) bit
//! for bit, the others the distance rounded once ([`Pair::overlap_hypot`]).

use crate::math::Real;
use crate::neighbor::VerletList;
use crate::particles::Particles;

/// A listed pair (i, j), j > i in storage order, within reach of touching.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Storage index of the pair's first particle.
    pub i: usize,
    /// Storage index of the second (j > i).
    pub j: usize,
    /// The pair's slot in the list (index into per-contact state aligned
    /// with [`VerletList::nbr`], see [`super::history::ContactStore`]).
    pub slot: usize,
    /// `x_i − x_j`, `y_i − y_j`, m.
    pub dx: Real,
    /// `y_i − y_j`, m.
    pub dy: Real,
    /// `|r_i − r_j|²`, m².
    pub r2: Real,
    /// `a_i + a_j`, m.
    pub reach: Real,
}

impl Pair {
    /// The centre distance `r = √r²` (the rounding of the force loop).
    #[inline(always)]
    pub fn distance(&self) -> Real {
        self.r2.sqrt()
    }

    /// The overlap `a_i + a_j − hypot(Δx, Δy)` with the distance rounded
    /// once: what the cohesion reference, the overlaps (FIRE's matched
    /// stage, the overlap check) and the energy watch use. It differs from
    /// the force loop's `a_i + a_j − √r²` in the last bit now and then,
    /// and a cohesive pile's path follows such bits: the force loop's
    /// rounding there moved a 200-particle cohesive damped run by −5 % and
    /// +6 % at h = 5 and 10 mm (path dependence, docs/model.md §6.9), so
    /// each keeps its own.
    #[inline(always)]
    pub fn overlap_hypot(&self) -> Real {
        self.reach - self.dx.hypot(self.dy)
    }

    /// Whether the disks overlap (`r < a_i + a_j`).
    #[inline(always)]
    pub fn touching(&self) -> bool {
        self.r2 < self.reach * self.reach
    }
}

/// The geometry of a touching pair: distance, unit normal from j to i and
/// overlap, computed as the force loop computes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touch {
    /// r, m.
    pub r: Real,
    /// n = (r_i − r_j)/r.
    pub nx: Real,
    /// n_y of the normal n.
    pub ny: Real,
    /// δ = a_i + a_j − r > 0, m.
    pub overlap: Real,
}

impl Pair {
    /// The contact geometry (for a touching pair).
    #[inline(always)]
    pub fn touch(&self) -> Touch {
        let r = self.distance();
        let inv_r = 1.0 / r;
        Touch {
            r,
            nx: self.dx * inv_r,
            ny: self.dy * inv_r,
            overlap: self.reach - r,
        }
    }
}

/// What a walk over the pairs does: `pair` for every listed pair within
/// `a_i + a_j + gap` (see [`visit_pairs`]), framed by `begin_row` and
/// `end_row` for each row i of the walk (for per-row accumulators).
pub trait PairVisitor {
    /// Before the pairs of row `i`.
    #[inline(always)]
    fn begin_row(&mut self, _i: usize) {}
    /// A pair within reach.
    fn pair(&mut self, pair: &Pair);
    /// After the pairs of row `i`.
    #[inline(always)]
    fn end_row(&mut self, _i: usize) {}
}

/// Walk the rows `rows` of `list` (every row: `0..p.len()`) and call the
/// visitor on every pair with `r < a_i + a_j + gap` (`gap = 0`: the
/// touching pairs). `list` must be up to date for `p`.
#[inline(always)]
pub fn visit_pairs<V: PairVisitor>(
    p: &Particles,
    list: &VerletList,
    rows: std::ops::Range<usize>,
    gap: Real,
    visitor: &mut V,
) {
    let n = p.len();
    assert!(
        list.start().len() == n + 1 && rows.end <= n,
        "neighbour list is out of date"
    );
    let (x, y, a) = (&p.x[..n], &p.y[..n], &p.radius[..n]);
    let (start, nbr) = (list.start(), list.nbr());
    for i in rows {
        visitor.begin_row(i);
        // SAFETY: i < rows.end ≤ n; `start` has n + 1 increasing entries
        // ending at nbr.len() and every neighbour j is < n (the list's
        // invariants: its fields are private and it was built for these
        // n particles, asserted above).
        unsafe {
            let (xi, yi, ai) = (
                *x.get_unchecked(i),
                *y.get_unchecked(i),
                *a.get_unchecked(i),
            );
            let s = *start.get_unchecked(i) as usize;
            let e = *start.get_unchecked(i + 1) as usize;
            for (k, &j) in nbr.get_unchecked(s..e).iter().enumerate() {
                let j = j as usize;
                let dx = xi - *x.get_unchecked(j);
                let dy = yi - *y.get_unchecked(j);
                let r2 = dx * dx + dy * dy;
                let reach = ai + *a.get_unchecked(j);
                let within = if gap == 0.0 { reach } else { reach + gap };
                if r2 < within * within {
                    visitor.pair(&Pair {
                        i,
                        j,
                        slot: s + k,
                        dx,
                        dy,
                        r2,
                        reach,
                    });
                }
            }
        }
        visitor.end_row(i);
    }
}

/// A visitor of every listed pair from a closure `f(pair)`.
pub struct Listed<F>(pub F);

impl<F: FnMut(&Pair)> PairVisitor for Listed<F> {
    #[inline(always)]
    fn pair(&mut self, pair: &Pair) {
        (self.0)(pair)
    }
}

/// Call `f(pair)` on every pair of the list, row by row.
#[inline]
pub fn for_each_listed(p: &Particles, list: &VerletList, f: impl FnMut(&Pair)) {
    visit_pairs(p, list, 0..p.len(), Real::INFINITY, &mut Listed(f));
}

/// A visitor of the touching pairs from a closure `f(pair, touch)`.
pub struct Touching<F>(pub F);

impl<F: FnMut(&Pair, &Touch)> PairVisitor for Touching<F> {
    #[inline(always)]
    fn pair(&mut self, pair: &Pair) {
        if pair.touching() {
            (self.0)(pair, &pair.touch());
        }
    }
}

/// Call `f(pair, touch)` on every touching pair of `p`, row by row.
#[inline]
pub fn for_each_touching(p: &Particles, list: &VerletList, f: impl FnMut(&Pair, &Touch)) {
    visit_pairs(p, list, 0..p.len(), 0.0, &mut Touching(f));
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Every touching pair is visited once, with the geometry of a direct
    /// computation, and the pairs within a gap are a superset.
    #[test]
    fn the_visitor_finds_every_touching_pair_once() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let n = 400;
        let x = (0..n).map(|_| rng.random_range(0.0..30.0)).collect();
        let y = (0..n).map(|_| rng.random_range(0.0..30.0)).collect();
        let r = (0..n).map(|_| rng.random_range(0.9..1.1)).collect();
        let mut p = Particles::new(x, y, r, vec![1.0; n]);
        let mut list = VerletList::new(0.3);
        list.rebuild(&mut p);
        let mut seen = std::collections::BTreeSet::new();
        for_each_touching(&p, &list, |pair, t| {
            let (i, j) = (pair.i, pair.j);
            assert!(j > i);
            assert!(seen.insert((p.id[i].min(p.id[j]), p.id[i].max(p.id[j]))));
            let r = ((p.x[i] - p.x[j]).powi(2) + (p.y[i] - p.y[j]).powi(2)).sqrt();
            assert!((t.r - r).abs() <= 1e-14 * r);
            assert!((t.overlap - (p.radius[i] + p.radius[j] - r)).abs() < 1e-13);
            assert!(t.overlap > 0.0);
            assert!((t.nx * t.nx + t.ny * t.ny - 1.0).abs() < 1e-14);
            assert_eq!(list.nbr()[pair.slot] as usize, j);
        });
        let mut direct = std::collections::BTreeSet::new();
        for i in 0..n {
            for j in i + 1..n {
                let d = ((p.x[i] - p.x[j]).powi(2) + (p.y[i] - p.y[j]).powi(2)).sqrt();
                if d < p.radius[i] + p.radius[j] {
                    direct.insert((p.id[i].min(p.id[j]), p.id[i].max(p.id[j])));
                }
            }
        }
        assert!(direct.len() > 100, "{}", direct.len());
        assert_eq!(seen, direct);
        struct Count(usize);
        impl PairVisitor for Count {
            fn pair(&mut self, _: &Pair) {
                self.0 += 1;
            }
        }
        let mut near = Count(0);
        visit_pairs(&p, &list, 0..n, 0.2, &mut near);
        assert!(near.0 > direct.len());
    }
}
