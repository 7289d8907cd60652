//! Capsule geometry of the chain model (docs/chains.md §3): the distance
//! between two segments (for the neighbour search), and the line contact
//! between two capsules and between a capsule and the bar, integrated
//! along the segments so that the force of two side-by-side filaments is a
//! force per unit length that does not jump as their nodes slide past
//! each other.

use crate::math::Real;

/// A 3D vector as the hot loop uses it.
pub type V3 = [Real; 3];

/// a − b.
#[inline(always)]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// a + s b.
#[inline(always)]
pub fn add_scaled(a: V3, s: Real, b: V3) -> V3 {
    [a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]]
}

/// a · b.
#[inline(always)]
pub fn dot(a: V3, b: V3) -> Real {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The smallest distance between the segments p0–p1 and q0–q1 (Ericson,
/// Real-Time Collision Detection §5.1.9; degenerate and parallel segments
/// included). Used only to decide which pairs the neighbour list keeps.
pub fn segment_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> Real {
    let d1 = sub(p1, p0);
    let d2 = sub(q1, q0);
    let r = sub(p0, q0);
    let a = dot(d1, d1);
    let e = dot(d2, d2);
    let f = dot(d2, r);
    let eps = 1e-30;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = dot(d1, r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let cp = add_scaled(p0, s, d1);
    let cq = add_scaled(q0, t, d2);
    let d = sub(cp, cq);
    dot(d, d).sqrt()
}

/// One quadrature point of a line contact: the point at `s` along the
/// first segment touches the second segment's axis at `t`, with unit
/// normal `n` (from the second towards the first) and overlap `overlap`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinePoint {
    /// Where along the first segment (0 at its first node).
    pub s: Real,
    /// Where along the second segment's axis.
    pub t: Real,
    /// Unit normal from the second axis to the first's point.
    pub n: V3,
    /// Overlap: the sum of the radii minus the distance, m (> 0).
    pub overlap: Real,
}

impl LinePoint {
    /// The point at `s` meeting the other axis at `t`, `r` (squared
    /// length `d2` > 0) from it, for contact distance `reach`.
    #[inline(always)]
    fn at(s: Real, t: Real, r: V3, d2: Real, reach: Real) -> Self {
        let d = d2.sqrt();
        let inv = 1.0 / d;
        Self {
            s,
            t,
            n: [r[0] * inv, r[1] * inv, r[2] * inv],
            overlap: reach - d,
        }
    }
}

/// The point at `s` along p0–p1 against the axis q0–q1 of a capsule, with
/// contact distance `reach` (the sum of the radii): `Some` where the point
/// projects inside the second segment (0 ≤ t < 1: each point of a chain
/// belongs to exactly one segment of the other chain, so a straight
/// neighbour chain is counted once, whichever of its segments faces the
/// point) and lies closer than `reach`.
#[inline(always)]
pub fn line_point(p0: V3, p1: V3, q0: V3, q1: V3, s: Real, reach: Real) -> Option<LinePoint> {
    let p = add_scaled(p0, s, sub(p1, p0));
    let dq = sub(q1, q0);
    let len2 = dot(dq, dq);
    if len2 <= 0.0 {
        return None;
    }
    let t = dot(sub(p, q0), dq) / len2;
    if !(0.0..1.0).contains(&t) {
        return None;
    }
    let r = sub(p, add_scaled(q0, t, dq));
    let d2 = dot(r, r);
    if d2 >= reach * reach || d2 == 0.0 {
        return None;
    }
    Some(LinePoint::at(s, t, r, d2, reach))
}

/// A neighbour chain's segment q0–q1 as its quadrature points are taken
/// against it ([`chain_point`]): its end nodes, and the nodes before and
/// after it (None at the chain's ends and where the neighbouring segment
/// takes no contacts).
#[derive(Clone, Copy, Debug)]
pub struct ChainSegment {
    q0: V3,
    q1: V3,
    dq: V3,
    len2: Real,
    inv_len2: Real,
    prev: Option<V3>,
    next: Option<V3>,
}

impl ChainSegment {
    /// The segment q0–q1 of a chain, with the nodes `prev` before it and
    /// `next` after it.
    #[inline(always)]
    pub fn new(prev: Option<V3>, q0: V3, q1: V3, next: Option<V3>) -> Self {
        let dq = sub(q1, q0);
        let len2 = dot(dq, dq);
        Self {
            q0,
            q1,
            dq,
            len2,
            inv_len2: if len2 > 0.0 { 1.0 / len2 } else { 0.0 },
            prev,
            next,
        }
    }

    /// Whether a point at distance² `d2` from this segment, `gap` (in u)
    /// from its end, can be nearer the neighbouring segment along `b`:
    /// inside a bend by θ only where gap · l < d tan(θ/2), and tan(θ/2) ≤
    /// sin θ for θ < 90° (squared, so no root; and times l² |b|², so no
    /// division).
    #[inline(always)]
    fn may_be_nearer(&self, b: V3, gap: Real, d2: Real) -> bool {
        let (ab, bb) = (dot(self.dq, b), dot(b, b));
        if ab <= 0.0 {
            return true;
        }
        let scale = self.len2 * bb;
        gap * gap * self.len2 * scale < d2 * (scale - ab * ab)
    }
}

/// Where a point meets a neighbour chain, seen from one of its segments
/// ([`meet`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Meet {
    /// The segment is the point's nearest of the chain, closer than the
    /// contact distance.
    Touch(LinePoint),
    /// The segment before it is at least as near: it takes the point.
    Previous,
    /// The segment after it is nearer: it takes the point.
    Next,
    /// The segment is the point's nearest of the chain and no closer than
    /// the contact distance: the point touches nothing of that chain.
    Apart,
}

/// The point `p` (at `s` along its own segment) against a neighbour
/// chain's `segment`, with contact distance `reach` (the sum of the
/// radii): whether the segment is the point's nearest segment of the chain
/// (ties to the lower one) and touches it, or which neighbour of it is
/// nearer.
///
/// The point thus meets the chain's centre line, a polyline, once: the
/// overlap is a continuous function of the point's position, also where
/// the chain bends (on the wrap) and the point passes the outside of a
/// node, where a segment-by-segment rule (0 ≤ t < 1) would leave a gap,
/// or the inside, where it would count two segments (docs/chains.md §3).
/// Only the two neighbouring segments compete: on a chain whose segments
/// turn by less than 90° no other is nearer.
#[inline(always)]
pub fn meet(p: V3, s: Real, segment: &ChainSegment, reach: Real) -> Meet {
    let ChainSegment {
        q0,
        q1,
        dq,
        len2,
        inv_len2,
        prev,
        next,
    } = *segment;
    if inv_len2 == 0.0 {
        return Meet::Apart;
    }
    let w = sub(p, q0);
    // u |q0q1|², u the point's place along the segment's axis.
    let along = dot(w, dq);
    // Beyond q0 the previous segment is at least as near (q0 is its end):
    // it takes the point.
    if along < 0.0 && prev.is_some() {
        return Meet::Previous;
    }
    // Beyond q1 the next segment is as near (a tie: this one's) where the
    // point lies behind the next segment's start, else nearer.
    let behind_next = next.is_some_and(|q| dot(sub(p, q1), sub(q, q1)) > 0.0);
    if along >= len2 && behind_next {
        return Meet::Next;
    }
    // A neighbour can be nearer only where the point also projects onto
    // it (elsewhere its nearest point is the node it shares with this
    // segment): in the wedge inside a bend.
    let in_bend = behind_next || prev.is_some_and(|q| dot(w, sub(q0, q)) < 0.0);
    if !in_bend {
        // Then this segment is the nearest, and most points are clearly
        // apart: d² |q0q1|² against reach² |q0q1|², without a division
        // (and with a margin, so that the exact test below decides every
        // close call).
        let ww = dot(w, w);
        let d2_len2 = if along < 0.0 {
            ww * len2
        } else if along >= len2 {
            (ww - 2.0 * along + len2) * len2
        } else {
            ww * len2 - along * along
        };
        if d2_len2 > (1.0 + 1e-9) * reach * reach * len2 {
            return Meet::Apart;
        }
    }
    let u = along * inv_len2;
    let t = u.clamp(0.0, 1.0);
    let r = sub(p, add_scaled(q0, t, dq));
    let d2 = dot(r, r);
    if d2 == 0.0 {
        return Meet::Apart;
    }
    // The squared distance from p to the segment a–b.
    let to_segment = |a: V3, b: V3| {
        let d = sub(b, a);
        let l2 = dot(d, d);
        let v = if l2 > 0.0 {
            (dot(sub(p, a), d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let r = sub(p, add_scaled(a, v, d));
        dot(r, r)
    };
    // Inside a bend a neighbour nearer than this segment takes the point
    // (the lower one on a tie: the previous segment wins ties, the next
    // one does not). A neighbour can be nearer only where the point also
    // projects onto it (elsewhere its nearest point is the node it shares
    // with this segment): in the wedge inside the bend.
    if let Some(q) = prev
        && dot(w, sub(q0, q)) < 0.0
        && segment.may_be_nearer(sub(q0, q), u, d2)
        && to_segment(q, q0) <= d2
    {
        return Meet::Previous;
    }
    if let Some(q) = next
        && u < 1.0
        && behind_next
        && segment.may_be_nearer(sub(q, q1), 1.0 - u, d2)
        && to_segment(q1, q) < d2
    {
        return Meet::Next;
    }
    if d2 >= reach * reach {
        return Meet::Apart;
    }
    Meet::Touch(LinePoint::at(s, t, r, d2, reach))
}

/// The point at `s` along p0–p1 against a neighbour chain's `segment`:
/// `Some` where that segment is the point's nearest segment of the chain
/// (ties to the lower one) and the distance is below `reach` ([`meet`]).
#[inline(always)]
pub fn chain_point(
    p0: V3,
    p1: V3,
    s: Real,
    segment: &ChainSegment,
    reach: Real,
) -> Option<LinePoint> {
    match meet(add_scaled(p0, s, sub(p1, p0)), s, segment, reach) {
        Meet::Touch(point) => Some(point),
        _ => None,
    }
}

/// The point at `s` along p0–p1 against a bar, a cylinder of radius
/// `bar_radius` with its axis along x through (y, z) = `axis` (the
/// spreader bar's: (−R, 0), docs/chains.md §1), for a capsule of radius
/// `radius`: the outward normal (0, n_y, n_z) and the overlap, where it
/// touches.
#[inline(always)]
pub fn bar_point(
    p0: V3,
    p1: V3,
    s: Real,
    radius: Real,
    axis: [Real; 2],
    bar_radius: Real,
) -> Option<(V3, Real)> {
    let p = add_scaled(p0, s, sub(p1, p0));
    let (ry, rz) = (p[1] - axis[0], p[2] - axis[1]);
    let reach = radius + bar_radius;
    let d2 = ry * ry + rz * rz;
    if d2 >= reach * reach || d2 == 0.0 {
        return None;
    }
    let d = d2.sqrt();
    Some(([0.0, ry / d, rz / d], reach - d))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the minimum over a fine grid of both parameters.
    fn sampled_distance(p0: V3, p1: V3, q0: V3, q1: V3) -> Real {
        let n = 400;
        let mut best = Real::INFINITY;
        for i in 0..=n {
            let p = add_scaled(p0, i as Real / n as Real, sub(p1, p0));
            for j in 0..=n {
                let q = add_scaled(q0, j as Real / n as Real, sub(q1, q0));
                best = best.min(dot(sub(p, q), sub(p, q)).sqrt());
            }
        }
        best
    }

    #[test]
    fn segment_distance_matches_brute_force_in_every_configuration() {
        let cases: [[V3; 4]; 6] = [
            // Crossing at right angles, 1 apart.
            [[-1., 0., 0.], [1., 0., 0.], [0., -1., 1.], [0., 1., 1.]],
            // Parallel, overlapping along their length.
            [[0., 0., 0.], [2., 0., 0.], [1., 0.5, 0.], [3., 0.5, 0.]],
            // Parallel, end to end with a gap.
            [[0., 0., 0.], [1., 0., 0.], [2., 0., 0.], [3., 0., 0.]],
            // Skew, closest points at the ends.
            [[0., 0., 0.], [1., 0., 0.], [2., 1., 0.5], [3., 2., 0.3]],
            // A degenerate segment (a point).
            [[0.5, 0.3, 0.], [0.5, 0.3, 0.], [0., 0., 0.], [1., 0., 0.]],
            // Nearly parallel.
            [
                [0., 0., 0.],
                [1., 0., 0.],
                [0.2, 0.1, 0.],
                [1.2, 0.1000001, 0.],
            ],
        ];
        for [p0, p1, q0, q1] in cases {
            let exact = segment_distance(p0, p1, q0, q1);
            let sampled = sampled_distance(p0, p1, q0, q1);
            assert!(
                exact <= sampled + 1e-12 && sampled - exact < 1e-4,
                "{exact} vs sampled {sampled} for {p0:?}{p1:?} {q0:?}{q1:?}"
            );
        }
    }

    #[test]
    fn a_point_counts_against_exactly_one_segment_of_a_straight_chain() {
        // A straight chain along z with nodes at 0, 1, 2; points of a
        // parallel chain 0.5 away at every z in [0, 2) meet exactly one of
        // its two segments, the node at z = 1 included.
        let chain = [[0., 0., 0.], [0., 0., 1.], [0., 0., 2.]];
        for k in 0..200 {
            let z = k as Real / 100.0;
            let (p0, p1) = ([0.5, 0., z], [0.5, 0., z + 1.0]);
            let hits = (0..2)
                .filter(|&m| line_point(p0, p1, chain[m], chain[m + 1], 0.0, 1.0).is_some())
                .count();
            assert_eq!(hits, 1, "z = {z}");
            let lp = (0..2)
                .find_map(|m| line_point(p0, p1, chain[m], chain[m + 1], 0.0, 1.0))
                .expect("one hit");
            assert!((lp.overlap - 0.5).abs() < 1e-15 && (lp.n[0] - 1.0).abs() < 1e-15);
        }
    }

    /// Points of a chain beside a bent one (a kink of 0.2 rad at the
    /// middle node) meet exactly one of its segments, the nearest, with
    /// the overlap of the distance to its centre line: continuous across
    /// the outside of the kink (where t-clipping leaves a gap) and the
    /// inside (where it counts twice).
    #[test]
    fn a_point_meets_a_bent_chain_once_at_its_distance_from_the_centre_line() {
        let bend: Real = 0.2;
        let chain = [[0., 0., -1.], [0., 0., 0.], [0., bend.sin(), bend.cos()]];
        let seg = |m: usize| [chain[m], chain[m + 1]];
        let centre_line_distance = |p: V3| {
            (0..2)
                .map(|m| {
                    let [a, b] = seg(m);
                    let d = sub(b, a);
                    let v = (dot(sub(p, a), d) / dot(d, d)).clamp(0.0, 1.0);
                    let r = sub(p, add_scaled(a, v, d));
                    dot(r, r).sqrt()
                })
                .fold(Real::INFINITY, Real::min)
        };
        for side in [-0.3, 0.3] {
            let mut last: Option<Real> = None;
            for k in 0..=400 {
                // Points on a line beside the chain, y = side, past the kink.
                let z = -0.8 + k as Real * 0.004;
                let p = [0.0, side, z];
                let first = ChainSegment::new(None, chain[0], chain[1], Some(chain[2]));
                let second = ChainSegment::new(Some(chain[0]), chain[1], chain[2], None);
                let hits: Vec<LinePoint> = [
                    chain_point(p, p, 0.0, &first, 1.0),
                    chain_point(p, p, 0.0, &second, 1.0),
                ]
                .into_iter()
                .flatten()
                .collect();
                assert_eq!(hits.len(), 1, "side {side}, z = {z}");
                let overlap = hits[0].overlap;
                let expected = 1.0 - centre_line_distance(p);
                assert!(
                    (overlap - expected).abs() < 1e-12,
                    "z = {z}: {overlap} vs {expected}"
                );
                if let Some(l) = last {
                    assert!((overlap - l).abs() < 0.01, "a jump at z = {z}");
                }
                last = Some(overlap);
            }
        }
        // The segment-by-segment rule has a gap outside the kink.
        let p = [0.0, -0.3, 0.03];
        let clipped = (0..2)
            .filter(|&m| line_point(p, p, seg(m)[0], seg(m)[1], 0.0, 1.0).is_some())
            .count();
        assert_eq!(clipped, 0);
    }

    #[test]
    fn the_bar_point_is_radial_from_the_bar_axis() {
        // The top of a bar of radius 3 is y = 0; a capsule of radius 0.1
        // whose axis is at y = 0.05 overlaps by 0.05, pushed straight up.
        let (n, overlap) = bar_point([0., 0.05, -1.], [0., 0.05, 1.], 0.5, 0.1, [-3.0, 0.0], 3.0)
            .expect("touching");
        assert!((overlap - 0.05).abs() < 1e-12 && (n[1] - 1.0).abs() < 1e-12);
        // At 30° round the bar the normal turns with it.
        let (y, z) = (3.05 * (30f64).to_radians().cos() - 3.0, 3.05 * 0.5);
        let (n, overlap) =
            bar_point([0., y, z], [1., y, z], 0.3, 0.1, [-3.0, 0.0], 3.0).expect("touching");
        assert!((overlap - 0.05).abs() < 1e-12);
        assert!((n[2] - 0.5).abs() < 1e-12 && n[0] == 0.0);
        assert!(bar_point([0., 0.2, 0.], [0., 0.2, 1.], 0.0, 0.1, [-3.0, 0.0], 3.0).is_none());
    }
}
