//! Numerical parameters (docs/model.md §5): stiffness from a target overlap,
//! fictitious masses, damping as fractions of critical damping, and the
//! time step as a fraction of the contact time. Only the static equilibrium
//! is physical, so none of these may change the answer: scaling every mass
//! by 4 changes no bit of the result (a test), and doubling the stiffness
//! changes the spread only through the overlaps (measured in the notes).

use crate::force::contact::{LinearSpringDashpot, damping_ratio_for_restitution};
use crate::math::Real;

/// The largest expected overlap, as a fraction of the mean radius, that
/// FIRE's soft first stage allows (16 × the default `max_overlap`).
pub const SOFT_OVERLAP_LIMIT: Real = 0.08;

/// Inputs that fix the numerics of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct NumericsInput {
    /// Largest expected overlap as a fraction of the mean radius.
    pub max_overlap: Real,
    /// Explicit stiffness k, N/m (overrides `max_overlap`).
    pub stiffness: Option<Real>,
    /// Restitution ε of a particle–particle collision (sets γ).
    pub restitution: Real,
    /// Δt / t_c (thesis: 1/50).
    pub time_step_fraction: Real,
}

/// The derived numbers, reported in `summary.json` under `protocol`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Numerics {
    /// k, N/m.
    pub stiffness: Real,
    /// Particle–particle law (γ from the mean pair's reduced mass).
    pub contact: LinearSpringDashpot,
    /// Particle–bar law (γ from the mean particle mass).
    pub wall: LinearSpringDashpot,
    /// Contact time t_c of the lightest pair, s.
    pub contact_time: Real,
    /// Δt, s.
    pub time_step: Real,
    /// Restitution of a mean pair collision (eq. 4.5).
    pub restitution: Real,
    /// Restitution of a mean particle–bar collision.
    pub wall_restitution: Real,
    /// Mean particle mass, kg.
    pub mean_mass: Real,
    /// Largest expected overlap under the load, fraction of the mean radius
    /// (`max_overlap` unless the stiffness was given).
    pub expected_overlap: Real,
}

impl Numerics {
    /// `load` is the largest expected contact force (see [`expected_contact_force`]).
    pub fn new(input: &NumericsInput, mean_radius: Real, masses: &[Real], load: Real) -> Self {
        let stiffness = input
            .stiffness
            .unwrap_or(load / (input.max_overlap * mean_radius));
        let mean_mass = masses.iter().sum::<Real>() / masses.len() as Real;
        let min_mass = masses.iter().cloned().fold(Real::INFINITY, Real::min);
        let zeta = damping_ratio_for_restitution(input.restitution);
        let pair_mass = 0.5 * mean_mass;
        let contact = LinearSpringDashpot {
            stiffness,
            damping: 2.0 * zeta * (stiffness * pair_mass).sqrt(),
        };
        let wall = LinearSpringDashpot {
            stiffness,
            damping: 2.0 * zeta * (stiffness * mean_mass).sqrt(),
        };
        let contact_time = contact.contact_time(0.5 * min_mass);
        Self {
            stiffness,
            contact,
            wall,
            contact_time,
            time_step: input.time_step_fraction * contact_time,
            restitution: contact.restitution(pair_mass),
            wall_restitution: wall.restitution(mean_mass),
            mean_mass,
            expected_overlap: load / (stiffness * mean_radius),
        }
    }

    /// FIRE's soft-start factor: `requested`, but never so soft that the
    /// expected overlap exceeds [`SOFT_OVERLAP_LIMIT`] of a radius (and
    /// never stiffer than the real contacts).
    pub fn soft_start(&self, requested: Real) -> Real {
        requested
            .min(SOFT_OVERLAP_LIMIT / self.expected_overlap)
            .max(1.0)
    }

    /// Virtual damping b for a damping ratio `ratio` relative to the critical
    /// damping `2√(k_t m)` of a particle's lateral motion in the tension
    /// field, whose stiffness is `k_t = 2 T_i / d` (two sides, free length d).
    /// This mode is ~10⁶ times softer than a contact, and is the one the
    /// relaxation has to damp.
    pub fn virtual_damping(&self, ratio: Real, mean_tension: Real, free_length: Real) -> Real {
        let k_t = 2.0 * mean_tension / free_length;
        ratio * 2.0 * (k_t * self.mean_mass).sqrt()
    }
}

/// The largest contact force expected at height h: the peak of a parabolic
/// (Wilson-like) pressure profile times a particle's width, with a safety
/// factor for force chains. `normal_load` is the total normal force of the
/// tow on the bar (2 T h/d), `width` the expected spread.
pub fn expected_contact_force(normal_load: Real, width: Real, mean_radius: Real) -> Real {
    const PARABOLA_PEAK: Real = 1.5; // peak / mean pressure of a parabolic profile
    const FORCE_CHAINS: Real = 1.5; // allowance for the strongest contacts
    PARABOLA_PEAK * FORCE_CHAINS * normal_load / width * 2.0 * mean_radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_step_is_a_fraction_of_the_contact_time() {
        let input = NumericsInput {
            max_overlap: 0.005,
            stiffness: None,
            restitution: 0.5,
            time_step_fraction: 0.02,
        };
        let n = Numerics::new(&input, 8.56e-6, &[4e-7, 4e-7], 1e-2);
        assert!((n.stiffness - 1e-2 / (0.005 * 8.56e-6)).abs() < 1e-6);
        assert!((n.restitution - 0.5).abs() < 1e-12);
        assert!((n.time_step / n.contact_time - 0.02).abs() < 1e-15);
        let omega = (n.stiffness / 2e-7 - (n.contact.damping / 4e-7).powi(2)).sqrt();
        assert!((n.contact_time - std::f64::consts::PI / omega).abs() < 1e-12 * n.contact_time);
    }

    /// The soft start is capped so that the expected overlap stays at or
    /// below 8 % of a radius, and never stiffens the contacts.
    #[test]
    fn the_soft_start_is_capped_by_the_overlap_it_allows() {
        let at = |max_overlap: Real| {
            let input = NumericsInput {
                max_overlap,
                stiffness: None,
                restitution: 0.5,
                time_step_fraction: 0.02,
            };
            Numerics::new(&input, 8.56e-6, &[4e-7, 4e-7], 1e-2)
        };
        assert!((at(0.005).expected_overlap - 0.005).abs() < 1e-15);
        assert!((at(0.005).soft_start(8.0) - 8.0).abs() < 1e-12);
        assert!((at(0.005).soft_start(64.0) - 16.0).abs() < 1e-9);
        assert!((at(0.02).soft_start(8.0) - 4.0).abs() < 1e-9);
        assert_eq!(at(0.1).soft_start(8.0), 1.0);
    }
}
