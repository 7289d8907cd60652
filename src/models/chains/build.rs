//! Where the chains start (docs/chains.md §1): each chain runs from its
//! notch in the left side bar, straight to where it meets the spreader bar
//! tangentially, round the bar at its own height, and straight on to its
//! notch in the right side bar. Its nodes sit at the stations of a graded
//! division of the bar's centre line: fine over the wrap and a margin on
//! both sides, growing geometrically to the coarse length on the free
//! spans. Every chain has the same stations, so the k-th segments of all
//! chains lie side by side (what the neighbour search relies on).

use std::f64::consts::PI;

use crate::geometry::BarGeometry;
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

/// The piece of the path a station lies on, and where along it (0…1).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Piece {
    /// The left free span, from the notch (0) to the tangent point (1).
    Left(Real),
    /// The wrap, from the left tangent point (0) to the right one (1).
    Wrap(Real),
    /// The right free span, from the tangent point (0) to the notch (1).
    Right(Real),
}

/// The graded division of the bar's centre line (radius R, free length d
/// on both sides, wrap 2βR): the arc length of every station from the
/// left notch, symmetric about the top of the bar, which is a station.
pub fn stations(geometry: &BarGeometry, grading: &Grading) -> Vec<Real> {
    let d = geometry.free_length;
    let half_wrap = geometry.beta * geometry.bar_radius;
    let half = d + half_wrap;
    // From the top outwards.
    let fine_end = (half_wrap + grading.margin).min(half);
    let mut out = vec![0.0];
    let mut at = 0.0;
    let mut step = grading.fine;
    while at < half - 1e-12 * half {
        if at + 0.5 * step >= fine_end {
            step = (step * grading.growth).min(grading.coarse);
        }
        let mut next = at + step;
        // Do not leave a sliver at the notch.
        if half - next < 0.5 * step {
            next = half;
        }
        out.push(next.min(half));
        at = next;
    }
    let mut all: Vec<Real> = out.iter().rev().map(|s| half - s).collect();
    all.extend(out.iter().skip(1).map(|s| half + s));
    all
}

impl Piece {
    fn of(sigma: Real, d: Real, wrap: Real) -> Self {
        if sigma <= d {
            Piece::Left(sigma / d)
        } else if sigma <= d + wrap {
            Piece::Wrap((sigma - d) / wrap)
        } else {
            Piece::Right(((sigma - d - wrap) / d).min(1.0))
        }
    }
}

/// One chain's path: its height above the bar's top where it crosses it,
/// and its notches' offsets (x, y) from the clamp bundle's centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainPath {
    /// Lateral position over the bar, m.
    pub x: Real,
    /// Height of the chain's axis above the bar's top over the bar, m
    /// (at least its radius).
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

/// The angle θ from the top of a circle of radius `r` about the bar's
/// axis at which the tangent from the point (z, y) (relative to the axis,
/// y up) touches it, going over the top: z sin θ + y cos θ = r.
fn tangent_angle(z: Real, y: Real, r: Real) -> Real {
    let rho = z.hypot(y);
    (r / rho).asin() - y.atan2(z)
}

/// The nodes of one chain at the `stations` (arc lengths on the centre
/// line, [`stations`]): (x, y, z) each.
pub fn chain_nodes(geometry: &BarGeometry, path: &ChainPath, stations: &[Real]) -> Vec<[Real; 3]> {
    let r_bar = geometry.bar_radius;
    let d = geometry.free_length;
    let wrap = 2.0 * geometry.beta * r_bar;
    // The clamp centroid relative to the bar's axis (y up, z along the tow).
    let clamp_y = r_bar * geometry.beta.cos() - geometry.height;
    let zc = geometry.clamp_distance;
    let r = r_bar + path.height;
    let notch_l = [-zc, clamp_y + path.left[1]];
    let notch_r = [zc, clamp_y + path.right[1]];
    let theta_l = tangent_angle(zc, notch_l[1], r);
    let theta_r = tangent_angle(zc, notch_r[1], r);
    let tangent_l = [-r * theta_l.sin(), r * theta_l.cos()];
    let tangent_r = [r * theta_r.sin(), r * theta_r.cos()];
    stations
        .iter()
        .map(|&sigma| {
            let (x, zy) = match Piece::of(sigma, d, wrap) {
                Piece::Left(u) => (
                    path.left[0] + u * (path.x - path.left[0]),
                    [
                        notch_l[0] + u * (tangent_l[0] - notch_l[0]),
                        notch_l[1] + u * (tangent_l[1] - notch_l[1]),
                    ],
                ),
                Piece::Wrap(u) => {
                    let theta = -theta_l + u * (theta_l + theta_r);
                    (path.x, [r * theta.sin(), r * theta.cos()])
                }
                Piece::Right(u) => (
                    path.x + u * (path.right[0] - path.x),
                    [
                        tangent_r[0] + u * (notch_r[0] - tangent_r[0]),
                        tangent_r[1] + u * (notch_r[1] - tangent_r[1]),
                    ],
                ),
            };
            // Back to the model's frame: the bar's axis at y = −R.
            [x, zy[1] - r_bar, zy[0]]
        })
        .collect()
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
        let s = stations(&g, &grading);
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
        let s = stations(&spec.geometry, &spec.grading);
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

    #[test]
    fn a_centre_chain_follows_the_bar_and_ends_at_the_clamps() {
        let g = geometry();
        let grading = grading(0.5 * MM);
        let s = stations(&g, &grading);
        let path = ChainPath {
            x: 0.0,
            height: 0.0,
            left: [0.0, 0.0],
            right: [0.0, 0.0],
        };
        let nodes = chain_nodes(&g, &path, &s);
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
    /// The setup at this height.
    pub geometry: BarGeometry,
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
        let s = stations(&self.geometry, &self.grading);
        let rest: Vec<Real> = s.windows(2).map(|w| w[1] - w[0]).collect();
        let reference_length: Real = rest.iter().sum();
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
        let mut x: [Vec<Real>; 3] = Default::default();
        for path in &paths {
            let nodes = if self.twist == 0.0 {
                chain_nodes(&self.geometry, path, &s)
            } else {
                s.iter()
                    .map(|&sigma| {
                        let angle = 2.0 * PI * self.twist * (sigma - 0.5 * reference_length);
                        let turned = path.turned(centre, lift, angle);
                        chain_nodes(&self.geometry, &turned, &[sigma])[0]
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
            bar: Some(super::Bar {
                radius: self.geometry.bar_radius,
                stiffness: k,
                damping: 0.0,
                friction: None,
                slide_speed: 0.0,
            }),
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
