//! Particle storage in structure-of-arrays form (docs/model.md §3).
//!
//! Each particle is one disk of the cross-section standing for `n/N`
//! filaments. Arrays are permuted together when the neighbour search sorts
//! particles by cell; `id` keeps the filament identity (clamp
//! correspondence, outputs in input order).

use crate::math::Real;

/// All per-particle state of the 2D model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    /// Filament identity, 0..N, stable under re-sorting.
    pub id: Vec<u32>,
    /// Centre x (lateral), m.
    pub x: Vec<Real>,
    /// Centre y (height above the bar surface), m.
    pub y: Vec<Real>,
    /// Velocity x, m/s.
    pub vx: Vec<Real>,
    /// Velocity y, m/s.
    pub vy: Vec<Real>,
    /// Net force of the last force evaluation, N.
    pub fx: Vec<Real>,
    /// Net force y of the last force evaluation, N.
    pub fy: Vec<Real>,
    /// Disk radius a_i, m.
    pub radius: Vec<Real>,
    /// Fictitious mass m_i, kg (only the static equilibrium matters, §5).
    pub mass: Vec<Real>,
    /// Inverse mass 1/m_i, 1/kg.
    pub inv_mass: Vec<Real>,
    /// Tension T_i carried by this particle's filaments, N.
    pub tension: Vec<Real>,
    /// Clamp offsets (relative to the clamp bundle's centroid) of the
    /// filament's two ends: left and right side bar (§4, clamp models).
    pub clamp_left_x: Vec<Real>,
    /// Clamp offset y of the left end, m.
    pub clamp_left_y: Vec<Real>,
    /// Clamp offset x of the right end, m.
    pub clamp_right_x: Vec<Real>,
    /// Clamp offset y of the right end, m.
    pub clamp_right_y: Vec<Real>,
    /// The rotational coordinate u = a θ / √2 of the disk's turn θ
    /// (counter-clockwise), m: with it a disk's rotational inertia ½ m a²
    /// becomes the mass m (½ m u̇² = ½ I θ̇²), so the turn is a third degree
    /// of freedom beside x and y (docs/friction.md). Zero without friction.
    pub turn: Vec<Real>,
    /// u̇ = a ω / √2, m/s.
    pub vturn: Vec<Real>,
    /// The generalised force of u, √2 τ / a for the torque τ, N.
    pub fturn: Vec<Real>,
    /// The bar contact's tangential stretch along the bar's tangent
    /// t = (−1, 0), m (docs/friction.md; 0 off the bar).
    pub bar_slide: Vec<Real>,
    /// The bar contact's tangential stretch along the tow's axis z (the
    /// sliding protocol), m.
    pub bar_slide_z: Vec<Real>,
    /// The bar contact's rolling stretch, m.
    pub bar_roll: Vec<Real>,
}

impl Particles {
    /// Particles at rest at the given positions with the given radii and
    /// masses; tensions zero, clamp offsets zero (point clamp).
    pub fn new(x: Vec<Real>, y: Vec<Real>, radius: Vec<Real>, mass: Vec<Real>) -> Self {
        let n = x.len();
        assert!(
            y.len() == n && radius.len() == n && mass.len() == n,
            "particle arrays must have equal lengths"
        );
        let inv_mass = mass.iter().map(|m| 1.0 / m).collect();
        Self {
            id: (0..n as u32).collect(),
            x,
            y,
            vx: vec![0.0; n],
            vy: vec![0.0; n],
            fx: vec![0.0; n],
            fy: vec![0.0; n],
            radius,
            mass,
            inv_mass,
            tension: vec![0.0; n],
            clamp_left_x: vec![0.0; n],
            clamp_left_y: vec![0.0; n],
            clamp_right_x: vec![0.0; n],
            clamp_right_y: vec![0.0; n],
            turn: vec![0.0; n],
            vturn: vec![0.0; n],
            fturn: vec![0.0; n],
            bar_slide: vec![0.0; n],
            bar_slide_z: vec![0.0; n],
            bar_roll: vec![0.0; n],
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The names of the float arrays, in the order of
    /// [`Particles::float_arrays`].
    pub const FLOAT_ARRAYS: [&'static str; 20] = [
        "x",
        "y",
        "vx",
        "vy",
        "fx",
        "fy",
        "radius",
        "mass",
        "inv_mass",
        "tension",
        "clamp_left_x",
        "clamp_left_y",
        "clamp_right_x",
        "clamp_right_y",
        "turn",
        "vturn",
        "fturn",
        "bar_slide",
        "bar_slide_z",
        "bar_roll",
    ];

    /// Every float array (the one list of them: permutations, checks and
    /// checkpoints go through it).
    pub fn float_arrays(&self) -> [&Vec<Real>; 20] {
        [
            &self.x,
            &self.y,
            &self.vx,
            &self.vy,
            &self.fx,
            &self.fy,
            &self.radius,
            &self.mass,
            &self.inv_mass,
            &self.tension,
            &self.clamp_left_x,
            &self.clamp_left_y,
            &self.clamp_right_x,
            &self.clamp_right_y,
            &self.turn,
            &self.vturn,
            &self.fturn,
            &self.bar_slide,
            &self.bar_slide_z,
            &self.bar_roll,
        ]
    }

    /// [`Particles::float_arrays`], to be changed.
    pub fn float_arrays_mut(&mut self) -> [&mut Vec<Real>; 20] {
        [
            &mut self.x,
            &mut self.y,
            &mut self.vx,
            &mut self.vy,
            &mut self.fx,
            &mut self.fy,
            &mut self.radius,
            &mut self.mass,
            &mut self.inv_mass,
            &mut self.tension,
            &mut self.clamp_left_x,
            &mut self.clamp_left_y,
            &mut self.clamp_right_x,
            &mut self.clamp_right_y,
            &mut self.turn,
            &mut self.vturn,
            &mut self.fturn,
            &mut self.bar_slide,
            &mut self.bar_slide_z,
            &mut self.bar_roll,
        ]
    }

    /// Reorder every array so that new index `k` holds old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let old = std::mem::take(v);
            *v = order.iter().map(|&k| old[k as usize]).collect();
        }
        apply(&mut self.id, order);
        for v in self.float_arrays_mut() {
            apply(v, order);
        }
    }

    /// Indices that list particles by filament id (for outputs).
    pub fn order_by_id(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.len()).collect();
        idx.sort_unstable_by_key(|&i| self.id[i]);
        idx
    }

    /// Every radius in id order.
    pub fn radii_by_id(&self) -> Vec<Real> {
        let mut by_id = vec![0.0; self.len()];
        for (&id, &a) in self.id.iter().zip(&self.radius) {
            by_id[id as usize] = a;
        }
        by_id
    }

    /// Set every radius from `by_id` (id order; see [`Particles::radii_by_id`]).
    pub fn set_radii_by_id(&mut self, by_id: &[Real]) {
        for (&id, a) in self.id.iter().zip(&mut self.radius) {
            *a = by_id[id as usize];
        }
    }

    /// Set every velocity to zero.
    pub fn stop(&mut self) {
        self.vx.fill(0.0);
        self.vy.fill(0.0);
        self.vturn.fill(0.0);
    }

    /// Kinetic energy Σ ½ m v², J.
    pub fn kinetic_energy(&self) -> Real {
        let mut e = 0.0;
        for i in 0..self.len() {
            e += 0.5
                * self.mass[i]
                * (self.vx[i] * self.vx[i]
                    + self.vy[i] * self.vy[i]
                    + self.vturn[i] * self.vturn[i]);
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radii_by_id_survive_a_permutation_exactly() {
        let mut p = Particles::new(
            vec![0.0, 1.0, 2.0],
            vec![0.0; 3],
            vec![1.5e-6, 2.5e-6, 3.5e-6],
            vec![1.0; 3],
        );
        let by_id = p.radii_by_id();
        p.permute(&[2, 0, 1]);
        assert_eq!(p.radii_by_id(), by_id);
        for a in p.radius.iter_mut() {
            *a += 1e-9;
        }
        p.permute(&[1, 2, 0]);
        p.set_radii_by_id(&by_id);
        assert_eq!(p.radii_by_id(), by_id);
        assert_eq!(
            p.radius,
            vec![
                by_id[p.id[0] as usize],
                by_id[p.id[1] as usize],
                by_id[p.id[2] as usize]
            ]
        );
    }

    #[test]
    fn permute_keeps_particles_together() {
        let mut p = Particles::new(
            vec![0.0, 1.0, 2.0],
            vec![5.0, 6.0, 7.0],
            vec![1.0, 2.0, 3.0],
            vec![1.0, 1.0, 2.0],
        );
        p.tension = vec![10.0, 11.0, 12.0];
        p.permute(&[2, 0, 1]);
        assert_eq!(p.id, vec![2, 0, 1]);
        assert_eq!(p.x, vec![2.0, 0.0, 1.0]);
        assert_eq!(p.y, vec![7.0, 5.0, 6.0]);
        assert_eq!(p.tension, vec![12.0, 10.0, 11.0]);
        assert_eq!(p.inv_mass, vec![0.5, 1.0, 1.0]);
        assert_eq!(p.order_by_id(), vec![1, 2, 0]);
    }
}
