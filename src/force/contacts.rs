//! The contacts of a configuration one by one, with the force each carries
//! (docs/model.md §4, for the continuum fields of §7).
//!
//! The pair loop ([`super::add_contact_forces`]) only accumulates forces per
//! particle; the fields need every contact's force vector, contact point and
//! branch vectors. This enumerator walks the same Verlet list with the same
//! overlap test and calls the same [`NormalForce`] law, so the forces it
//! lists are the forces the simulation applied (a test checks they sum to
//! the pair loop's per-particle totals). Cohesion comes in through its law
//! (the pair loop's `Cohesive` law); the thesis's bar friction and the
//! static Cundall–Strack forces (docs/friction.md) are added to
//! [`Contact::force`] in [`super::ForceField::contacts`].

use super::contact::NormalForce;
use crate::math::{Real, Vec2};
use crate::neighbor::VerletList;
use crate::particles::Particles;

/// What particle `i` touches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Partner {
    /// Another particle (storage index `j`); `branch` runs from its centre to
    /// the contact point.
    Particle {
        /// Storage index of the other particle.
        j: usize,
        /// From its centre to the contact point, m.
        branch: Vec2,
    },
    /// The bar surface y = 0.
    Bar,
}

/// One contact, seen from particle `i` (storage index).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Storage index of the particle.
    pub i: usize,
    /// What it touches.
    pub partner: Partner,
    /// Force on `i` from the partner, N (the partner receives `−force`).
    pub force: Vec2,
    /// Contact point, m. Particle pairs: the middle of the overlap on the
    /// line of centres, `r_i − n (a_i − δ/2)` (n from j to i). Bar: the foot
    /// of the centre on the bar surface, `(x_i, 0)`, so every branch line
    /// lies in the tow's half plane y ≥ 0.
    pub point: Vec2,
    /// Branch vector from the centre of `i` to the contact point, m.
    pub branch: Vec2,
    /// Overlap δ, m.
    pub overlap: Real,
}

/// Every particle–particle contact (each pair once, `i` the pair's first
/// particle in the half list) and every particle–bar contact of `p`, with
/// the forces of the laws `contact` and `wall`. `list` must be up to date.
pub fn enumerate<L: NormalForce, W: NormalForce>(
    contact: &L,
    wall: &W,
    p: &Particles,
    list: &VerletList,
) -> Vec<Contact> {
    let n = p.len();
    assert_eq!(list.start().len(), n + 1, "neighbour list is out of date");
    let mut out = Vec::with_capacity(3 * n);
    // The pair loop's geometry and law, so the forces agree bit for bit.
    super::pairs::for_each_touching(p, list, |pair, t| {
        let (i, j) = (pair.i, pair.j);
        let approach = -((p.vx[i] - p.vx[j]) * t.nx + (p.vy[i] - p.vy[j]) * t.ny);
        let f = contact.force(t.overlap, approach);
        let normal = Vec2::new(t.nx, t.ny);
        let branch = normal * -(p.radius[i] - 0.5 * t.overlap);
        let point = Vec2::new(p.x[i], p.y[i]) + branch;
        out.push(Contact {
            i,
            partner: Partner::Particle {
                j,
                branch: point - Vec2::new(p.x[j], p.y[j]),
            },
            force: Vec2::new(f * t.nx, f * t.ny),
            point,
            branch,
            overlap: t.overlap,
        });
    });
    for i in 0..n {
        let overlap = p.radius[i] - p.y[i];
        if overlap > 0.0 {
            let f = wall.force(overlap, -p.vy[i]);
            out.push(Contact {
                i,
                partner: Partner::Bar,
                force: Vec2::new(0.0, f),
                point: Vec2::new(p.x[i], 0.0),
                branch: Vec2::new(0.0, -p.y[i]),
                overlap,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::contact::LinearSpringDashpot;
    use super::super::{add_contact_forces, wall};
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The listed forces are the simulated ones: summed per particle they
    /// reproduce the pair loop and the bar loop exactly (same arithmetic),
    /// dashpots included; branch vectors end at the contact point.
    #[test]
    fn listed_forces_sum_to_the_pair_loop() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 300;
        let x = (0..n).map(|_| rng.random_range(0.0..25.0)).collect();
        let y = (0..n).map(|_| rng.random_range(0.2..25.0)).collect();
        let r = (0..n).map(|_| rng.random_range(0.9..1.1)).collect();
        let mut p = Particles::new(x, y, r, vec![1.0; n]);
        for i in 0..n {
            p.vx[i] = rng.random_range(-1.0..1.0);
            p.vy[i] = rng.random_range(-1.0..1.0);
        }
        let mut list = VerletList::new(0.2);
        list.rebuild(&mut p);
        let law = LinearSpringDashpot {
            stiffness: 1e3,
            damping: 0.7,
        };
        let contacts = enumerate(&law, &law, &p, &list);
        let bar = contacts
            .iter()
            .filter(|c| c.partner == Partner::Bar)
            .count();
        assert!(
            contacts.len() > 150 && bar > 5,
            "{} / {bar}",
            contacts.len()
        );
        let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
        add_contact_forces(&law, &p, &list, &mut fx, &mut fy, None);
        wall::add_wall_forces(&law, &p, &mut fy);
        let (mut gx, mut gy) = (vec![0.0; n], vec![0.0; n]);
        for c in &contacts {
            gx[c.i] += c.force.x;
            gy[c.i] += c.force.y;
            if let Partner::Particle { j, branch } = c.partner {
                gx[j] -= c.force.x;
                gy[j] -= c.force.y;
                let centre_j = Vec2::new(p.x[j], p.y[j]);
                assert!(((centre_j + branch) - c.point).norm() < 1e-12);
                // Contact point on the line of centres, a_i − δ/2 from i
                // towards j (and a_j − δ/2 from j towards i).
                let centre_i = Vec2::new(p.x[c.i], p.y[c.i]);
                let d = centre_j - centre_i;
                let u = d * (1.0 / d.norm());
                let ai = p.radius[c.i] - 0.5 * c.overlap;
                let aj = p.radius[j] - 0.5 * c.overlap;
                assert!((c.branch - u * ai).norm() < 1e-12);
                assert!((branch + u * aj).norm() < 1e-12);
                // A central force along the line of centres.
                assert!((c.force.x * u.y - c.force.y * u.x).abs() <= 1e-12 * c.force.norm());
            } else {
                assert_eq!(c.point.y, 0.0);
            }
            let centre_i = Vec2::new(p.x[c.i], p.y[c.i]);
            assert!(((centre_i + c.branch) - c.point).norm() < 1e-12);
        }
        for i in 0..n {
            let scale = fx[i].abs() + fy[i].abs() + 1e-300;
            assert!(
                (fx[i] - gx[i]).abs() <= 1e-12 * scale && (fy[i] - gy[i]).abs() <= 1e-12 * scale,
                "particle {i}: ({}, {}) vs ({}, {})",
                fx[i],
                fy[i],
                gx[i],
                gy[i]
            );
        }
    }
}
