//! Friction between capsules (docs/friction.md, "Friction in the chain
//! model"): every quadrature point of a line contact keeps a
//! Cundall–Strack stretch ξ against the other chain it touches, in the
//! lab frame, turned into the contact's current tangent plane with its
//! length kept before each step's slip is added (what LAMMPS's granular
//! pair styles do).
//!
//! A point's stretch belongs to the chain it touches, not to the segment
//! of that chain: a point that slides from one segment of the neighbour
//! to the next keeps its stretch. So the stretches are kept by key
//! (point segment, other chain): one per face of the neighbour list
//! ([`Face`]), carried over by key when the list is rebuilt.
//!
//! Each key belongs to the lower of its two chains (its face's owner), so
//! the chunk of the parallel force pass that owns that chain is the only
//! one to write it.

use std::ops::Range;

use super::capsule::{V3, dot, sub};
use super::search::Face;
use crate::force::tangential::CundallStrack;
use crate::math::Real;

/// The stretches of every capsule contact the neighbour list may hold.
#[derive(Clone, Debug, Default)]
pub struct ContactHistory {
    /// The keys: the list's faces (sorted, by owner chain first).
    keys: Vec<Face>,
    /// ξ of every face's quadrature points (face · quadrature + j), m.
    pub stretch: Vec<V3>,
    /// The first key of each chain as owner (chains + 1 entries).
    owner_start: Vec<u32>,
    /// Quadrature points per segment.
    quadrature: usize,
    /// The neighbour list's build count these keys were made for.
    pub built_for: u64,
}

impl ContactHistory {
    /// The keys of the list's `faces` (of `chains` chains, with
    /// `quadrature` points per segment), their stretches carried over from
    /// `old` where it has the same key, zero where it has not.
    pub fn build(
        faces: &[Face],
        chains: usize,
        quadrature: usize,
        old: &ContactHistory,
        built_for: u64,
    ) -> Self {
        let keys = faces.to_vec();
        let m = quadrature;
        let mut stretch = vec![[0.0; 3]; keys.len() * m];
        if old.quadrature == m {
            for (k, key) in keys.iter().enumerate() {
                if let Ok(o) = old.keys.binary_search(key) {
                    stretch[k * m..(k + 1) * m].copy_from_slice(&old.stretch[o * m..(o + 1) * m]);
                }
            }
        }
        let owner_start = (0..=chains as u32)
            .map(|c| keys.partition_point(|k| k.owner < c) as u32)
            .collect();
        Self {
            keys,
            stretch,
            owner_start,
            quadrature,
            built_for,
        }
    }

    /// The stretch slots (face · quadrature + j) of the keys owned by
    /// `chains`.
    pub fn slots(&self, chains: Range<usize>) -> Range<usize> {
        if self.owner_start.is_empty() {
            return 0..0;
        }
        let m = self.quadrature;
        self.owner_start[chains.start] as usize * m..self.owner_start[chains.end] as usize * m
    }

    /// Contact points that hold a stretch now.
    pub fn stuck_points(&self) -> usize {
        self.stretch.iter().filter(|x| dot(**x, **x) > 0.0).count()
    }
}

/// One step of a capsule contact's friction: the point's stretch `xi`
/// from the last step, turned into the tangent plane of the normal `n`
/// (its length kept), plus the tangential slip of the relative velocity
/// `dv` (first point's minus second's) over `dt`; the Cundall–Strack
/// force on the first capsule for the normal force `normal` (the law's
/// stiffness and damping already weighted by the point's length).
/// Returns the new stretch and the force.
#[inline(always)]
pub fn slide(law: &CundallStrack, xi: V3, n: V3, dv: V3, dt: Real, normal: Real) -> (V3, V3) {
    let size2 = dot(xi, xi);
    let mut turned = sub(xi, n.map(|c| c * dot(xi, n)));
    let in_plane2 = dot(turned, turned);
    if in_plane2 > 0.0 {
        let keep = (size2 / in_plane2).sqrt();
        turned = turned.map(|c| c * keep);
    }
    let vn = dot(dv, n);
    let vt: V3 = std::array::from_fn(|a| dv[a] - vn * n[a]);
    let moved = vt.map(|u| u * dt);
    let (force, _) = law.force_vec(&mut turned, &moved, &vt, normal);
    (turned, force)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAW: CundallStrack = CundallStrack {
        stiffness: 100.0,
        damping: 0.0,
        coefficient: 0.5,
    };

    #[test]
    fn a_sticking_point_stretches_by_its_tangential_slip_only() {
        // Normal along y; the slip has a normal part that must not count.
        let n = [0.0, 1.0, 0.0];
        let (xi, f) = slide(&LAW, [0.0; 3], n, [1.0, 5.0, -2.0], 1e-3, 1.0);
        assert_eq!(xi, [1e-3, 0.0, -2e-3]);
        assert!((f[0] + 0.1).abs() < 1e-15 && f[1] == 0.0 && (f[2] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn a_sliding_point_is_held_at_mu_n_and_its_stretch_rescaled() {
        let n = [0.0, 0.0, 1.0];
        let (xi, f) = slide(&LAW, [0.0; 3], n, [3.0, 4.0, 0.0], 1e-2, 0.2);
        let size = dot(f, f).sqrt();
        assert!((size - 0.1).abs() < 1e-15, "μN = 0.1, got {size}");
        // Against the slip, and ξ = −F/k_t.
        assert!((f[0] / f[1] - 0.75).abs() < 1e-12 && f[0] < 0.0);
        for a in 0..3 {
            assert!((xi[a] + f[a] / LAW.stiffness).abs() < 1e-16);
        }
    }

    #[test]
    fn a_stretch_turns_with_its_contact_and_keeps_its_length() {
        // The normal turns by 30° about z: the old stretch along x loses
        // its part along the new normal and is scaled back to its length.
        let xi = [2e-4, 0.0, 0.0];
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let n = [s, c, 0.0];
        let (turned, f) = slide(&LAW, xi, n, [0.0; 3], 1e-3, 1.0);
        assert!(dot(turned, n).abs() < 1e-18);
        assert!((dot(turned, turned).sqrt() - 2e-4).abs() < 1e-16);
        assert!((dot(f, f).sqrt() - 100.0 * 2e-4).abs() < 1e-14);
    }

    #[test]
    fn stretches_follow_their_keys_through_a_rebuild() {
        use super::super::search::faces_of;
        // Two chains of 4 segments; pairs (1, 5), (1, 6) then (1, 6), (2, 6).
        let faces = faces_of(&[(1, 5), (1, 6)], &[0.0; 2], 2, 4).0;
        // Segment 1's points against chain 1 (shared by both pairs), and
        // segments 5 and 6 against chain 0.
        let key = |segment: u32, other| Face {
            owner: 0,
            chain: segment / 4,
            station: segment % 4,
            other,
        };
        assert_eq!(faces, [key(1, 1), key(5, 0), key(6, 0)]);
        let mut h = ContactHistory::build(&faces, 2, 2, &ContactHistory::default(), 1);
        h.stretch[1] = [1.0, 2.0, 3.0];
        h.stretch[2 * 2] = [4.0, 5.0, 6.0];
        let faces = faces_of(&[(1, 6), (2, 6)], &[0.0; 2], 2, 4).0;
        assert_eq!(faces, [key(1, 1), key(2, 1), key(6, 0)]);
        let next = ContactHistory::build(&faces, 2, 2, &h, 2);
        assert_eq!(next.stretch[1], [1.0, 2.0, 3.0]);
        // Segment 6's points against chain 0 are kept too; segment 2's new.
        assert_eq!(next.stretch[2 * 2], [4.0, 5.0, 6.0]);
        assert_eq!(next.stretch[2], [0.0; 3]);
        // Every key is owned by chain 0 here.
        assert_eq!(next.slots(0..1), 0..next.stretch.len());
        assert_eq!(next.slots(1..2), next.stretch.len()..next.stretch.len());
    }
}
