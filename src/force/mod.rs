//! All forces on the particles (MODEL.md §4):
//! `F_i = F_contact + F_wall + F_tension − b v_i` (cohesion and friction
//! slot in beside these). This module holds the hot loop of the engine.

pub mod contact;
pub mod contacts;
pub mod tension;
pub mod wall;

use crate::math::Real;
use crate::neighbor::VerletList;
use crate::particles::Particles;
use contact::{NormalForce, NormalLaw};
use tension::{ClampPlacement, TensionModel};

/// Everything that produces a force, for one height.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ForceField {
    /// Particle–particle normal law.
    pub contact: NormalLaw,
    /// Particle–bar normal law.
    pub wall: NormalLaw,
    /// Tension sharing between filaments.
    pub tension: TensionModel,
    /// Clamp position for this height.
    pub clamp: ClampPlacement,
    /// Virtual damping b (force −b v), kg/s.
    pub virtual_damping: Real,
}

/// Scalar results of one force evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceTotals {
    /// Elastic energy Σ ½ k δ² of contacts and bar, J.
    pub potential: Real,
}

impl ForceField {
    /// The conservative part only (no dashpots, no virtual damping): what a
    /// static relaxer (FIRE) minimises.
    pub fn without_dissipation(self) -> Self {
        Self {
            contact: self.contact.without_damping(),
            wall: self.wall.without_damping(),
            virtual_damping: 0.0,
            ..self
        }
    }

    /// Evaluate all forces into `p.fx`, `p.fy`. `list` must be up to date.
    pub fn compute(&self, p: &mut Particles, list: &VerletList) -> ForceTotals {
        if self.tension.is_dynamic() {
            self.tension.update(p);
        }
        let mut fx = std::mem::take(&mut p.fx);
        let mut fy = std::mem::take(&mut p.fy);
        fx.fill(0.0);
        fy.fill(0.0);
        let mut potential = match self.contact {
            NormalLaw::LinearSpringDashpot(l) => {
                add_contact_forces(&l, p, list, &mut fx, &mut fy, None)
            }
        };
        potential += match self.wall {
            NormalLaw::LinearSpringDashpot(l) => wall::add_wall_forces(&l, p, &mut fy),
        };
        tension::add_tension_forces(p, &self.clamp, &mut fx, &mut fy);
        if self.virtual_damping != 0.0 {
            let b = self.virtual_damping;
            for i in 0..p.len() {
                fx[i] -= b * p.vx[i];
                fy[i] -= b * p.vy[i];
            }
        }
        p.fx = fx;
        p.fy = fy;
        ForceTotals { potential }
    }

    /// Every particle–particle and particle–bar contact with its force
    /// vector, contact point and branch vectors, from the same laws as
    /// [`ForceField::compute`] (see [`contacts::enumerate`]). Call it on
    /// [`ForceField::without_dissipation`] for the static forces.
    pub fn contacts(&self, p: &Particles, list: &VerletList) -> Vec<contacts::Contact> {
        match (self.contact, self.wall) {
            (NormalLaw::LinearSpringDashpot(c), NormalLaw::LinearSpringDashpot(w)) => {
                contacts::enumerate(&c, &w, p, list)
            }
        }
    }

    /// The forces split by origin, per particle (outputs, `towspread forces`).
    pub fn breakdown(&self, p: &Particles, list: &VerletList) -> ForceBreakdown {
        let n = p.len();
        let mut b = ForceBreakdown {
            contact_x: vec![0.0; n],
            contact_y: vec![0.0; n],
            wall_x: vec![0.0; n],
            wall_y: vec![0.0; n],
            tension_x: vec![0.0; n],
            tension_y: vec![0.0; n],
            damping_x: vec![0.0; n],
            damping_y: vec![0.0; n],
            contacts: vec![0; n],
        };
        match self.contact {
            NormalLaw::LinearSpringDashpot(l) => add_contact_forces(
                &l,
                p,
                list,
                &mut b.contact_x,
                &mut b.contact_y,
                Some(&mut b.contacts),
            ),
        };
        match self.wall {
            NormalLaw::LinearSpringDashpot(l) => wall::add_wall_forces(&l, p, &mut b.wall_y),
        };
        for i in 0..n {
            if p.y[i] < p.radius[i] {
                b.contacts[i] += 1;
            }
            b.damping_x[i] = -self.virtual_damping * p.vx[i];
            b.damping_y[i] = -self.virtual_damping * p.vy[i];
        }
        tension::add_tension_forces(p, &self.clamp, &mut b.tension_x, &mut b.tension_y);
        b
    }
}

/// Per-particle forces by origin, N. `contacts` counts particle and bar contacts.
#[derive(Clone, Debug, PartialEq)]
pub struct ForceBreakdown {
    pub contact_x: Vec<Real>,
    pub contact_y: Vec<Real>,
    pub wall_x: Vec<Real>,
    pub wall_y: Vec<Real>,
    pub tension_x: Vec<Real>,
    pub tension_y: Vec<Real>,
    pub damping_x: Vec<Real>,
    pub damping_y: Vec<Real>,
    pub contacts: Vec<u32>,
}

impl ForceBreakdown {
    pub fn total(&self, i: usize) -> (Real, Real) {
        (
            self.contact_x[i] + self.wall_x[i] + self.tension_x[i] + self.damping_x[i],
            self.contact_y[i] + self.wall_y[i] + self.tension_y[i] + self.damping_y[i],
        )
    }
}

/// The pair loop over the half Verlet list: normal contact forces, applied
/// equal and opposite (Newton's third law holds exactly). Returns the
/// elastic energy. `contacts`, when given, counts contacts per particle.
pub fn add_contact_forces<L: NormalForce>(
    law: &L,
    p: &Particles,
    list: &VerletList,
    fx: &mut [Real],
    fy: &mut [Real],
    mut contacts: Option<&mut Vec<u32>>,
) -> Real {
    let n = p.len();
    assert_eq!(list.start.len(), n + 1, "neighbour list is out of date");
    let (x, y, vx, vy, a) = (&p.x[..n], &p.y[..n], &p.vx[..n], &p.vy[..n], &p.radius[..n]);
    let (fx, fy) = (&mut fx[..n], &mut fy[..n]);
    let mut energy = 0.0;
    for i in 0..n {
        let (xi, yi, vxi, vyi, ai) = (x[i], y[i], vx[i], vy[i], a[i]);
        let (mut fxi, mut fyi) = (0.0, 0.0);
        let row = &list.nbr[list.start[i] as usize..list.start[i + 1] as usize];
        for &j in row {
            let j = j as usize;
            let dx = xi - x[j];
            let dy = yi - y[j];
            let r2 = dx * dx + dy * dy;
            let reach = ai + a[j];
            if r2 < reach * reach {
                let r = r2.sqrt();
                let inv_r = 1.0 / r;
                let (nx, ny) = (dx * inv_r, dy * inv_r);
                let overlap = reach - r;
                let approach = -((vxi - vx[j]) * nx + (vyi - vy[j]) * ny);
                let f = law.force(overlap, approach);
                let (cx, cy) = (f * nx, f * ny);
                fxi += cx;
                fyi += cy;
                fx[j] -= cx;
                fy[j] -= cy;
                energy += law.energy(overlap);
                if let Some(c) = contacts.as_deref_mut() {
                    c[i] += 1;
                    c[j] += 1;
                }
            }
        }
        fx[i] += fxi;
        fy[i] += fyi;
    }
    energy
}

#[cfg(test)]
mod tests {
    use super::contact::LinearSpringDashpot;
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn jammed(n: usize) -> Particles {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let side = (n as Real).sqrt() * 1.7;
        let x = (0..n).map(|_| rng.random_range(0.0..side)).collect();
        let y = (0..n).map(|_| rng.random_range(0.0..side)).collect();
        let r = (0..n).map(|_| rng.random_range(0.9..1.1)).collect();
        let mut p = Particles::new(x, y, r, vec![1.0; n]);
        for i in 0..n {
            p.vx[i] = rng.random_range(-1.0..1.0);
            p.vy[i] = rng.random_range(-1.0..1.0);
        }
        p
    }

    #[test]
    fn contact_forces_obey_newtons_third_law() {
        let mut p = jammed(400);
        let mut list = VerletList::new(0.2);
        list.rebuild(&mut p);
        let law = LinearSpringDashpot {
            stiffness: 1e4,
            damping: 3.0,
        };
        let mut fx = vec![0.0; p.len()];
        let mut fy = vec![0.0; p.len()];
        let mut contacts = vec![0; p.len()];
        add_contact_forces(&law, &p, &list, &mut fx, &mut fy, Some(&mut contacts));
        let total: u32 = contacts.iter().sum();
        assert!(total > 200, "the configuration has many contacts ({total})");
        let scale: Real = fx.iter().map(|f| f.abs()).sum();
        let (sx, sy): (Real, Real) = (fx.iter().sum(), fy.iter().sum());
        assert!(
            sx.abs() < 1e-13 * scale && sy.abs() < 1e-13 * scale,
            "Σ F = ({sx}, {sy}) vs scale {scale}"
        );
        // Pair by pair: two disks alone give equal and opposite forces.
        let mut q = Particles::new(
            vec![0.0, 1.9],
            vec![0.0, 0.3],
            vec![1.0, 1.0],
            vec![1.0, 2.0],
        );
        q.vx = vec![0.3, -0.1];
        let mut l2 = VerletList::new(0.1);
        l2.rebuild(&mut q);
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_contact_forces(&law, &q, &l2, &mut fx, &mut fy, None);
        assert!(fx[0] != 0.0 && fy[0] != 0.0);
        assert_eq!(fx[0], -fx[1]);
        assert_eq!(fy[0], -fy[1]);
    }
}
