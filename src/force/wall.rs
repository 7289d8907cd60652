//! The spreader bar's surface: the wall y = 0 of the cross-section
//! (MODEL.md §4 "Bar surface"): overlap `δ = a_i − y_i`, the same normal law
//! as particle contacts with the particle's own mass as reduced mass.

use super::contact::NormalForce;
use crate::math::Real;
use crate::particles::Particles;

/// Add the bar's normal force to `fy`; returns the elastic energy stored.
pub fn add_wall_forces<L: NormalForce>(law: &L, p: &Particles, fy: &mut [Real]) -> Real {
    let n = p.len();
    let (y, vy, a) = (&p.y[..n], &p.vy[..n], &p.radius[..n]);
    let fy = &mut fy[..n];
    let mut energy = 0.0;
    for i in 0..n {
        let overlap = a[i] - y[i];
        if overlap > 0.0 {
            fy[i] += law.force(overlap, -vy[i]);
            energy += law.energy(overlap);
        }
    }
    energy
}
