//! The coarse-graining kernel (docs/model.md §7; Weinhart, Thornton & Luding
//! 2012; Goldhirsch 2010): a 2D Gaussian of width (standard deviation) w,
//! cut off at `c·w` and renormalised so that it integrates to one over the
//! plane,
//!
//! `φ(r) = exp(−|r|²/2w²) / (2π w² (1 − exp(−c²/2)))` for `|r| < c w`, else 0,
//!
//! and its exact integral along a straight segment (the branch line of a
//! contact), in closed form with erf.

use crate::math::{Real, Vec2};

/// A cut-off Gaussian kernel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    /// Width w (standard deviation), m.
    pub width: Real,
    /// Cut-off radius in widths, c (3 by default).
    pub cutoff: Real,
    norm: Real,
}

impl Gaussian {
    /// A kernel of width `width` (m) cut off at `cutoff` widths; panics unless both are positive.
    pub fn new(width: Real, cutoff: Real) -> Self {
        assert!(
            width > 0.0 && cutoff > 0.0,
            "kernel width and cut-off must be positive"
        );
        let norm = 1.0
            / (2.0 * std::f64::consts::PI * width * width * (1.0 - (-0.5 * cutoff * cutoff).exp()));
        Self {
            width,
            cutoff,
            norm,
        }
    }

    /// Support radius `c w`, m.
    pub fn reach(&self) -> Real {
        self.cutoff * self.width
    }

    /// φ(r), 1/m².
    pub fn value(&self, r: Vec2) -> Real {
        let r2 = r.dot(r);
        let c2 = self.reach() * self.reach();
        if r2 < c2 {
            self.norm * (-0.5 * r2 / (self.width * self.width)).exp()
        } else {
            0.0
        }
    }

    /// `∫_0^1 φ(g − (a + s (b − a))) ds`, 1/m²: the kernel at `g` averaged
    /// along the segment a → b, exactly. With `u` the unit direction,
    /// `t* = (g − a)·u` and `h` the distance of g from the line, the
    /// integrand is `N exp(−h²/2w²) exp(−τ²/2w²)` with `τ = sL − t*`,
    /// restricted to `|τ| < q = √(c²w² − h²)` by the cut-off, so
    /// `= N exp(−h²/2w²) w √(π/2) [erf(τ₁/√2w) − erf(τ₀/√2w)] / L`
    /// with `τ₀ = max(−t*, −q)`, `τ₁ = min(L − t*, q)`.
    pub fn line_average(&self, g: Vec2, a: Vec2, b: Vec2) -> Real {
        let seg = b - a;
        let len = seg.norm();
        if len <= 1e-12 * self.width {
            return self.value(g - a);
        }
        let u = seg * (1.0 / len);
        let d = g - a;
        let t = d.dot(u);
        let perp = d.x * u.y - d.y * u.x;
        let h2 = perp * perp;
        let c2 = self.reach() * self.reach();
        if h2 >= c2 {
            return 0.0;
        }
        let q = (c2 - h2).sqrt();
        let t0 = (-t).max(-q);
        let t1 = (len - t).min(q);
        if t1 <= t0 {
            return 0.0;
        }
        let w = self.width;
        let k = std::f64::consts::FRAC_1_SQRT_2 / w;
        self.norm
            * (-0.5 * h2 / (w * w)).exp()
            * w
            * (0.5 * std::f64::consts::PI).sqrt()
            * (erf(t1 * k) - erf(t0 * k))
            / len
    }
}

/// The error function (libm's, accurate to about 1 ulp).
pub fn erf(x: Real) -> Real {
    libm::erf(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_reference_values() {
        // Abramowitz & Stegun table 7.1 / high-precision values.
        for (x, e) in [
            (0.0, 0.0),
            (0.1, 0.1124629160182849),
            (0.5, 0.5204998778130465),
            (1.0, 0.8427007929497149),
            (1.5, 0.9661051464753108),
            (2.0, 0.9953222650189527),
            (3.0, 0.9999779095030014),
        ] {
            assert!((erf(x) - e).abs() < 4e-16, "erf({x}) = {} vs {e}", erf(x));
            assert!((erf(-x) + e).abs() < 4e-16);
        }
    }

    #[test]
    fn the_kernel_integrates_to_one() {
        // Radial Simpson quadrature of 2π r φ(r) over [0, c w].
        for (w, c) in [(1.0, 3.0), (2.5e-6, 3.0), (1.0, 6.0), (1.0, 1.5)] {
            let k = Gaussian::new(w, c);
            let m = 20_000;
            let h = k.reach() / m as Real;
            let f = |r: Real| 2.0 * std::f64::consts::PI * r * k.value(Vec2::new(r * 0.6, r * 0.8));
            let mut s = f(0.0) + f(k.reach() * (1.0 - 1e-15));
            for i in 1..m {
                s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(i as Real * h);
            }
            let total = s * h / 3.0;
            assert!((total - 1.0).abs() < 1e-9, "w {w}, c {c}: {total}");
        }
    }

    #[test]
    fn the_line_average_is_the_exact_integral() {
        let k = Gaussian::new(1.0, 3.0);
        let a = Vec2::new(0.3, -0.2);
        let b = Vec2::new(2.1, 1.0);
        let cases = [
            Vec2::new(1.0, 0.5),  // on the segment
            Vec2::new(-1.5, 0.2), // behind the start
            Vec2::new(3.0, 3.3),  // beyond the end, near the cut-off
            Vec2::new(0.0, 2.5),  // to the side
            Vec2::new(5.8, 0.0),  // partly outside the support
        ];
        for g in cases {
            // Fine midpoint rule along s; the kernel jumps at the cut-off,
            // so many points are used.
            let m = 400_000;
            let mut s = 0.0;
            for i in 0..m {
                let t = (i as Real + 0.5) / m as Real;
                s += k.value(g - (a + (b - a) * t));
            }
            let numeric = s / m as Real;
            let exact = k.line_average(g, a, b);
            assert!(
                (exact - numeric).abs() < 1e-6 * k.value(Vec2::default()),
                "{g:?}: {exact} vs {numeric}"
            );
        }
        assert!(k.line_average(Vec2::new(1.0, 0.5), a, b) > 0.05);
        assert_eq!(k.line_average(Vec2::new(9.0, 9.0), a, b), 0.0);
        // A zero-length segment is the point value.
        assert_eq!(
            k.line_average(Vec2::new(0.5, 0.5), a, a),
            k.value(Vec2::new(0.5, 0.5) - a)
        );
    }
}
