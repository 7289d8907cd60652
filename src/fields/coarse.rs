//! Coarse graining on a regular grid (docs/model.md §7; Weinhart, Thornton &
//! Luding 2012, "From discrete particles to continuum fields near a
//! boundary"; Goldhirsch 2010), with the kernel of [`super::kernel`].
//!
//! - Volume fraction `ν(r) = Σ_i A_i φ(r − r_i)` (A_i = π a_i²).
//! - Contact stress `σ(r) = Σ_c f_c ⊗ b_c ∫_0^1 φ(r − r_i − s b_c) ds`, each
//!   contact spread along its branch line: a pair from centre i to centre j
//!   with `b = r_j − r_i` and f the force per unit length on i; a bar
//!   contact from the particle centre to the contact point on the bar,
//!   `b = c − r_i` (the wall term of Weinhart et al.). With this sign σ is
//!   negative in compression, like the Voronoi stress ([`super::stress`]).
//!
//! The grid covers the whole support of every contribution (including the
//! strip below the bar that the kernel smears into), and each
//! contribution's grid weights are renormalised to sum to exactly one
//! (`Σ_g w_g Δ² = 1`), so the grid conserves area and stress exactly:
//! `Σ_g ν Δ² = Σ_i A_i` and `Σ_g σ Δ² = Σ_c f_c ⊗ b_c` to round-off
//! (the integral identity of coarse graining). The correction this
//! renormalisation applies (the quadrature error of the continuous kernel
//! on the grid) is reported in [`CgFields::quadrature_error`].

use super::kernel::Gaussian;
use super::stress::Tensor2;
use crate::math::{Real, Vec2};

/// A regular grid: point (ix, iy) at `(x0 + ix Δ, y0 + iy Δ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// x of point (0, 0), m.
    pub x0: Real,
    /// y of point (0, 0), m.
    pub y0: Real,
    /// Δ, m.
    pub spacing: Real,
    /// Points along x.
    pub nx: usize,
    /// Points along y.
    pub ny: usize,
}

impl Grid {
    /// Number of points, nx · ny.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }
    /// Whether the grid has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Position of point `k` (row-major, x fastest).
    pub fn point(&self, k: usize) -> Vec2 {
        Vec2::new(
            self.x0 + (k % self.nx) as Real * self.spacing,
            self.y0 + (k / self.nx) as Real * self.spacing,
        )
    }
    /// Index range of the points within `[lo, hi]` along one axis.
    fn range(origin: Real, spacing: Real, n: usize, lo: Real, hi: Real) -> (usize, usize) {
        let a = ((lo - origin) / spacing).ceil().max(0.0) as usize;
        let b = (((hi - origin) / spacing).floor().max(-1.0) + 1.0) as usize;
        (a.min(n), b.min(n))
    }
}

/// A disk's area at its centre (for the volume fraction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disk {
    /// Disk centre, m.
    pub centre: Vec2,
    /// A_i, m².
    pub area: Real,
}

/// One contact's stress contribution spread along its branch line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Branch {
    /// Start of the branch line, m.
    pub from: Vec2,
    /// End of the branch line, m.
    pub to: Vec2,
    /// `f ⊗ (to − from)`, N (force per unit length times length).
    pub dyad: Tensor2,
}

/// Coarse-grained fields on a grid.
#[derive(Clone, Debug, PartialEq)]
pub struct CgFields {
    /// The grid.
    pub grid: Grid,
    /// The coarse-graining kernel.
    pub kernel: Gaussian,
    /// ν at each grid point.
    pub volume_fraction: Vec<Real>,
    /// σ at each grid point, Pa.
    pub stress: Vec<Tensor2>,
    /// Largest `|Σ_g w_g Δ² − 1|` of the continuous kernel's weights over
    /// all contributions, before renormalisation (the grid's quadrature error).
    pub quadrature_error: Real,
}

impl CgFields {
    /// σ at `r` by bilinear interpolation between grid points (zero
    /// outside the grid).
    pub fn stress_at(&self, r: Vec2) -> Tensor2 {
        let g = &self.grid;
        let fx = (r.x - g.x0) / g.spacing;
        let fy = (r.y - g.y0) / g.spacing;
        if !(fx >= 0.0 && fy >= 0.0) || g.nx < 2 || g.ny < 2 {
            return Tensor2::default();
        }
        let (ix, iy) = (fx.floor() as usize, fy.floor() as usize);
        if ix + 1 >= g.nx || iy + 1 >= g.ny {
            return Tensor2::default();
        }
        let (tx, ty) = (fx - ix as Real, fy - iy as Real);
        let k = iy * g.nx + ix;
        self.stress[k].scaled((1.0 - tx) * (1.0 - ty))
            + self.stress[k + 1].scaled(tx * (1.0 - ty))
            + self.stress[k + g.nx].scaled((1.0 - tx) * ty)
            + self.stress[k + g.nx + 1].scaled(tx * ty)
    }
}

/// Coarse-grain `disks` and `branches` with `kernel` on a grid of spacing
/// `spacing` that covers their whole support.
pub fn coarse_grain(
    disks: &[Disk],
    branches: &[Branch],
    kernel: Gaussian,
    spacing: Real,
) -> CgFields {
    assert!(spacing > 0.0, "grid spacing must be positive");
    let (mut lo, mut hi) = (
        Vec2::new(Real::INFINITY, Real::INFINITY),
        Vec2::new(Real::NEG_INFINITY, Real::NEG_INFINITY),
    );
    let mut grow = |p: Vec2| {
        lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
    };
    disks.iter().for_each(|d| grow(d.centre));
    branches.iter().for_each(|b| {
        grow(b.from);
        grow(b.to);
    });
    let reach = kernel.reach();
    let grid = if lo.x.is_finite() {
        let x0 = lo.x - reach;
        let y0 = lo.y - reach;
        Grid {
            x0,
            y0,
            spacing,
            nx: ((hi.x + reach - x0) / spacing).ceil() as usize + 1,
            ny: ((hi.y + reach - y0) / spacing).ceil() as usize + 1,
        }
    } else {
        Grid {
            x0: 0.0,
            y0: 0.0,
            spacing,
            nx: 0,
            ny: 0,
        }
    };
    let mut out = CgFields {
        grid,
        kernel,
        volume_fraction: vec![0.0; grid.len()],
        stress: vec![Tensor2::default(); grid.len()],
        quadrature_error: 0.0,
    };
    let mut scratch: Vec<(usize, Real)> = Vec::new();
    for d in disks {
        let total = weights(&grid, &kernel, d.centre, d.centre, true, &mut scratch);
        if total > 0.0 {
            out.quadrature_error = out.quadrature_error.max((total - 1.0).abs());
            for &(k, w) in &scratch {
                out.volume_fraction[k] += d.area * w / total;
            }
        }
    }
    for br in branches {
        let total = weights(&grid, &kernel, br.from, br.to, false, &mut scratch);
        if total > 0.0 {
            out.quadrature_error = out.quadrature_error.max((total - 1.0).abs());
            for &(k, w) in &scratch {
                out.stress[k] += br.dyad.scaled(w / total);
            }
        }
    }
    out
}

/// The continuous kernel's weights of one contribution (a point at `a`, or
/// the segment a → b) at the grid points of its bounding box, into
/// `scratch`; returns their grid integral `Σ w Δ²`.
fn weights(
    grid: &Grid,
    kernel: &Gaussian,
    a: Vec2,
    b: Vec2,
    point: bool,
    scratch: &mut Vec<(usize, Real)>,
) -> Real {
    scratch.clear();
    let reach = kernel.reach();
    let (ix0, ix1) = Grid::range(
        grid.x0,
        grid.spacing,
        grid.nx,
        a.x.min(b.x) - reach,
        a.x.max(b.x) + reach,
    );
    let (iy0, iy1) = Grid::range(
        grid.y0,
        grid.spacing,
        grid.ny,
        a.y.min(b.y) - reach,
        a.y.max(b.y) + reach,
    );
    let mut sum = 0.0;
    for iy in iy0..iy1 {
        for ix in ix0..ix1 {
            let k = iy * grid.nx + ix;
            let g = grid.point(k);
            let w = if point {
                kernel.value(g - a)
            } else {
                kernel.line_average(g, a, b)
            };
            if w > 0.0 {
                scratch.push((k, w));
                sum += w;
            }
        }
    }
    sum * grid.spacing * grid.spacing
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Grid sums conserve area and stress to round-off, and the continuous
    /// kernel's own quadrature error on the grid is small (so the
    /// renormalisation is a small correction, not a fudge): below 3e-8 for
    /// a nearly smooth kernel (c = 6) and a
    /// few per mille for the default c = 3 at Δ = w/2.
    #[test]
    fn grid_sums_are_exact_and_the_kernel_is_normalised() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let disks: Vec<Disk> = (0..50)
            .map(|_| Disk {
                centre: Vec2::new(rng.random_range(0.0..10.0), rng.random_range(0.0..3.0)),
                area: rng.random_range(0.5..1.5),
            })
            .collect();
        let branches: Vec<Branch> = (0..80)
            .map(|_| {
                let from = Vec2::new(rng.random_range(0.0..10.0), rng.random_range(0.0..3.0));
                let to = from + Vec2::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
                Branch {
                    from,
                    to,
                    dyad: Tensor2 {
                        xx: rng.random_range(-1.0..0.0),
                        xy: 0.3,
                        yx: 0.3,
                        yy: rng.random_range(-1.0..0.0),
                    },
                }
            })
            .collect();
        for (cutoff, spacing, bound) in [(3.0, 0.5, 5e-3), (6.0, 0.5, 3e-8), (6.0, 1.0, 1e-7)] {
            let cg = coarse_grain(&disks, &branches, Gaussian::new(1.0, cutoff), spacing);
            assert!(
                cg.quadrature_error < bound && cg.quadrature_error > 0.0,
                "c = {cutoff}, Δ = {spacing}: {}",
                cg.quadrature_error
            );
            let cell = spacing * spacing;
            let area: Real = cg.volume_fraction.iter().sum::<Real>() * cell;
            let expect: Real = disks.iter().map(|d| d.area).sum();
            assert!((area - expect).abs() < 1e-12 * expect);
            let mut s = Tensor2::default();
            cg.stress.iter().for_each(|t| s += t.scaled(cell));
            let mut e = Tensor2::default();
            branches.iter().for_each(|b| e += b.dyad);
            for (a, b) in [(s.xx, e.xx), (s.xy, e.xy), (s.yx, e.yx), (s.yy, e.yy)] {
                assert!((a - b).abs() < 1e-12 * e.xx.abs(), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn interpolation_reproduces_a_bilinear_field() {
        let grid = Grid {
            x0: -1.0,
            y0: 2.0,
            spacing: 0.5,
            nx: 5,
            ny: 4,
        };
        let f = |p: Vec2| 3.0 + 2.0 * p.x - p.y + 0.5 * p.x * p.y;
        let cg = CgFields {
            grid,
            kernel: Gaussian::new(1.0, 3.0),
            volume_fraction: vec![0.0; grid.len()],
            stress: (0..grid.len())
                .map(|k| Tensor2 {
                    yy: f(grid.point(k)),
                    ..Default::default()
                })
                .collect(),
            quadrature_error: 0.0,
        };
        for p in [
            Vec2::new(-0.8, 2.1),
            Vec2::new(0.74, 3.3),
            Vec2::new(0.0, 2.5),
        ] {
            assert!((cg.stress_at(p).yy - f(p)).abs() < 1e-12);
        }
        assert_eq!(cg.stress_at(Vec2::new(-2.0, 2.5)).yy, 0.0);
        assert_eq!(cg.stress_at(Vec2::new(0.0, 9.0)).yy, 0.0);
    }

    /// A single point's field is the kernel itself (up to the tiny
    /// renormalisation), centred on the point.
    #[test]
    fn a_point_is_smeared_into_the_kernel() {
        let k = Gaussian::new(0.7, 3.0);
        let c = Vec2::new(0.31, 0.77);
        let cg = coarse_grain(
            &[Disk {
                centre: c,
                area: 2.0,
            }],
            &[],
            k,
            0.1,
        );
        for (i, v) in cg.volume_fraction.iter().enumerate() {
            let expect = 2.0 * k.value(cg.grid.point(i) - c);
            assert!((v - expect).abs() < 1e-3 * 2.0 * k.value(Vec2::default()));
        }
    }
}
