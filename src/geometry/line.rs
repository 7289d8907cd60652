//! A line of bars (docs/lines.md): the tow runs from the left notch
//! over or under every bar in turn to the right notch, taut, so that its
//! path in the (z, y) plane is straight spans tangent to the bars joined
//! by arcs round them. The thesis's rig is the line of one bar
//! ([`Line::from_bar`]).
//!
//! Points here are (z, y): z along the line, y up. A direction φ is the
//! unit vector d = (cos φ, sin φ), its up normal n = (−sin φ, cos φ). A
//! path touches a bar at c + ρ n, ρ its signed radius: +R for a bar below
//! the tow (the path turns clockwise over its top), −R for one above (the
//! path turns counter-clockwise under its bottom). A path offset by y
//! along n is the same construction with every ρ raised by y, so the
//! spans of every chain of a bundle are parallel.

use crate::geometry::BarGeometry;
use crate::math::{MM, Real};

/// Which side of the tow a bar touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BarSide {
    /// Under the tow: the tow wraps over its top.
    Below,
    /// Over the tow: the tow wraps under its bottom.
    Above,
}

impl BarSide {
    /// +1 below the tow, −1 above: the sign of a path's radius round it.
    pub fn sign(self) -> Real {
        match self {
            BarSide::Below => 1.0,
            BarSide::Above => -1.0,
        }
    }

    /// "below" or "above".
    pub fn name(self) -> &'static str {
        match self {
            BarSide::Below => "below",
            BarSide::Above => "above",
        }
    }
}

/// One bar of a line: a cylinder along x.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineBar {
    /// Its axis (z, y), m.
    pub axis: [Real; 2],
    /// R, m.
    pub radius: Real,
    /// The tow's side it touches.
    pub side: BarSide,
}

impl LineBar {
    /// The height of its side facing the tow (its top below the tow, its
    /// bottom above), m.
    pub fn apex(&self) -> Real {
        self.axis[1] + self.side.sign() * self.radius
    }
}

/// The bars between two notches.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// The left and right notches (z, y), m: the tow's ends.
    pub notches: [[Real; 2]; 2],
    /// The bars in the order the tow meets them.
    pub bars: Vec<LineBar>,
}

/// Why a line of bars cannot carry a tow.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LineError {
    /// No bar.
    #[error("a line needs at least one bar")]
    Empty,
    /// A radius that is not positive and finite.
    #[error("bar {bar}: radius {radius_mm} mm must be positive and finite")]
    Radius {
        /// The bar's index from 0.
        bar: usize,
        /// Its radius, mm.
        radius_mm: Real,
    },
    /// A bar not wholly between the notches.
    #[error(
        "bar {bar} at z = {z_mm} mm with radius {radius_mm} mm must lie wholly between the notches at z = ±{clamp_mm} mm"
    )]
    Outside {
        /// The bar's index from 0.
        bar: usize,
        /// Its axis along the line, mm.
        z_mm: Real,
        /// Its radius, mm.
        radius_mm: Real,
        /// The notches' distance from the middle, mm.
        clamp_mm: Real,
    },
    /// Bars out of order along the line.
    #[error(
        "bar {bar} at z = {z_mm} mm must lie beyond bar {previous} at z = {previous_mm} mm: list the bars in the order the tow meets them"
    )]
    Order {
        /// The bar's index from 0.
        bar: usize,
        /// Its axis along the line, mm.
        z_mm: Real,
        /// The bar before it.
        previous: usize,
        /// That bar's axis along the line, mm.
        previous_mm: Real,
    },
    /// Two bars that overlap or touch (one inside the other included).
    #[error(
        "bars {a} and {b} overlap: their axes are {distance_mm} mm apart, less than their radii's sum {reach_mm} mm"
    )]
    Overlap {
        /// The first bar's index from 0.
        a: usize,
        /// The second bar's index.
        b: usize,
        /// Their axes' distance, mm.
        distance_mm: Real,
        /// R_a + R_b, mm.
        reach_mm: Real,
    },
    /// A bar the taut path does not touch.
    #[error(
        "bar {bar} ({side}, at z = {z_mm} mm) misses the tow: the taut path would have to bend {wrap_deg:.3}° round it; {towards} it or change its side"
    )]
    Misses {
        /// The bar's index from 0.
        bar: usize,
        /// "below" or "above".
        side: &'static str,
        /// Its axis along the line, mm.
        z_mm: Real,
        /// The wrap the path would need round it (negative), degrees.
        wrap_deg: Real,
        /// "raise" or "lower".
        towards: &'static str,
    },
}

/// A taut path along a line: its spans' directions and the pieces it is
/// made of, span 0, arc 1, span 1, …, arc N, span N.
#[derive(Clone, Debug, PartialEq)]
pub struct Taut {
    /// φ of every span (N + 1).
    pub directions: Vec<Real>,
    /// The start and end (z, y) of every span.
    spans: Vec<[[Real; 2]; 2]>,
    /// The centre and signed radius of every arc.
    arcs: Vec<([Real; 2], Real)>,
    /// The sign of every bar's side.
    signs: Vec<Real>,
}

/// The unit normal (z, y) of direction φ.
fn normal(phi: Real) -> [Real; 2] {
    [-phi.sin(), phi.cos()]
}

/// The direction of the span from a circle (centre `a`, signed radius
/// `ra`) to another (`b`, `rb`) that touches both on the sides their
/// signs give (a point: radius 0); None where there is none.
fn tangent(a: [Real; 2], ra: Real, b: [Real; 2], rb: Real) -> Option<Real> {
    let (dz, dy) = (b[0] - a[0], b[1] - a[1]);
    let length = dz.hypot(dy);
    let sine = (ra - rb) / length;
    (sine.abs() < 1.0).then(|| dy.atan2(dz) - sine.asin())
}

impl Line {
    /// The thesis's rig (docs/model.md §2): the spreader bar's axis at
    /// (0, −R), its top at y = 0, the notches z_c to either side where
    /// the geometry's tangency puts the clamps.
    pub fn from_bar(g: &BarGeometry) -> Self {
        let r = g.bar_radius;
        let notch_y = r * g.beta.cos() - g.height - r;
        Self {
            notches: [[-g.clamp_distance, notch_y], [g.clamp_distance, notch_y]],
            bars: vec![LineBar {
                axis: [0.0, -r],
                radius: r,
                side: BarSide::Below,
            }],
        }
    }

    /// Every bar's place checked: radii, between the notches, in order,
    /// no two overlapping, and every one touched by the taut path of a
    /// thin tow.
    pub fn check(&self) -> Result<(), LineError> {
        if self.bars.is_empty() {
            return Err(LineError::Empty);
        }
        let clamp = self.notches[1][0];
        for (k, b) in self.bars.iter().enumerate() {
            if !(b.radius.is_finite() && b.radius > 0.0) {
                return Err(LineError::Radius {
                    bar: k,
                    radius_mm: b.radius / MM,
                });
            }
            if b.axis[0].is_nan() || b.axis[0].abs() + b.radius >= clamp {
                return Err(LineError::Outside {
                    bar: k,
                    z_mm: b.axis[0] / MM,
                    radius_mm: b.radius / MM,
                    clamp_mm: clamp / MM,
                });
            }
            if k > 0 && b.axis[0] <= self.bars[k - 1].axis[0] {
                return Err(LineError::Order {
                    bar: k,
                    z_mm: b.axis[0] / MM,
                    previous: k - 1,
                    previous_mm: self.bars[k - 1].axis[0] / MM,
                });
            }
        }
        for (a, p) in self.bars.iter().enumerate() {
            for (b, q) in self.bars.iter().enumerate().skip(a + 1) {
                let distance = (q.axis[0] - p.axis[0]).hypot(q.axis[1] - p.axis[1]);
                if distance <= p.radius + q.radius {
                    return Err(LineError::Overlap {
                        a,
                        b,
                        distance_mm: distance / MM,
                        reach_mm: (p.radius + q.radius) / MM,
                    });
                }
            }
        }
        let wraps = self.bare().wraps();
        for (k, (b, w)) in self.bars.iter().zip(wraps).enumerate() {
            if w < -1e-9 {
                return Err(LineError::Misses {
                    bar: k,
                    side: b.side.name(),
                    z_mm: b.axis[0] / MM,
                    wrap_deg: w.to_degrees(),
                    towards: match b.side {
                        BarSide::Below => "raise",
                        BarSide::Above => "lower",
                    },
                });
            }
        }
        Ok(())
    }

    /// The taut path of a thin tow from notch to notch.
    pub fn bare(&self) -> Taut {
        let radii: Vec<Real> = self.bars.iter().map(|b| b.side.sign() * b.radius).collect();
        self.taut(self.notches, &radii)
    }

    /// The taut path from `ends[0]` to `ends[1]` (z, y) with the signed
    /// radius `radii[k]` round bar k. Panics where two neighbours leave no
    /// span between them (a line that [`Line::check`] refuses).
    pub fn taut(&self, ends: [[Real; 2]; 2], radii: &[Real]) -> Taut {
        assert_eq!(radii.len(), self.bars.len());
        // The circles in order: the notches as points.
        let mut circles = vec![(ends[0], 0.0)];
        circles.extend(self.bars.iter().zip(radii).map(|(b, &r)| (b.axis, r)));
        circles.push((ends[1], 0.0));
        let directions: Vec<Real> = circles
            .windows(2)
            .map(|w| {
                tangent(w[0].0, w[0].1, w[1].0, w[1].1)
                    .expect("a line of bars that leave room for the tow between them")
            })
            .collect();
        let spans = circles
            .windows(2)
            .zip(&directions)
            .map(|(w, &phi)| {
                let n = normal(phi);
                let at = |(c, r): ([Real; 2], Real)| [c[0] + r * n[0], c[1] + r * n[1]];
                [at(w[0]), at(w[1])]
            })
            .collect();
        Taut {
            directions,
            spans,
            arcs: circles[1..circles.len() - 1].to_vec(),
            signs: self.bars.iter().map(|b| b.side.sign()).collect(),
        }
    }
}

impl Taut {
    /// The wrap round every bar, rad (negative: the path would have to
    /// bend away from the bar to touch it).
    pub fn wraps(&self) -> Vec<Real> {
        self.signs
            .iter()
            .enumerate()
            .map(|(k, s)| s * (self.directions[k] - self.directions[k + 1]))
            .collect()
    }

    /// Number of pieces, 2N + 1.
    pub fn pieces(&self) -> usize {
        self.spans.len() + self.arcs.len()
    }

    /// The lengths of the pieces, m.
    pub fn lengths(&self) -> Vec<Real> {
        (0..self.pieces())
            .map(|p| {
                if p.is_multiple_of(2) {
                    let [a, b] = self.spans[p / 2];
                    (b[0] - a[0]).hypot(b[1] - a[1])
                } else {
                    let k = p / 2;
                    (self.arcs[k].1 * (self.directions[k + 1] - self.directions[k])).abs()
                }
            })
            .collect()
    }

    /// The point (z, y) a fraction `u` along piece `piece`.
    pub fn point(&self, piece: usize, u: Real) -> [Real; 2] {
        if piece.is_multiple_of(2) {
            let [a, b] = self.spans[piece / 2];
            [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
        } else {
            let k = piece / 2;
            let (c, r) = self.arcs[k];
            let phi = self.directions[k] + u * (self.directions[k + 1] - self.directions[k]);
            let n = normal(phi);
            [c[0] + r * n[0], c[1] + r * n[1]]
        }
    }
}

/// The piece of a path whose pieces have `lengths` that arc length
/// `sigma` lies on, and the fraction along it.
pub fn locate(lengths: &[Real], sigma: Real) -> (usize, Real) {
    let mut start = 0.0;
    for (p, &l) in lengths.iter().enumerate() {
        if sigma <= start + l || p + 1 == lengths.len() {
            let u = if l > 0.0 { (sigma - start) / l } else { 0.0 };
            return (p, u.clamp(0.0, 1.0));
        }
        start += l;
    }
    (0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bar(z: Real, apex: Real, radius: Real, side: BarSide) -> LineBar {
        LineBar {
            axis: [z * MM, apex * MM - side.sign() * radius * MM],
            radius: radius * MM,
            side,
        }
    }

    fn line(bars: Vec<LineBar>) -> Line {
        Line {
            notches: [[-100.0 * MM, 0.0], [100.0 * MM, 0.0]],
            bars,
        }
    }

    /// The rig's line has the geometry's wrap 2β and lengths d, 2βR, d.
    #[test]
    fn the_rig_is_the_line_of_one_bar() {
        let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).unwrap();
        let l = Line::from_bar(&g);
        l.check().unwrap();
        let taut = l.bare();
        assert!((taut.wraps()[0] - 2.0 * g.beta).abs() < 1e-12);
        let lengths = taut.lengths();
        let expected = [g.free_length, 2.0 * g.beta * g.bar_radius, g.free_length];
        for (a, b) in lengths.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12 * b, "{lengths:?} vs {expected:?}");
        }
        // Tangent at the top's tangent points; the arc's middle is the top.
        let top = taut.point(1, 0.5);
        assert!(top[0].abs() < 1e-15 && top[1].abs() < 1e-15, "{top:?}");
    }

    /// Every span touches the circles at its ends: the tangency points lie
    /// on the circles and the span is perpendicular to the radius there.
    #[test]
    fn spans_are_tangent_to_the_bars_on_their_sides() {
        let l = line(vec![
            bar(-50.0, 8.0, 3.0, BarSide::Below),
            bar(-10.0, -6.0, 5.0, BarSide::Above),
            bar(30.0, 12.0, 2.0, BarSide::Below),
            bar(70.0, 1.0, 4.0, BarSide::Above),
        ]);
        l.check().unwrap();
        let taut = l.bare();
        for (k, b) in l.bars.iter().enumerate() {
            for (span, point) in [(k, taut.spans[k][1]), (k + 1, taut.spans[k + 1][0])] {
                let r = [point[0] - b.axis[0], point[1] - b.axis[1]];
                assert!((r[0].hypot(r[1]) - b.radius).abs() < 1e-12);
                // Below the tow the path touches the bar's upper half at
                // these heights, above it the lower half.
                assert!(r[1] * b.side.sign() > 0.0, "bar {k}: {r:?}");
                let phi = taut.directions[span];
                let d = [phi.cos(), phi.sin()];
                assert!((d[0] * r[0] + d[1] * r[1]).abs() < 1e-12 * b.radius);
            }
        }
        assert!(taut.wraps().iter().all(|&w| w > 0.0), "{:?}", taut.wraps());
        // The arcs join the spans: no gap along the path.
        for p in 0..taut.pieces() - 1 {
            let (a, b) = (taut.point(p, 1.0), taut.point(p + 1, 0.0));
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12, "piece {p}");
        }
    }

    /// Two bars in mirror positions have the same wrap; a bar on the
    /// straight line between the notches has none.
    #[test]
    fn mirror_bars_wrap_alike_and_a_straight_line_wraps_nothing() {
        let l = line(vec![
            bar(-30.0, 10.0, 3.0, BarSide::Below),
            bar(30.0, 10.0, 3.0, BarSide::Below),
        ]);
        let w = l.bare().wraps();
        assert!((w[0] - w[1]).abs() < 1e-14 && w[0] > 0.05, "{w:?}");
        let straight = line(vec![
            bar(-40.0, 0.0, 3.0, BarSide::Below),
            bar(0.0, 0.0, 2.0, BarSide::Above),
            bar(40.0, 0.0, 3.0, BarSide::Below),
        ]);
        straight.check().unwrap();
        assert!(straight.bare().wraps().iter().all(|w| w.abs() < 1e-12));
    }

    /// Each bad line is refused with its own reason.
    #[test]
    fn bad_lines_are_refused_with_the_bar_that_is_wrong() {
        let r = 3.0;
        let refused = |bars| line(bars).check().unwrap_err();
        assert_eq!(refused(vec![]), LineError::Empty);
        assert!(matches!(
            refused(vec![bar(98.0, 5.0, r, BarSide::Below)]),
            LineError::Outside { bar: 0, .. }
        ));
        assert!(matches!(
            refused(vec![bar(0.0, 5.0, 0.0, BarSide::Below)]),
            LineError::Radius { bar: 0, .. }
        ));
        assert!(matches!(
            refused(vec![
                bar(10.0, 5.0, r, BarSide::Below),
                bar(-10.0, 5.0, r, BarSide::Below)
            ]),
            LineError::Order { bar: 1, .. }
        ));
        // Side by side, and one inside the other.
        assert!(matches!(
            refused(vec![
                bar(0.0, 5.0, r, BarSide::Below),
                bar(5.0, 5.0, r, BarSide::Below)
            ]),
            LineError::Overlap { a: 0, b: 1, .. }
        ));
        assert!(matches!(
            refused(vec![
                bar(0.0, 5.0, 10.0, BarSide::Below),
                bar(1.0, 3.0, 1.0, BarSide::Below)
            ]),
            LineError::Overlap { a: 0, b: 1, .. }
        ));
        // A bar below the tow under the path between two higher ones.
        let e = refused(vec![
            bar(-40.0, 10.0, r, BarSide::Below),
            bar(0.0, 2.0, r, BarSide::Below),
            bar(40.0, 10.0, r, BarSide::Below),
        ]);
        assert!(
            matches!(e, LineError::Misses { bar: 1, towards: "raise", wrap_deg, .. } if wrap_deg < -5.0),
            "{e}"
        );
        // Above the tow but over the path.
        assert!(matches!(
            refused(vec![bar(0.0, 3.0, r, BarSide::Above)]),
            LineError::Misses {
                bar: 0,
                towards: "lower",
                ..
            }
        ));
    }

    #[test]
    fn locate_finds_the_piece_and_the_fraction() {
        let lengths = [2.0, 1.0, 0.0, 3.0];
        assert_eq!(locate(&lengths, 0.0), (0, 0.0));
        assert_eq!(locate(&lengths, 2.5), (1, 0.5));
        assert_eq!(locate(&lengths, 4.5), (3, 0.5));
        assert_eq!(locate(&lengths, 6.0), (3, 1.0));
    }
}
