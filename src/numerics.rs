//! Numerical parameters (MODEL.md §5): stiffness from a target overlap,
//! fictitious masses, damping as fractions of critical damping, and the
//! time step as a fraction of the contact time. Only the static equilibrium
//! is physical, so none of these may change the answer: scaling every mass
//! by 4 changes no bit of the result (a test), and doubling the stiffness
//! changes the spread only through the overlaps (measured in the notes).

use crate::force::contact::{LinearSpringDashpot, damping_ratio_for_restitution};
use crate::math::Real;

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
        }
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
}
