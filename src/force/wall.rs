//! The spreader bar's surface: the wall y = 0 of the cross-section
//! (docs/model.md §4 "Bar surface"): overlap `δ = a_i − y_i`, the same normal law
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
        if let Some((f, e)) = bar_force(law, y[i], vy[i], a[i]) {
            fy[i] += f;
            energy += e;
        }
    }
    energy
}

/// The bar's normal force on one particle and the energy stored, if it touches.
#[inline(always)]
pub fn bar_force<L: NormalForce>(law: &L, y: Real, vy: Real, radius: Real) -> Option<(Real, Real)> {
    let overlap = radius - y;
    (overlap > 0.0).then(|| (law.force(overlap, -vy), law.energy(overlap)))
}
