//! Setup geometry of one spreader bar (docs/model.md §2, thesis §4.2.1, fig. 4.8).
//!
//! The bar axis is x; the modelled cross-section is the x–y plane at the top
//! of the bar, y is the height above the bar surface (the line y = 0) and z
//! runs along the tow. The tow leaves the bar tangentially and runs a free
//! length `d` to the clamp (side bar), `h` below and `z` beside the tangent
//! point.

use crate::math::Real;

pub mod line;

/// Derived geometry for one height `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BarGeometry {
    /// z_c: horizontal distance from the spreader-bar centre to the clamp, m.
    pub clamp_distance: Real,
    /// R: spreader bar radius, m.
    pub bar_radius: Real,
    /// h: vertical component of the free tow length, m.
    pub height: Real,
    /// β: half the wrap angle, rad.
    pub beta: Real,
    /// z = z_c − R sin β: horizontal component of the free length, m.
    pub z: Real,
    /// d = √(h² + z²): free tow length from the bar to the clamp, m.
    pub free_length: Real,
    /// h_p = 2 R sin β: contact length of a filament on the bar (§4.4), m.
    pub contact_length: Real,
}

/// Why a geometry cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("bar radius {radius} m must be smaller than the clamp distance {clamp} m")]
    /// The bar radius is not smaller than the clamp distance.
    BarTooLarge {
        /// Bar radius R, m.
        radius: Real,
        /// Clamp distance, m.
        clamp: Real,
    },
    /// The height is not positive and finite, m.
    #[error("height {0} m must be positive and finite")]
    BadHeight(Real),
    /// The tangency fixed point (docs/model.md §2.2) did not converge at this height, m.
    #[error("the tangency fixed point did not converge for h = {0} m")]
    NoConvergence(Real),
}

impl BarGeometry {
    /// Solve `tan β = h / (z_c − R sin β)` by fixed-point iteration (§2).
    ///
    /// The map β ↦ atan(h / (z_c − R sin β)) is a contraction whenever
    /// R < z_c (its derivative is below R h /(z_c − R)² · cos β / (1 + tan²) ),
    /// and it converges to machine precision in a handful of iterations for
    /// every setup the thesis uses.
    pub fn new(
        clamp_distance: Real,
        bar_radius: Real,
        height: Real,
    ) -> Result<Self, GeometryError> {
        if !(height.is_finite() && height > 0.0) {
            return Err(GeometryError::BadHeight(height));
        }
        if bar_radius.is_nan() || clamp_distance.is_nan() || bar_radius >= clamp_distance {
            return Err(GeometryError::BarTooLarge {
                radius: bar_radius,
                clamp: clamp_distance,
            });
        }
        let mut beta = (height / clamp_distance).atan();
        let mut converged = false;
        for _ in 0..200 {
            let z = clamp_distance - bar_radius * beta.sin();
            let next = (height / z).atan();
            let change = (next - beta).abs();
            beta = next;
            if change <= 1e-15 * beta.max(1e-300) {
                converged = true;
                break;
            }
        }
        if !converged {
            return Err(GeometryError::NoConvergence(height));
        }
        let z = clamp_distance - bar_radius * beta.sin();
        Ok(Self {
            clamp_distance,
            bar_radius,
            height,
            beta,
            z,
            free_length: height.hypot(z),
            contact_length: 2.0 * bar_radius * beta.sin(),
        })
    }

    /// Full wrap angle 2β, rad.
    pub fn wrap_angle(&self) -> Real {
        2.0 * self.beta
    }

    /// β in degrees.
    pub fn beta_deg(&self) -> Real {
        self.beta.to_degrees()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::MM;

    fn beta_deg(zc: Real, r: Real, h: Real) -> Real {
        BarGeometry::new(zc * MM, r * MM, h * MM)
            .unwrap()
            .beta_deg()
    }

    #[test]
    fn beta_matches_thesis_values() {
        // docs/model.md §2: 5.95° (fig. 4.5), 2.98° (fig. 4.14), 12.13° (fig. 3.3).
        assert!(
            (beta_deg(96.2, 3.0, 10.0) - 5.95).abs() < 0.005,
            "{}",
            beta_deg(96.2, 3.0, 10.0)
        );
        assert!(
            (beta_deg(96.2, 3.0, 5.0) - 2.98).abs() < 0.005,
            "{}",
            beta_deg(96.2, 3.0, 5.0)
        );
        assert!(
            (beta_deg(96.2, 15.0, 20.0) - 12.13).abs() < 0.005,
            "{}",
            beta_deg(96.2, 15.0, 20.0)
        );
    }

    #[test]
    fn tangency_holds_and_lengths_are_consistent() {
        let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 20.0 * MM).unwrap();
        assert!((g.beta.tan() - g.height / g.z).abs() < 1e-14);
        assert!((g.z - (g.clamp_distance - g.bar_radius * g.beta.sin())).abs() < 1e-16);
        assert!((g.free_length - (g.height.powi(2) + g.z.powi(2)).sqrt()).abs() < 1e-16);
        assert!((g.contact_length - 2.0 * g.bar_radius * g.beta.sin()).abs() < 1e-18);
    }

    #[test]
    fn rejects_bad_setups() {
        assert!(matches!(
            BarGeometry::new(0.01, 0.02, 0.005),
            Err(GeometryError::BarTooLarge { .. })
        ));
        assert!(matches!(
            BarGeometry::new(0.1, 0.003, 0.0),
            Err(GeometryError::BadHeight(_))
        ));
        assert!(matches!(
            BarGeometry::new(0.1, 0.003, Real::NAN),
            Err(GeometryError::BadHeight(_))
        ));
    }
}
