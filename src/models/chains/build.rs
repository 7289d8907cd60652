//! Where the chains start (docs/chains.md §1): each chain runs from its
//! notch in the left side bar, straight to where it meets the first bar
//! tangentially, round every bar of the line at its own offset from the
//! tow's centre line and straight between them ([`crate::geometry::line`]),
//! and on to its notch in the right side bar. Its nodes sit at the
//! stations of a graded division of the tow's centre line: fine over every
//! wrap and a margin on both sides, growing geometrically to the coarse
//! length on the free spans. Every chain has the same stations, so the
//! k-th segments of all chains lie side by side (what the neighbour
//! search relies on).

use std::f64::consts::PI;

use crate::geometry::BarGeometry;
use crate::geometry::line::{Line, Taut, locate};
use crate::math::Real;

/// How the chains are cut into segments along the bar's centre line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grading {
    /// Segment length over the wrap and the margin, m.
    pub fine: Real,
    /// Longest segment on the free spans, m.
    pub coarse: Real,
    /// Ratio of one segment's length to the next one's, from fine to coarse.
    pub growth: Real,
    /// Length beyond each end of the wrap that stays fine, m.
    pub margin: Real,
}

/// Arc lengths from a wrap's middle out to `length`: fine up to
/// `fine_end`, then growing by the grading's ratio to its coarse length;
/// the last one is `length` (no sliver before it).
fn march(length: Real, fine_end: Real, grading: &Grading) -> Vec<Real> {
    let fine_end = fine_end.min(length);
    let mut out = vec![0.0];
    let mut at = 0.0;
    let mut step = grading.fine;
    while at < length - 1e-12 * length {
        if at + 0.5 * step >= fine_end {
            step = (step * grading.growth).min(grading.coarse);
        }
        let mut next = at + step;
        if length - next < 0.5 * step {
            next = length;
        }
        out.push(next.min(length));
        at = next;
    }
    out
}

/// One chain's path: its place over the bars (lateral, and its offset
/// from the tow's reference line along the line's up normal) and its
/// notches' offsets (x, y) from the clamp bundle's centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainPath {
    /// Lateral position over the bars, m.
    pub x: Real,
    /// Offset of the chain's axis from the reference line over the bars,
    /// m: over the thesis's one bar its height above the bar's top (at
    /// least its radius).
    pub height: Real,
    /// (x, y) offset of the left notch from the clamp centroid, m.
    pub left: [Real; 2],
    /// (x, y) offset of the right notch, m.
    pub right: [Real; 2],
}

impl ChainPath {
    /// This path with its offsets from the tow's centre line turned by
    /// `angle` counter-clockwise in the (x, y) cross-section: over the bar
    /// about `centre` (x, height), raised by `lift`, and at the notches
    /// about the clamp's centroid.
    pub fn turned(&self, centre: [Real; 2], lift: Real, angle: Real) -> Self {
        let (sin, cos) = angle.sin_cos();
        let turn = |o: [Real; 2]| [cos * o[0] - sin * o[1], sin * o[0] + cos * o[1]];
        let top = turn([self.x - centre[0], self.height - centre[1]]);
        Self {
            x: centre[0] + top[0],
            height: centre[1] + lift + top[1],
            left: turn(self.left),
            right: turn(self.right),
        }
    }
}

/// The chains' layout along a line of bars: the line and the tow's
/// reference line along it, the path of a chain whose offset is the
/// `datum`: it clears every bar by its `clearance` and runs into the
/// notches' centroids (the bundle's centre line where the datum is the
/// chains' mean offset; over the thesis's bar a chain's offset is its
/// height above it).
#[derive(Clone, Debug, PartialEq)]
pub struct Layout {
    /// The bars and the notches.
    pub line: Line,
    /// g_k: how far the reference line runs off bar k's surface, m.
    pub clearance: Vec<Real>,
    /// The offset of the reference line, m.
    pub datum: Real,
    /// The reference line.
    reference: Taut,
    /// Its pieces' lengths, m.
    lengths: Vec<Real>,
}

impl Layout {
    /// The layout with the reference line of offset `datum` `clearance`
    /// off every bar.
    pub fn new(line: &Line, clearance: Vec<Real>, datum: Real) -> Self {
        let reference = line.taut(line.notches, &Self::radii(line, &clearance, 0.0));
        Self {
            line: line.clone(),
            lengths: reference.lengths(),
            reference,
            clearance,
            datum,
        }
    }

    /// The thesis's rig at `g`: its one bar, the chains' offsets their
    /// heights over it, the reference line on the bar.
    pub fn rig(g: &BarGeometry) -> Self {
        Self::new(&Line::from_bar(g), vec![0.0], 0.0)
    }

    /// The signed radius round every bar of a path `offset` off the
    /// reference line.
    fn radii(line: &Line, clearance: &[Real], offset: Real) -> Vec<Real> {
        line.bars
            .iter()
            .zip(clearance)
            .map(|(b, g)| b.side.sign() * (b.radius + g) + offset)
            .collect()
    }

    /// The reference line's length from notch to notch, m.
    pub fn length(&self) -> Real {
        self.lengths.iter().sum()
    }

    /// The reference line's wraps round the bars, rad.
    pub fn wraps(&self) -> Vec<Real> {
        self.reference.wraps()
    }

    /// The arc length of every wrap's middle along the reference line, m.
    pub fn wrap_middles(&self) -> Vec<Real> {
        let mut at = 0.0;
        let mut out = Vec::new();
        for (p, l) in self.lengths.iter().enumerate() {
            if p % 2 == 1 {
                out.push(at + 0.5 * l);
            }
            at += l;
        }
        out
    }

    /// The graded division of the reference line: the arc length of every
    /// station from the left notch. Each wrap's middle is a station, the
    /// division symmetric about it up to half way to the next wrap (or to
    /// the notch).
    pub fn stations(&self, grading: &Grading) -> Vec<Real> {
        let middles = self.wrap_middles();
        let half: Vec<Real> = (0..middles.len())
            .map(|k| 0.5 * self.lengths[2 * k + 1] + grading.margin)
            .collect();
        let last = middles.len() - 1;
        let mut out: Vec<Real> = march(middles[0], half[0], grading)
            .iter()
            .rev()
            .map(|s| middles[0] - s)
            .collect();
        out[0] = 0.0;
        for k in 0..last {
            let gap = 0.5 * (middles[k + 1] - middles[k]);
            let from = march(gap, half[k], grading);
            let to = march(gap, half[k + 1], grading);
            out.extend(from.iter().skip(1).map(|s| middles[k] + s));
            out.extend(to.iter().rev().skip(1).map(|s| middles[k + 1] - s));
        }
        let tail = self.length() - middles[last];
        out.extend(
            march(tail, half[last], grading)
                .iter()
                .skip(1)
                .map(|s| middles[last] + s),
        );
        out
    }

    /// The node of a chain on `path` at arc length `sigma` of the
    /// reference line: (x, y, z). Its piece of the line is the reference
    /// line's piece there, at the same fraction; its lateral place goes
    /// straight from each notch to its place over the bars.
    pub fn node(&self, path: &ChainPath, sigma: Real) -> [Real; 3] {
        self.nodes(path, &[sigma])[0]
    }

    /// The nodes of a chain on `path` at the `stations`.
    pub fn nodes(&self, path: &ChainPath, stations: &[Real]) -> Vec<[Real; 3]> {
        let [l, r] = self.line.notches;
        let ends = [[l[0], l[1] + path.left[1]], [r[0], r[1] + path.right[1]]];
        let radii = Self::radii(&self.line, &self.clearance, path.height - self.datum);
        let taut = self.line.taut(ends, &radii);
        let pieces = self.lengths.len();
        stations
            .iter()
            .map(|&sigma| {
                let (piece, u) = locate(&self.lengths, sigma);
                let x = if piece == 0 {
                    path.left[0] + u * (path.x - path.left[0])
                } else if piece == pieces - 1 {
                    path.x + u * (path.right[0] - path.x)
                } else {
                    path.x
                };
                let [z, y] = taut.point(piece, u);
                [x, y, z]
            })
            .collect()
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::MM;

    fn geometry() -> BarGeometry {
        BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).expect("geometry")
    }

    /// The T300 tow's grading (50 µm to 2 mm by 1.2) with a margin.
    fn grading(margin: Real) -> Grading {
        Grading {
            margin,
            ..TowSpec::t300(geometry(), 1).grading
        }
    }

    #[test]
    fn the_stations_are_fine_over_the_wrap_and_graded_to_coarse() {
        let g = geometry();
        let grading = grading(1.0 * MM);
        let s = Layout::rig(&g).stations(&grading);
        let l0 = 2.0 * (g.free_length + g.beta * g.bar_radius);
        assert!(s[0] == 0.0 && (s[s.len() - 1] - l0).abs() < 1e-12);
        let lengths: Vec<Real> = s.windows(2).map(|w| w[1] - w[0]).collect();
        // Symmetric about the top, which is a station.
        assert_eq!(s.len() % 2, 1);
        assert!((s[s.len() / 2] - l0 / 2.0).abs() < 1e-12);
        for (a, b) in lengths.iter().zip(lengths.iter().rev()) {
            assert!((a - b).abs() < 1e-12);
        }
        // Fine over the wrap and margin, never longer than coarse, never
        // growing faster than the ratio (but the last, trimmed segment).
        let fine_half = g.beta * g.bar_radius + grading.margin;
        for (k, l) in lengths.iter().enumerate() {
            let mid = 0.5 * (s[k] + s[k + 1]) - l0 / 2.0;
            if mid.abs() < fine_half - grading.fine {
                assert!((l - grading.fine).abs() < 1e-12, "{k}: {l}");
            }
            assert!(*l <= 1.5 * grading.coarse + 1e-12);
        }
        for w in lengths[lengths.len() / 2..lengths.len() - 1].windows(2) {
            assert!(w[1] <= w[0] * 1.2 + 1e-12 || w[1] < w[0]);
        }
    }

    /// A twisted tow before any relaxation: every chain's offset from
    /// the tow's centre line (the chains' centroid at each station), seen
    /// in the cross-section normal to the centre line, turns at the set
    /// rate 2π t along it, through the free spans and over the wrap, and
    /// the top cross-section is the untwisted one, raised.
    #[test]
    fn a_twisted_chain_winds_round_the_centre_line_at_the_set_rate() {
        let twist = 30.4;
        let mut spec = TowSpec::t300(geometry(), 60);
        let plain = spec.build();
        spec.twist = twist;
        let tow = spec.build();
        let n = tow.chains;
        // The tow's stations along its centre line.
        let s: Vec<Real> = std::iter::once(0.0)
            .chain(tow.rest_length.iter().scan(0.0, |at, l| {
                *at += l;
                Some(*at)
            }))
            .collect();
        let count = s.len();
        let l0: Real = s[count - 1];
        let top = count / 2;
        // Over the top the untwisted cross-section, raised so that every
        // chain clears the bar when turned.
        let lift = tow.x[1][tow.node(0, top)] - plain.x[1][plain.node(0, top)];
        assert!(lift > 0.0 && lift < 2.0 * spec.radius(), "raised {lift}");
        for c in 0..n {
            let i = tow.node(c, top);
            let (p, q) = (tow.position(i), plain.position(i));
            assert!(
                p[0] == q[0] && (p[1] - q[1] - lift).abs() < 1e-15,
                "chain {c} at the top"
            );
        }
        let centre = |k: usize| -> [Real; 3] {
            std::array::from_fn(|a| {
                (0..n).map(|c| tow.x[a][tow.node(c, k)]).sum::<Real>() / n as Real
            })
        };
        let a = spec.radius();
        let cy = (0..n).map(|c| plain.x[1][plain.node(c, top)]).sum::<Real>() / n as Real;
        let mut checked = 0;
        let mut worst: Real = 0.0;
        for c in 0..n {
            let i = plain.node(c, top);
            let offset = (plain.x[0][i] - centre(top)[0]).hypot(plain.x[1][i] - cy);
            // Chains well off the axis.
            if offset < 3.0 * a {
                continue;
            }
            checked += 1;
            let mut last: Option<Real> = None;
            let mut turn0 = 0.0;
            for k in 1..count - 1 {
                let (before, here, after) = (centre(k - 1), centre(k), centre(k + 1));
                let d: [Real; 3] = std::array::from_fn(|a| after[a] - before[a]);
                let len = (d[1] * d[1] + d[2] * d[2]).sqrt();
                // The normal of the centre line in the y–z plane, away from the bar.
                let up = [0.0, d[2] / len, -d[1] / len];
                let j = tow.node(c, k);
                let o: [Real; 3] = std::array::from_fn(|a| tow.x[a][j] - here[a]);
                let mut angle = (o[1] * up[1] + o[2] * up[2]).atan2(o[0]);
                if let Some(l) = last {
                    angle += (2.0 * PI) * ((l - angle) / (2.0 * PI)).round();
                }
                last = Some(angle);
                let expected = 2.0 * PI * twist * (s[k] - 0.5 * l0);
                if k == 1 {
                    turn0 = angle - expected;
                }
                worst = worst.max((angle - expected - turn0).abs());
            }
        }
        assert!(checked >= 30, "{checked} chains checked");
        assert!(worst < 0.01, "the turn is off by {worst} rad");
    }

    /// A five-pin line, pins below and above the tow in turn.
    fn five_pins() -> Line {
        use crate::geometry::line::{BarSide, LineBar};
        let pin = |z: Real, apex: Real, side: BarSide| LineBar {
            axis: [z * MM, (apex - side.sign() * 2.0) * MM],
            radius: 2.0 * MM,
            side,
        };
        Line {
            notches: [[-96.2 * MM, 0.0], [96.2 * MM, 0.0]],
            bars: vec![
                pin(-40.0, 6.0, BarSide::Below),
                pin(-20.0, 0.0, BarSide::Above),
                pin(0.0, 6.0, BarSide::Below),
                pin(20.0, 0.0, BarSide::Above),
                pin(40.0, 6.0, BarSide::Below),
            ],
        }
    }

    /// Along a line of pins on both sides of the tow every chain of the
    /// bundle starts clear of every pin, the chains nearest a pin touch it,
    /// each ends in its notch, and the stations are fine over every wrap.
    #[test]
    fn chains_laid_along_a_line_clear_every_bar_and_end_in_their_notches() {
        let line = five_pins();
        line.check().unwrap();
        let g = geometry();
        let mut spec = TowSpec::t300(g, 40);
        spec.line = line.clone();
        let tow = spec.build();
        let a = spec.radius();
        for b in &line.bars {
            let mut nearest = Real::INFINITY;
            for c in 0..tow.chains {
                for k in 0..tow.stations {
                    let p = tow.position(tow.node(c, k));
                    let gap = (p[2] - b.axis[0]).hypot(p[1] - b.axis[1]) - b.radius - a;
                    assert!(gap > -1e-12, "chain {c} node {k} in a pin by {gap}");
                    nearest = nearest.min(gap);
                }
            }
            assert!(nearest < 1e-9, "no chain touches the pin at {:?}", b.axis);
        }
        // The bundle's sites at the notches (the notches at y = 0).
        let bundle = crate::tow::hex_bundle(&vec![a; tow.chains]);
        let n = tow.chains as Real;
        let cy = bundle.iter().map(|b| b.y).sum::<Real>() / n;
        for c in 0..tow.chains {
            let site = bundle[tow.filament[c]];
            for (k, z) in [(0, -96.2 * MM), (tow.stations - 1, 96.2 * MM)] {
                let p = tow.position(tow.node(c, k));
                assert!((p[2] - z).abs() < 1e-12 && (p[1] - (site.y - cy)).abs() < 1e-12);
            }
        }
        // Fine over each pin's wrap: the segments crossing every apex are
        // the fine length.
        for b in &line.bars {
            let k = (0..tow.stations - 1)
                .find(|&k| tow.x[2][tow.node(0, k + 1)] >= b.axis[0])
                .unwrap();
            assert!((tow.rest_length[k] - spec.grading.fine).abs() < 1e-12);
        }
        let lengths: Vec<Real> = tow.rest_length.clone();
        assert!(
            lengths
                .iter()
                .all(|&l| l <= 1.5 * spec.grading.coarse + 1e-12)
        );
    }

    #[test]
    fn a_centre_chain_follows_the_bar_and_ends_at_the_clamps() {
        let g = geometry();
        let grading = grading(0.5 * MM);
        let s = Layout::rig(&g).stations(&grading);
        let path = ChainPath {
            x: 0.0,
            height: 0.0,
            left: [0.0, 0.0],
            right: [0.0, 0.0],
        };
        let nodes = Layout::rig(&g).nodes(&path, &s);
        let first = nodes[0];
        let last = nodes[nodes.len() - 1];
        let clamp_y = -g.bar_radius * (1.0 - g.beta.cos()) - g.height;
        assert!((first[2] + g.clamp_distance).abs() < 1e-12 && (first[1] - clamp_y).abs() < 1e-12);
        assert!((last[2] - g.clamp_distance).abs() < 1e-12 && (last[1] - clamp_y).abs() < 1e-12);
        // The top of the bar is the middle station; the wrap nodes lie on the bar.
        let top = nodes[nodes.len() / 2];
        assert!(top[1].abs() < 1e-12 && top[2].abs() < 1e-12);
        for n in &nodes {
            let r = ((n[1] + g.bar_radius).powi(2) + n[2].powi(2)).sqrt();
            assert!(r >= g.bar_radius - 1e-9, "{n:?} inside the bar");
        }
        // The path's length is the centre line's, L_0 = 2(d + βR).
        let length: Real = nodes
            .windows(2)
            .map(|w| {
                (0..3)
                    .map(|c| (w[1][c] - w[0][c]).powi(2))
                    .sum::<Real>()
                    .sqrt()
            })
            .sum();
        let l0 = 2.0 * (g.free_length + g.beta * g.bar_radius);
        assert!((length - l0).abs() < 1e-6 * l0, "{length} vs {l0}");
    }
}

/// A tow of chains over the bar with the 2D model's material, load and
/// bundle (docs/chains.md §1–§5).
#[derive(Clone, Debug, PartialEq)]
pub struct TowSpec {
    /// The setup at this height; along a line of bars, the thesis's rig
    /// with the main bar's radius and wrap (the contact stiffness's scale).
    pub geometry: BarGeometry,
    /// The bars between the notches (the thesis's rig:
    /// `Line::from_bar(&geometry)`).
    pub line: Line,
    /// N, chains.
    pub chains: usize,
    /// n, filaments of the real tow.
    pub filaments: u64,
    /// a_f, the filament radius, m.
    pub filament_radius: Real,
    /// E, Pa.
    pub modulus: Real,
    /// The tension T of the dead weight on each side, N.
    pub tension: Real,
    /// L_e, the extra length of the strain model (docs/model.md §4.7), m;
    /// None: the constant model (T/N per chain).
    pub hanging_length: Option<Real>,
    /// With the strain model: elastic segments ([`super::Axial::Elastic`],
    /// the tension may vary along a chain, as bar friction along the tow
    /// needs) instead of one tension per chain ([`super::Axial::Strain`]).
    pub elastic_segments: bool,
    /// The node spacing's stiffness κ in units of (T/N)/L_0
    /// ([`super::ChainLaw::spacing`]).
    pub spacing: Real,
    /// Bending stiffness of a chain, N·m².
    pub bending: Real,
    /// Nominal tow cross-section for Wilson's width (the stiffness), m².
    pub cross_section: Real,
    /// Largest overlap as a fraction of the radius (the stiffness, docs/model.md §5.3).
    pub max_overlap: Real,
    /// The segments.
    pub grading: Grading,
    /// Quadrature points per segment.
    pub quadrature: usize,
    /// Contacts only within this distance of the bar's top along z, m.
    pub contact_zone: Option<Real>,
    /// The twist t laid into the chains as helices about the tow's centre
    /// line ([`TowSpec::build_paths`]), turns per metre of tow; 0: none.
    pub twist: Real,
}

impl TowSpec {
    /// The desized T300 tow of the thesis's rig (3000 filaments of 6.99 µm,
    /// 230 GPa, 200 g on each side, strain tension with L_e = 0, no
    /// bending) as `chains` chains at `geometry`, graded 50 µm fine over
    /// the wrap and 1 mm beyond it, growing by 1.2 to 2 mm; two quadrature
    /// points per segment; contacts everywhere.
    pub fn t300(geometry: BarGeometry, chains: usize) -> Self {
        Self {
            geometry,
            line: Line::from_bar(&geometry),
            chains,
            filaments: 3000,
            filament_radius: 3.495e-6,
            modulus: 230e9,
            tension: 0.2 * crate::math::G,
            hanging_length: Some(0.0),
            elastic_segments: false,
            spacing: 1.0,
            bending: 0.0,
            cross_section: 0.11e-6,
            max_overlap: 0.005,
            grading: Grading {
                fine: 0.05e-3,
                coarse: 2e-3,
                growth: 1.2,
                margin: 1e-3,
            },
            quadrature: 2,
            contact_zone: None,
            twist: 0.0,
        }
    }

    /// The capsule radius a = a_f √(n/N), m.
    pub fn radius(&self) -> Real {
        self.filament_radius * (self.filaments as Real / self.chains as Real).sqrt()
    }

    /// EI of a chain whose n/N filaments bend independently (docs/chains.md
    /// §2.2): (n/N) E π a_f⁴ / 4, N·m².
    pub fn filament_bending(&self) -> Real {
        self.filaments as Real / self.chains as Real
            * self.modulus
            * std::f64::consts::PI
            * self.filament_radius.powi(4)
            / 4.0
    }

    /// The contact stiffness per unit length (capsules and bar): the 2D
    /// model's stiffness from a target overlap (docs/model.md §5.3) over
    /// the filament's contact length h_p, so that the 3D overlaps are the
    /// 2D ones, N/m².
    pub fn contact_stiffness(&self) -> Real {
        let g = &self.geometry;
        let a = self.radius();
        let normal_load = 2.0 * self.tension * g.height / g.free_length;
        let packed = self.chains as Real * std::f64::consts::PI * a * a / 0.9069;
        let width = crate::wilson::spread_width(packed, g.height);
        let force = crate::numerics::expected_contact_force(normal_load, width, a);
        force / (self.max_overlap * a) / g.contact_length
    }

    /// The tow: a round hexagonal bundle over the top of the bar, held in
    /// the notches as the same bundle (the 2D bundle clamp), all chains at
    /// the stations of [`stations`].
    pub fn build(&self) -> super::ChainTow {
        self.build_over(None)
    }

    /// [`TowSpec::build`], with chain k over the bar at `over_bar[k]`
    /// = (x, y) instead of its bundle site (e.g. a 2D equilibrium's
    /// cross-section, by particle id; y at least the radius), still held
    /// in the notches at its bundle site.
    pub fn build_over(&self, over_bar: Option<&[[Real; 2]]>) -> super::ChainTow {
        let a = self.radius();
        let radii = vec![a; self.chains];
        let bundle = crate::tow::hex_bundle(&radii);
        let n = self.chains as Real;
        let (cx, cy) = (
            bundle.iter().map(|b| b.x).sum::<Real>() / n,
            bundle.iter().map(|b| b.y).sum::<Real>() / n,
        );
        let paths: Vec<ChainPath> = bundle
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let top = over_bar.map_or([b.x, b.y], |o| [o[k][0], o[k][1].max(a)]);
                ChainPath {
                    x: top[0],
                    height: top[1],
                    left: [b.x - cx, b.y - cy],
                    right: [b.x - cx, b.y - cy],
                }
            })
            .collect();
        self.build_paths(&paths, &radii)
    }

    /// The tow of chains along `paths` with capsule radii `radii` (one
    /// per chain, in the same order: e.g. a 2D tow's particles by id, with
    /// their own clamp offsets). The chains are numbered in lateral order;
    /// [`super::ChainTow::filament`] keeps each one's index in `paths`.
    ///
    /// With a [`TowSpec::twist`] t every chain is a helix (docs/chains.md
    /// §1.1): at the station σ along the centre line its offsets from the
    /// tow's centre line — over the bar from the paths' centroid, at the
    /// notches from the clamp's — are turned by φ(σ) = 2π t (σ − L₀/2)
    /// (counter-clockwise in the (x, y) cross-section seen from +z), so
    /// the cross-section over the top of the bar is the one given, raised
    /// until no chain turned about its centroid would dip into the bar,
    /// and the notches hold it turned by ∓π t L₀.
    pub fn build_paths(&self, paths: &[ChainPath], radii: &[Real]) -> super::ChainTow {
        assert_eq!(paths.len(), self.chains);
        assert_eq!(radii.len(), self.chains);
        // Chains in lateral order (then by height): neighbours get nearby
        // indices, so a chunk of the force pass reaches few other chains.
        let mut order: Vec<usize> = (0..self.chains).collect();
        order.sort_by(|&p, &q| {
            let (p, q) = (&paths[p], &paths[q]);
            p.x.total_cmp(&q.x).then(p.height.total_cmp(&q.height))
        });
        let radii: Vec<Real> = order.iter().map(|&k| radii[k]).collect();
        let paths: Vec<ChainPath> = order.iter().map(|&k| paths[k]).collect();
        let n = self.chains as Real;
        let centre = [
            paths.iter().map(|p| p.x).sum::<Real>() / n,
            paths.iter().map(|p| p.height).sum::<Real>() / n,
        ];
        // A twisted tow's cross-section over the bar is raised until every
        // chain, turned any way about the centre, clears the bar.
        let lift = paths
            .iter()
            .zip(&radii)
            .map(|(p, a)| (p.x - centre[0]).hypot(p.height - centre[1]) + a - centre[1])
            .fold(0.0, Real::max);
        // The reference line: the chains' centre line, its clearance off
        // every bar enough that no chain (at any turn, twisted) reaches
        // into it.
        let datum = centre[1];
        let clearance = self
            .line
            .bars
            .iter()
            .map(|b| {
                let side = b.side.sign();
                paths
                    .iter()
                    .zip(&radii)
                    .map(|(p, a)| {
                        if self.twist == 0.0 {
                            a - side * (p.height - datum)
                        } else {
                            let o = (p.x - centre[0]).hypot(p.height - centre[1]);
                            a + o - side * (centre[1] + lift - datum)
                        }
                    })
                    .fold(0.0, Real::max)
            })
            .collect();
        let layout = Layout::new(&self.line, clearance, datum);
        let s = layout.stations(&self.grading);
        let rest: Vec<Real> = s.windows(2).map(|w| w[1] - w[0]).collect();
        let reference_length: Real = rest.iter().sum();
        let mut x: [Vec<Real>; 3] = Default::default();
        for path in &paths {
            let nodes = if self.twist == 0.0 {
                layout.nodes(path, &s)
            } else {
                s.iter()
                    .map(|&sigma| {
                        let angle = 2.0 * PI * self.twist * (sigma - 0.5 * reference_length);
                        layout.node(&path.turned(centre, lift, angle), sigma)
                    })
                    .collect()
            };
            for node in nodes {
                for c in 0..3 {
                    x[c].push(node[c]);
                }
            }
        }
        let axial = match self.hanging_length {
            Some(le) => {
                let stiffness = radii
                    .iter()
                    .map(|a| self.modulus * std::f64::consts::PI * a * a / (reference_length + le))
                    .collect();
                if self.elastic_segments {
                    super::Axial::Elastic {
                        stiffness,
                        load: Some(self.tension),
                    }
                } else {
                    super::Axial::Strain {
                        stiffness,
                        load: self.tension,
                    }
                }
            }
            None => super::Axial::Constant {
                tension: vec![self.tension / n; self.chains],
            },
        };
        let k = self.contact_stiffness();
        let nodes = self.chains * s.len();
        let law = super::ChainLaw {
            axial,
            bending: vec![self.bending; self.chains],
            contact_stiffness: k,
            contact_damping: 0.0,
            bars: self
                .line
                .bars
                .iter()
                .map(|b| super::Bar {
                    axis: [b.axis[1], b.axis[0]],
                    side: b.side,
                    ..super::Bar::spreader(b.radius, k)
                })
                .collect(),
            virtual_damping: vec![0.0; nodes],
            quadrature: self.quadrature,
            contact_zone: self.contact_zone,
            contact_friction: None,
            cohesion: None,
            spacing: self.spacing * self.tension / n / reference_length,
        };
        let mut tow = super::ChainTow::new(
            self.chains,
            s.len(),
            x,
            vec![1.0; nodes],
            radii,
            rest,
            law,
            1.0 * self.radius(),
        );
        tow.natural_length = reference_length;
        tow.filament = order;
        tow
    }

    /// The residual's reference: the bar's push on a fine segment of one
    /// chain, T/N · l_fine / R, N.
    pub fn reference_load(&self) -> Real {
        self.tension / self.chains as Real * self.grading.fine / self.geometry.bar_radius
    }
}
