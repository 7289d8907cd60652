//! The chain model's neighbour search (docs/chains.md §4): a Verlet list
//! of segment pairs of different chains, built station by station.
//!
//! Every chain has the same number of nodes, placed at the same fractions
//! of its path, so the k-th segments of all chains lie side by side and a
//! segment can only touch the segments of the same or the next station of
//! the other chains (the chains stretch by ~10⁻⁴, far less than a
//! segment). Each station pair is a 2D cell search over the segments'
//! midpoints seen along the station's mean direction, with cells as wide
//! as the largest contact reach plus the skin and the segments' extents
//! across that direction: the segments of a station run nearly parallel,
//! so these are small and the search linear in the number of segments,
//! however long and steep the coarse segments of the free spans are. A
//! candidate is tested exactly only where the midpoints' distance across
//! the direction, less both extents, leaves it within reach. The pairs kept are those whose segments come closer than the
//! contact reach plus the skin; the list is rebuilt when a node has moved
//! half the skin.
//!
//! The contacts work from the pairs' faces: a segment's quadrature points
//! against one neighbour chain, each point then finding its own nearest
//! segment of that chain (docs/chains.md §3, §4).

use super::capsule::{V3, dot, segment_distance, sub};
use crate::math::Real;

/// A segment's quadrature points against one neighbour chain that one of
/// its listed pairs reaches: the contacts' unit of work. Faces sort by
/// owner, then segment, then the other chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Face {
    /// The lower of the two chains: the chunk of the parallel force pass
    /// that owns this chain evaluates the face.
    pub owner: u32,
    /// The chain of the segment whose points these are.
    pub chain: u32,
    /// That segment's station.
    pub station: u32,
    /// The chain they are taken against.
    pub other: u32,
}

/// The segment pairs that may touch, and what decides a rebuild.
#[derive(Clone, Debug, Default)]
pub struct SegmentList {
    /// Pairs of segment indices (chain · segments + station), the first
    /// of the lower chain, by station.
    pub pairs: Vec<(u32, u32)>,
    /// The pairs' faces, both ways, each once, sorted.
    pub faces: Vec<Face>,
    /// The smallest distance between the centre lines of each face's
    /// pairs of segments at the build, m.
    pub gaps: Vec<Real>,
    /// Node positions at the last build.
    reference: [Vec<Real>; 3],
    /// The skin: extra distance a pair is kept within, m.
    pub skin: Real,
    /// Builds so far.
    pub rebuilds: u64,
    /// The stations whose segments may touch (all when None).
    pub window: Option<std::ops::Range<usize>>,
}

impl SegmentList {
    /// An empty list with skin `skin` (m).
    pub fn new(skin: Real) -> Self {
        Self {
            skin,
            ..Self::default()
        }
    }

    /// The positions of the last build, by component.
    pub fn reference(&self) -> [&[Real]; 3] {
        [&self.reference[0], &self.reference[1], &self.reference[2]]
    }

    /// (skin/2)²: the squared displacement of a node that calls for a rebuild.
    pub fn displacement_limit2(&self) -> Real {
        0.25 * self.skin * self.skin
    }

    /// Whether some node has moved more than half the skin since the last build.
    pub fn needs_rebuild(&self, x: &[Vec<Real>; 3]) -> bool {
        let n = x[0].len();
        if self.reference[0].len() != n {
            return true;
        }
        let limit = self.displacement_limit2();
        (0..n).any(|i| {
            let d: Real = (0..3)
                .map(|c| (x[c][i] - self.reference[c][i]).powi(2))
                .sum();
            d > limit
        })
    }

    /// Build the list for `chains` chains of `stations` nodes each
    /// (node index chain · stations + k), with chain radii `radius`.
    pub fn build(&mut self, x: &[Vec<Real>; 3], chains: usize, stations: usize, radius: &[Real]) {
        let segments = stations.saturating_sub(1);
        let node = |c: usize, k: usize| -> V3 {
            let i = c * stations + k;
            [x[0][i], x[1][i], x[2][i]]
        };
        let a_max = radius.iter().cloned().fold(0.0, Real::max);
        // Every station's segments run nearly parallel: seen along their
        // mean direction they are short, whether on the wrap or on the
        // coarse free spans, however steep.
        let frame = |k: usize| -> [V3; 2] {
            let mut u = [0.0; 3];
            for c in 0..chains {
                let (p, q) = (node(c, k), node(c, k + 1));
                for a in 0..3 {
                    u[a] += q[a] - p[a];
                }
            }
            across(u)
        };
        // A segment seen along the frame's direction: its midpoint and
        // half extent in the plane across it.
        let seen = |c: usize, k: usize, [e1, e2]: &[V3; 2]| -> ([Real; 2], Real) {
            let (p, q) = (node(c, k), node(c, k + 1));
            let m = [
                (p[0] + q[0]) / 2.0,
                (p[1] + q[1]) / 2.0,
                (p[2] + q[2]) / 2.0,
            ];
            let d = sub(q, p);
            let (d1, d2) = (dot(d, *e1), dot(d, *e2));
            ([dot(m, *e1), dot(m, *e2)], 0.5 * (d1 * d1 + d2 * d2).sqrt())
        };
        let window = self.window.clone().unwrap_or(0..segments);
        let window = window.start..window.end.min(segments);
        let skin = self.skin;
        // The pairs of station k with stations k and k + 1.
        let station = |k: usize| -> Vec<((u32, u32), Real)> {
            let mut found = Vec::new();
            let frame = frame(k);
            let here: Vec<([Real; 2], Real)> = (0..chains).map(|c| seen(c, k, &frame)).collect();
            let widest = |s: &[([Real; 2], Real)]| s.iter().map(|x| x.1).fold(0.0, Real::max);
            for k2 in k..(k + 2).min(window.end) {
                let there: Vec<([Real; 2], Real)> = if k2 == k {
                    here.clone()
                } else {
                    (0..chains).map(|c| seen(c, k2, &frame)).collect()
                };
                // No pair within reach is more than a cell apart.
                let h = 2.0 * a_max + skin + widest(&here) + widest(&there);
                let grid = Grid::new(&there, h);
                for a in 0..chains {
                    let (ma, ea) = here[a];
                    let (ia, ja) = grid.cell(ma);
                    let (p0, p1) = (node(a, k), node(a, k + 1));
                    for di in -1..=1 {
                        for dj in -1..=1 {
                            for &b in grid.get(ia + di, ja + dj) {
                                let b = b as usize;
                                if b == a || (k2 == k && b < a) {
                                    continue;
                                }
                                let reach = radius[a] + radius[b] + skin;
                                // No two points of the segments are nearer
                                // than their midpoints' distance across the
                                // frame less both half extents.
                                let (mb, eb) = there[b];
                                let lateral = reach + ea + eb;
                                let (dx, dy) = (ma[0] - mb[0], ma[1] - mb[1]);
                                if dx * dx + dy * dy >= lateral * lateral {
                                    continue;
                                }
                                let d = segment_distance(p0, p1, node(b, k2), node(b, k2 + 1));
                                if d < reach {
                                    // The lower chain first: a chunk of
                                    // chains then only reaches higher ones.
                                    let (sa, sb) = (a * segments + k, b * segments + k2);
                                    let pair = if a < b {
                                        (sa as u32, sb as u32)
                                    } else {
                                        (sb as u32, sa as u32)
                                    };
                                    found.push((pair, d));
                                }
                            }
                        }
                    }
                }
            }
            found
        };
        // Blocks of stations in parallel, joined in station order.
        let blocks = 8.min(window.len().max(1));
        let bounds: Vec<std::ops::Range<usize>> = (0..blocks)
            .map(|b| {
                window.start + b * window.len() / blocks
                    ..window.start + (b + 1) * window.len() / blocks
            })
            .collect();
        let parts = crate::parallel::map_items(bounds, |r| r.flat_map(station).collect::<Vec<_>>());
        // In station order, and within a station by chain and cell: the
        // same order on any number of threads (the hash map is only looked
        // into, never walked).
        let distances: Vec<Real>;
        (self.pairs, distances) = parts.into_iter().flatten().unzip();
        (self.faces, self.gaps) = faces_of(&self.pairs, &distances, chains, segments);
        self.reference = x.clone();
        self.rebuilds += 1;
    }
}

/// Points of a plane binned into square cells at least `h` wide, in
/// compressed rows: every point within h of a point lies in its cell or
/// one of the eight around it. Each cell lists its points in index order.
struct Grid {
    origin: [Real; 2],
    h: Real,
    size: [i64; 2],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    /// The grid of the points `points` (the first of each entry), cells at
    /// least `h` wide: wider where the points are sparse, so that there
    /// are about four cells a point at most.
    fn new(points: &[([Real; 2], Real)], h: Real) -> Self {
        let (mut lo, mut hi) = ([Real::INFINITY; 2], [Real::NEG_INFINITY; 2]);
        for (m, _) in points {
            for a in 0..2 {
                lo[a] = lo[a].min(m[a]);
                hi[a] = hi[a].max(m[a]);
            }
        }
        if points.is_empty() {
            (lo, hi) = ([0.0; 2], [0.0; 2]);
        }
        let n = points.len().max(1) as Real;
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        // (And at most 4 n + 16 cells along either side.)
        let h = h
            .max((area / (4.0 * n)).sqrt())
            .max((hi[0] - lo[0]) / (4.0 * n + 16.0))
            .max((hi[1] - lo[1]) / (4.0 * n + 16.0));
        let size = [0, 1].map(|a| ((hi[a] - lo[a]) / h).floor() as i64 + 1);
        let mut grid = Self {
            origin: lo,
            h,
            size,
            start: vec![0; (size[0] * size[1]) as usize + 1],
            items: vec![0; points.len()],
        };
        let index: Vec<usize> = points
            .iter()
            .map(|(m, _)| {
                let (i, j) = grid.cell(*m);
                (i * size[1] + j) as usize
            })
            .collect();
        for &c in &index {
            grid.start[c + 1] += 1;
        }
        for c in 0..grid.start.len() - 1 {
            grid.start[c + 1] += grid.start[c];
        }
        let mut next = grid.start.clone();
        for (p, &c) in index.iter().enumerate() {
            grid.items[next[c] as usize] = p as u32;
            next[c] += 1;
        }
        grid
    }

    /// The cell of `m` (outside the grid for points beyond the binned ones).
    fn cell(&self, m: [Real; 2]) -> (i64, i64) {
        let at = |a: usize| ((m[a] - self.origin[a]) / self.h).floor() as i64;
        (at(0), at(1))
    }

    /// The points of cell (i, j), none outside the grid.
    fn get(&self, i: i64, j: i64) -> &[u32] {
        if !(0..self.size[0]).contains(&i) || !(0..self.size[1]).contains(&j) {
            return &[];
        }
        let c = (i * self.size[1] + j) as usize;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// Two unit vectors across `u` (≠ 0), at right angles to it and each other.
fn across(u: V3) -> [V3; 2] {
    let n = dot(u, u).sqrt();
    if n == 0.0 {
        return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    }
    let u = u.map(|c| c / n);
    // Start from the axis least along u.
    let a = (0..3)
        .min_by(|&i, &j| u[i].abs().total_cmp(&u[j].abs()))
        .unwrap_or(0);
    let mut e = [0.0; 3];
    e[a] = 1.0;
    let e1 = sub(e, u.map(|c| c * u[a]));
    let l = dot(e1, e1).sqrt();
    let e1 = e1.map(|c| c / l);
    let e2 = [
        u[1] * e1[2] - u[2] * e1[1],
        u[2] * e1[0] - u[0] * e1[2],
        u[0] * e1[1] - u[1] * e1[0],
    ];
    [e1, e2]
}

/// The faces of `pairs` (of `chains` chains of `segments` segments), whose
/// segments lie `distances` apart: each pair's first segment against the
/// second's chain and the other way, each face once, sorted; and each
/// face's smallest distance.
pub fn faces_of(
    pairs: &[(u32, u32)],
    distances: &[Real],
    chains: usize,
    segments: usize,
) -> (Vec<Face>, Vec<Real>) {
    use rayon::prelude::*;
    let n = segments as u32;
    // Bucketed by owner (the pair's first chain), then each owner's sorted.
    let mut start = vec![0usize; chains + 1];
    for &(sa, _) in pairs {
        start[(sa / n) as usize + 1] += 2;
    }
    for c in 0..chains {
        start[c + 1] += start[c];
    }
    let unset = Face {
        owner: u32::MAX,
        chain: 0,
        station: 0,
        other: 0,
    };
    let mut faces = vec![(unset, 0.0); 2 * pairs.len()];
    let mut next = start.clone();
    for (&(sa, sb), &d) in pairs.iter().zip(distances) {
        let (ca, cb) = (sa / n, sb / n);
        let at = &mut next[ca as usize];
        faces[*at] = (
            Face {
                owner: ca,
                chain: ca,
                station: sa % n,
                other: cb,
            },
            d,
        );
        faces[*at + 1] = (
            Face {
                owner: ca,
                chain: cb,
                station: sb % n,
                other: ca,
            },
            d,
        );
        *at += 2;
    }
    let mut runs = Vec::with_capacity(chains);
    let mut rest = faces.as_mut_slice();
    for c in 0..chains {
        let (run, tail) = rest.split_at_mut(start[c + 1] - start[c]);
        runs.push(run);
        rest = tail;
    }
    // (The owner is the run's: a face sorts by the rest of it.)
    let key = |f: &Face| (f.chain as u128) << 64 | (f.station as u128) << 32 | f.other as u128;
    runs.into_par_iter()
        .for_each(|run| run.sort_unstable_by_key(|f| key(&f.0)));
    // Each face once, with its nearest pair's distance.
    faces.dedup_by(|later, kept| {
        let same = later.0 == kept.0;
        if same {
            kept.1 = kept.1.min(later.1);
        }
        same
    });
    faces.into_iter().unzip()
}

/// The largest distance a node has moved from `reference` to `x`.
pub fn drift(x: &[Vec<Real>; 3], reference: [&[Real]; 3]) -> Real {
    let mut most: Real = 0.0;
    for i in 0..x[0].len() {
        let d: Real = (0..3).map(|c| (x[c][i] - reference[c][i]).powi(2)).sum();
        most = most.max(d);
    }
    most.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `chains` straight chains along z of `stations` nodes, laterally at
    /// `xs`, with a small random wobble.
    fn straight(xs: &[Real], stations: usize) -> [Vec<Real>; 3] {
        let mut x: [Vec<Real>; 3] = Default::default();
        for (c, &x0) in xs.iter().enumerate() {
            for k in 0..stations {
                let wobble = ((c * 31 + k * 17) % 7) as Real * 1e-3;
                x[0].push(x0 + wobble);
                x[1].push(0.3 * wobble);
                // Graded stations: longer segments towards the ends.
                let z = (k as Real - (stations / 2) as Real).powi(3) * 0.01;
                x[2].push(z);
            }
        }
        x
    }

    #[test]
    fn the_list_holds_exactly_the_pairs_a_brute_force_search_finds() {
        let xs: Vec<Real> = (0..30).map(|c| (c as Real * 0.37) % 3.0).collect();
        let stations = 12;
        let x = straight(&xs, stations);
        let radius = vec![0.2; xs.len()];
        let mut list = SegmentList::new(0.1);
        list.build(&x, xs.len(), stations, &radius);
        let segments = stations - 1;
        let node = |c: usize, k: usize| {
            let i = c * stations + k;
            [x[0][i], x[1][i], x[2][i]]
        };
        let mut brute = Vec::new();
        for a in 0..xs.len() {
            for b in 0..xs.len() {
                if a == b {
                    continue;
                }
                for k in 0..segments {
                    for k2 in k..(k + 2).min(segments) {
                        if k2 == k && b < a {
                            continue;
                        }
                        let d = segment_distance(
                            node(a, k),
                            node(a, k + 1),
                            node(b, k2),
                            node(b, k2 + 1),
                        );
                        if d < 0.5 {
                            let (sa, sb) = ((a * segments + k) as u32, (b * segments + k2) as u32);
                            brute.push(if a < b { (sa, sb) } else { (sb, sa) });
                        }
                    }
                }
            }
        }
        brute.sort_unstable();
        assert!(!brute.is_empty());
        let mut pairs = list.pairs.clone();
        pairs.sort_unstable();
        assert_eq!(pairs, brute);
    }

    #[test]
    fn a_rebuild_is_due_after_half_the_skin() {
        let mut x = straight(&[0.0, 1.0], 5);
        let mut list = SegmentList::new(0.1);
        list.build(&x, 2, 5, &[0.2, 0.2]);
        x[1][3] += 0.049;
        assert!(!list.needs_rebuild(&x));
        x[1][3] += 0.002;
        assert!(list.needs_rebuild(&x));
    }
}
