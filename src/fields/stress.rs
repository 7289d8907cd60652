//! The 2D stress tensor and what is derived from it (docs/model.md §7, thesis
//! eq. 4.23–4.24): principal stresses and direction, pressure, deviatoric
//! stress.
//!
//! Sign convention (the thesis's, §4.5, used everywhere in this program):
//! **compressive stress is negative, pressure is positive.** The tensor is
//! `σ = (1/A) Σ_c f_c ⊗ l_c` (f on the particle, l from its centre to the
//! contact point), which is negative for a repulsive contact; the mean
//! stress is `σ_m = (σ_1 + σ_2)/2 = tr σ / 2` and the pressure
//! `P = −σ_m`. The thesis (and the specification the project follows) write `P = (σ_1+σ_2)/2` and `s = σ − P`, i.e. with
//! the signed mean stress σ_m in the place of P; the deviatoric stress here
//! is exactly that, `s = σ − σ_m I = σ + P I` (traceless), and the reported
//! pressure is `P = −σ_m ≥ 0` under compression.

use crate::math::{Real, Vec2};

/// A 2D second-order tensor `[[xx, xy], [yx, yy]]` (row = force component,
/// column = branch component), Pa or any unit.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Tensor2 {
    /// Entry (x, x).
    pub xx: Real,
    /// Entry (x, y): x force component, y branch component.
    pub xy: Real,
    /// Entry (y, x): y force component, x branch component.
    pub yx: Real,
    /// Entry (y, y).
    pub yy: Real,
}

/// Principal stresses `σ_1 ≥ σ_2` and the direction of σ_1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Principal {
    /// Larger principal stress σ_1.
    pub s1: Real,
    /// Smaller principal stress σ_2.
    pub s2: Real,
    /// Angle of the σ_1 axis from the x axis, rad, in (−π/2, π/2].
    pub angle: Real,
}

impl Tensor2 {
    /// The dyad `f ⊗ l` (entry (a, b) = f_a l_b).
    pub fn dyad(f: Vec2, l: Vec2) -> Self {
        Self {
            xx: f.x * l.x,
            xy: f.x * l.y,
            yx: f.y * l.x,
            yy: f.y * l.y,
        }
    }

    /// Every entry times `s`.
    pub fn scaled(self, s: Real) -> Self {
        Self {
            xx: self.xx * s,
            xy: self.xy * s,
            yx: self.yx * s,
            yy: self.yy * s,
        }
    }

    /// Trace xx + yy.
    pub fn trace(&self) -> Real {
        self.xx + self.yy
    }

    /// The shear stress τ_xy: the symmetric part's off-diagonal. For normal
    /// (central) contact forces the tensor is symmetric and xy = yx.
    pub fn shear(&self) -> Real {
        0.5 * (self.xy + self.yx)
    }

    /// Determinant of the symmetric part, `σ_xx σ_yy − τ_xy²`.
    pub fn det(&self) -> Real {
        self.xx * self.yy - self.shear() * self.shear()
    }

    /// Mean stress σ_m = (σ_xx + σ_yy)/2 (negative in compression).
    pub fn mean(&self) -> Real {
        0.5 * self.trace()
    }

    /// Pressure `P = −(σ_1 + σ_2)/2` (positive in compression).
    pub fn pressure(&self) -> Real {
        0.0 - self.mean() // (not −mean: no "-0" for an empty tensor)
    }

    /// Deviatoric stress `s = σ − σ_m I` (components xx, yy; s_xx + s_yy = 0).
    pub fn deviatoric(&self) -> (Real, Real) {
        let m = self.mean();
        (self.xx - m, self.yy - m)
    }

    /// Principal stresses (eq. 4.24) of the symmetric part:
    /// `σ_1,2 = σ_m ± √(((σ_xx−σ_yy)/2)² + τ_xy²)`. The root of larger
    /// magnitude is taken from the formula and the other as det/σ, so both
    /// are accurate when one is near zero.
    pub fn principal(&self) -> Principal {
        let m = self.mean();
        let half = 0.5 * (self.xx - self.yy);
        let tau = self.shear();
        let r = half.hypot(tau);
        let (s1, s2) = if m >= 0.0 {
            let s1 = m + r;
            (s1, if s1 != 0.0 { self.det() / s1 } else { 0.0 })
        } else {
            let s2 = m - r;
            (self.det() / s2, s2)
        };
        let mut angle = 0.5 * (2.0 * tau).atan2(self.xx - self.yy);
        if angle <= -std::f64::consts::FRAC_PI_2 {
            angle += std::f64::consts::PI;
        }
        Principal { s1, s2, angle }
    }
}

impl std::ops::Add for Tensor2 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yx: self.yx + o.yx,
            yy: self.yy + o.yy,
        }
    }
}

impl std::ops::AddAssign for Tensor2 {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// σ_1 + σ_2 = tr σ and σ_1 σ_2 = det σ to round-off, σ_1 ≥ σ_2, the
    /// angle is σ_1's eigenvector, P = −(σ_1+σ_2)/2, s is traceless; also
    /// for nearly singular tensors (one principal stress ≈ 0).
    #[test]
    fn principal_stresses_are_the_eigenvalues() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for k in 0..2000 {
            let xx: Real = rng.random_range(-1.0..0.2);
            let yy: Real = rng.random_range(-1.0..0.2);
            let t: Real = rng.random_range(-0.5..0.5);
            // Every fourth one singular: yy = t²/xx.
            let yy = if k % 4 == 0 { t * t / xx } else { yy };
            let s = Tensor2 {
                xx,
                xy: t,
                yx: t,
                yy,
            };
            let p = s.principal();
            let scale = xx.abs() + yy.abs() + t.abs();
            assert!(p.s1 >= p.s2);
            assert!((p.s1 + p.s2 - (xx + yy)).abs() <= 1e-14 * scale);
            assert!((p.s1 * p.s2 - s.det()).abs() <= 1e-14 * scale * scale);
            assert!((s.pressure() + 0.5 * (p.s1 + p.s2)).abs() <= 1e-14 * scale);
            let (dx, dy) = s.deviatoric();
            assert!((dx + dy).abs() <= 1e-15 * scale);
            let (c, sn) = (p.angle.cos(), p.angle.sin());
            let (ex, ey) = (xx * c + t * sn, t * c + yy * sn);
            assert!(
                (ex - p.s1 * c).abs() <= 1e-12 * scale && (ey - p.s1 * sn).abs() <= 1e-12 * scale,
                "{s:?} {p:?}"
            );
            assert!(
                p.angle > -std::f64::consts::FRAC_PI_2 && p.angle <= std::f64::consts::FRAC_PI_2
            );
        }
        // Uniaxial compression along y: σ_1 = 0 along x, σ_2 along y.
        let s = Tensor2 {
            yy: -2.0,
            ..Default::default()
        };
        let p = s.principal();
        assert_eq!((p.s1, p.s2, p.angle), (0.0, -2.0, 0.0));
        assert_eq!(s.pressure(), 1.0);
    }

    #[test]
    fn a_repulsive_contact_gives_compressive_stress() {
        // Particle at the origin pushed from the right: f = (−1, 0) at l = (+a, 0).
        let s = Tensor2::dyad(Vec2::new(-1.0, 0.0), Vec2::new(0.5, 0.0));
        assert_eq!(s.xx, -0.5);
        assert!(s.pressure() > 0.0);
    }
}
