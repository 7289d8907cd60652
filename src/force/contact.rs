//! Normal contact laws between two disks and between a disk and the bar
//! (docs/model.md §4, thesis §4.1.1). Each law is a small value type chosen once
//! per run (the slots of [`super::law::ContactLaw`]); the pair loop is
//! generic over [`NormalForce`], so a new law (Hertz, a cohesive variant)
//! is a new type, never a branch in the loop.

use crate::math::Real;

/// A normal force law: the force magnitude along the contact normal
/// (positive = repulsive) from the overlap δ and the approach speed
/// `−v_ij·n`, and the elastic energy stored at overlap δ.
pub trait NormalForce: Copy + Send + Sync {
    /// Force along the normal, N (positive = repulsive), at overlap δ (m) and
    /// approach speed −v_ij·n (m/s).
    fn force(&self, overlap: Real, approach_speed: Real) -> Real;
    /// Elastic energy stored at overlap δ (m), J.
    fn energy(&self, overlap: Real) -> Real;
}

/// Linear spring–dashpot: `F = k δ + γ (−v_ij·n)` (§4.1.1).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LinearSpringDashpot {
    /// k, N/m.
    pub stiffness: Real,
    /// γ, kg/s.
    pub damping: Real,
}

impl NormalForce for LinearSpringDashpot {
    #[inline(always)]
    fn force(&self, overlap: Real, approach_speed: Real) -> Real {
        self.stiffness * overlap + self.damping * approach_speed
    }
    #[inline(always)]
    fn energy(&self, overlap: Real) -> Real {
        0.5 * self.stiffness * overlap * overlap
    }
}

/// The linear spring alone, `F = k δ`: what a [`LinearSpringDashpot`]
/// with γ = 0 is (the force loop uses it then, and skips the approach
/// speed it would multiply by zero: the same bits for any finite state).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpring {
    /// k, N/m.
    pub stiffness: Real,
}

impl NormalForce for LinearSpring {
    #[inline(always)]
    fn force(&self, overlap: Real, _approach_speed: Real) -> Real {
        self.stiffness * overlap
    }
    #[inline(always)]
    fn energy(&self, overlap: Real) -> Real {
        0.5 * self.stiffness * overlap * overlap
    }
}

impl LinearSpringDashpot {
    /// Damped natural frequency for reduced mass `m`: ω = √(k/m − (γ/2m)²) (eq. 4.7).
    pub fn frequency(&self, reduced_mass: Real) -> Real {
        (self.stiffness / reduced_mass - (self.damping / (2.0 * reduced_mass)).powi(2)).sqrt()
    }
    /// Contact duration t_c = π/ω (eq. 4.8).
    pub fn contact_time(&self, reduced_mass: Real) -> Real {
        std::f64::consts::PI / self.frequency(reduced_mass)
    }
    /// Coefficient of restitution ε = exp(−γ t_c / 2m) (eq. 4.5).
    pub fn restitution(&self, reduced_mass: Real) -> Real {
        (-self.damping * self.contact_time(reduced_mass) / (2.0 * reduced_mass)).exp()
    }
    /// The same spring without its dashpot (for static relaxation).
    pub fn without_damping(self) -> Self {
        Self {
            damping: 0.0,
            ..self
        }
    }
    /// The law `factor` times softer with the same restitution: k/factor,
    /// γ/√factor (ζ = γ/2√(km) unchanged), t_c √factor times longer.
    pub fn softer(self, factor: Real) -> Self {
        Self {
            stiffness: self.stiffness / factor,
            damping: self.damping / factor.sqrt(),
        }
    }
}

/// Damping ratio ζ = γ / (2√(k m)) that gives restitution ε (inverse of eq. 4.5).
pub fn damping_ratio_for_restitution(restitution: Real) -> Real {
    let l = restitution.ln();
    -l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_inverse_is_consistent() {
        for eps in [0.1, 0.5, 0.9, 0.99] {
            let zeta = damping_ratio_for_restitution(eps);
            let m = 2.5;
            let k = 1e5;
            let law = LinearSpringDashpot {
                stiffness: k,
                damping: 2.0 * zeta * (k * m).sqrt(),
            };
            assert!(
                (law.restitution(m) - eps).abs() < 1e-12,
                "{eps}: {}",
                law.restitution(m)
            );
        }
    }

    /// A softer law keeps the restitution and lengthens the contact by
    /// √factor (FIRE's soft start relies on both).
    #[test]
    fn a_softer_law_keeps_the_restitution_and_stretches_the_contact() {
        let m = 2.5;
        let k = 1e5;
        let law = LinearSpringDashpot {
            stiffness: k,
            damping: 2.0 * damping_ratio_for_restitution(0.5) * (k * m).sqrt(),
        };
        let soft = law.softer(8.0);
        assert!((soft.stiffness - k / 8.0).abs() < 1e-9);
        assert!((soft.restitution(m) - 0.5).abs() < 1e-12);
        let stretch = soft.contact_time(m) / law.contact_time(m);
        assert!((stretch - 8f64.sqrt()).abs() < 1e-12, "{stretch}");
    }

    #[test]
    fn golden_force_snapshot() {
        // Fixed numbers: a regression guard on the law's formula.
        let law = LinearSpringDashpot {
            stiffness: 2.0e5,
            damping: 0.03,
        };
        assert_eq!(law.force(1e-8, 0.5), 2.0e5 * 1e-8 + 0.03 * 0.5);
        assert!((law.force(4.0e-8, -0.1) - 0.005).abs() < 1e-18);
        assert!((law.energy(4.0e-8) - 1.6e-10).abs() < 1e-24);
    }

    #[test]
    fn the_spring_is_the_undamped_spring_dashpot_to_the_bit() {
        let with = LinearSpringDashpot {
            stiffness: 2.9661e5,
            damping: 0.0,
        };
        let without = LinearSpring {
            stiffness: with.stiffness,
        };
        for (overlap, speed) in [(1e-9, 0.3), (3.7e-8, -2.0e-4), (5e-7, 0.0), (2e-12, -7.5)] {
            assert_eq!(with.force(overlap, speed), without.force(overlap, speed));
            assert_eq!(with.energy(overlap), without.energy(overlap));
        }
    }
}
