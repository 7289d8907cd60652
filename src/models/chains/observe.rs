//! What the 3D tow shows (docs/chains.md §8): the spread along the tow,
//! its cross-section at any z as a set of disks (the 2D model's
//! particles), the tension and curvature of every segment, and the
//! numbers a run reports per height.

use serde::{Deserialize, Serialize};

use super::capsule::{dot, sub};
use super::{ChainTow, width};
use crate::math::Real;

/// The tow in one plane z = const.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpreadPoint {
    /// z along the tow (0 midway between the notches: the top of the
    /// thesis's bar), mm.
    pub z_mm: Real,
    /// Spread max(x + a) − min(x − a) over the chains crossing the plane, mm.
    pub spread_mm: Real,
    /// Depth max(y + a) − min(y − a) of the same chains, mm.
    pub depth_mm: Real,
    /// Chains crossing the plane.
    pub chains: usize,
}

impl SpreadPoint {
    /// The tow in the plane z = `z` (m) that the chains cross as `disks`.
    fn of(z: Real, disks: &[SectionDisk]) -> Self {
        Self {
            z_mm: z * 1e3,
            spread_mm: width(disks.iter().map(|d| (d.x, d.radius))) * 1e3,
            depth_mm: width(disks.iter().map(|d| (d.y, d.radius))) * 1e3,
            chains: disks.len(),
        }
    }
}

/// One chain where it crosses a plane z = const: a disk of the 2D model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SectionDisk {
    /// The filament bundle (the 2D particle id), [`ChainTow::filament`].
    pub filament: usize,
    /// Lateral position, m.
    pub x: Real,
    /// Height in the model's frame (the thesis's bar's top at y = 0, its
    /// axis at y = −R; a line's notches at y = 0), m.
    pub y: Real,
    /// Capsule radius, m.
    pub radius: Real,
    /// Tension of the crossing segment, N.
    pub tension: Real,
}

/// One bar of the line at the end of a height (`summary.json`,
/// `bars.csv`): the tow's spread at its apex and its push on the tow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BarSpread {
    /// Its axis along the tow, mm.
    pub z_mm: Real,
    /// "below" or "above" the tow.
    pub side: String,
    /// R, mm.
    pub radius_mm: Real,
    /// The height of its apex (its side facing the tow) in the model's
    /// frame, mm.
    pub apex_mm: Real,
    /// The wrap of a thin tow's taut path round it, degrees.
    pub wrap_deg: Real,
    /// The spread at its apex (the plane z = z_b), mm.
    pub spread_mm: Real,
    /// The tow's depth there, mm.
    pub depth_mm: Real,
    /// The magnitude of its push on the tow, N (without friction
    /// 2 T sin(θ/2) for a wrap θ and the tow's tension T).
    pub force_n: Real,
}

/// A height's numbers of the chain model (`summary.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainSummary {
    /// How the chains were started: "tow2d" (over the 2D equilibrium) or "bundle".
    pub start: String,
    /// Chains, nodes, segments and listed segment pairs.
    pub chains: usize,
    /// Nodes of all chains.
    pub nodes: usize,
    /// Segments of all chains.
    pub segments: usize,
    /// Segment pairs in the neighbour list at the end.
    pub pairs: usize,
    /// The spread at the main bar's apex (the thesis's bar: its top,
    /// z = 0), mm.
    pub top_spread_mm: Real,
    /// The tow's depth there, mm.
    pub top_depth_mm: Real,
    /// The spread where the tow leaves the main bar on either side (the
    /// mean of z = z_b ± R sin β), mm.
    pub tangent_spread_mm: Real,
    /// The chains' tensions at the main bar's apex: least, mean, largest, N.
    pub tension_min_n: Real,
    /// Mean chain tension at the main bar's apex, N.
    pub tension_mean_n: Real,
    /// Largest chain tension at the main bar's apex, N.
    pub tension_max_n: Real,
    /// The tow's tension at its two clamps, z = −z_c and +z_c: the sum of
    /// the chains' first and last segments' tensions, N (equal without
    /// friction along the tow; e^{μθ} apart over a sliding bar).
    pub clamp_tension_n: [Real; 2],
    /// The bars' total push on the tow (its y component), N.
    pub bar_force_n: Real,
    /// The natural length ℓ of the strain law, mm (the centre line's
    /// length with the constant law).
    pub natural_length_mm: Real,
    /// Every bar at the end: its place, wrap, spread and push.
    #[serde(default)]
    pub bars: Vec<BarSpread>,
    /// The 2D model's spread at this height, when the chains started
    /// from its equilibrium, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tow2d_spread_mm: Option<Real>,
    /// The 2D relaxation's iterations, when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tow2d_iterations: Option<u64>,
    /// F_a of the cohesion between capsules at the end, N per metre of
    /// contact (docs/chains.md §3.2), with cohesion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cohesion_reference_n_per_m: Option<Real>,
}

impl ChainTow {
    /// The planes the spread is reported in: chain 0's inner nodes (graded
    /// like the stations: fine over the bar, coarse on the spans) and z = 0.
    pub fn profile_planes(&self) -> Vec<Real> {
        let mut z: Vec<Real> = (1..self.stations - 1)
            .map(|k| self.x[2][self.node(0, k)])
            .collect();
        z.push(self.watch_z);
        z.extend(self.law.bars.iter().map(|b| b.axis[1]));
        z.sort_by(Real::total_cmp);
        z.dedup();
        z
    }

    /// The tow in the plane z = `z` (m).
    pub fn spread_point(&self, z: Real) -> SpreadPoint {
        SpreadPoint::of(z, &self.section(z))
    }

    /// The spread along the tow, at [`ChainTow::profile_planes`].
    pub fn spread_profile(&self) -> Vec<SpreadPoint> {
        self.profile_planes()
            .into_iter()
            .map(|z| self.spread_point(z))
            .collect()
    }

    /// The chains crossing the plane z = `z` (m) as disks, by filament.
    pub fn section(&self, z: Real) -> Vec<SectionDisk> {
        let segments = self.segments();
        let mut disks: Vec<SectionDisk> = (0..self.chains)
            .filter_map(|c| {
                self.crossing_segment(c, z).map(|(k, x, y)| SectionDisk {
                    filament: self.filament[c],
                    x,
                    y,
                    radius: self.radius[c],
                    tension: self.tension[c * segments + k],
                })
            })
            .collect();
        disks.sort_by_key(|d| d.filament);
        disks
    }

    /// The chains crossing bar `b`'s apex plane z = z_b as disks in the
    /// bar's frame: y their height above its apex, away from its axis
    /// (the 2D model's frame, the bar's surface y = 0).
    pub fn bar_section(&self, b: usize) -> Vec<SectionDisk> {
        let bar = &self.law.bars[b];
        let (side, apex) = (bar.side.sign(), bar.apex());
        let mut disks = self.section(bar.axis[1]);
        for d in &mut disks {
            d.y = side * (d.y - apex);
        }
        disks
    }

    /// The bars' spreads and pushes; `wraps` the thin tow's wrap round
    /// each, rad. A segment's push counts for the bar whose axis is
    /// nearest its middle.
    pub fn bar_spreads(&self, wraps: &[Real]) -> Vec<BarSpread> {
        let bars = &self.law.bars;
        let mut force = vec![[0.0; 3]; bars.len()];
        let segments = self.segments();
        for c in 0..self.chains {
            for k in 0..segments {
                let f = self.bar_force[c * segments + k];
                if f == [0.0; 3] {
                    continue;
                }
                let i = self.node(c, k);
                let (y, z) = (
                    0.5 * (self.x[1][i] + self.x[1][i + 1]),
                    0.5 * (self.x[2][i] + self.x[2][i + 1]),
                );
                let nearest = (0..bars.len())
                    .min_by(|&p, &q| {
                        let d = |b: usize| (y - bars[b].axis[0]).hypot(z - bars[b].axis[1]);
                        d(p).total_cmp(&d(q))
                    })
                    .expect("a bar");
                for a in 0..3 {
                    force[nearest][a] += f[a];
                }
            }
        }
        bars.iter()
            .enumerate()
            .map(|(b, bar)| {
                let point = self.spread_point(bar.axis[1]);
                BarSpread {
                    z_mm: bar.axis[1] * 1e3,
                    side: bar.side.name().into(),
                    radius_mm: bar.radius * 1e3,
                    apex_mm: bar.apex() * 1e3,
                    wrap_deg: wraps.get(b).map_or(Real::NAN, |w| w.to_degrees()),
                    spread_mm: point.spread_mm,
                    depth_mm: point.depth_mm,
                    force_n: dot(force[b], force[b]).sqrt(),
                }
            })
            .collect()
    }

    /// The curvature of chain `c` at node `k`: the angle between its two
    /// segments over their mean length, 1/m (0 at the chain's ends).
    pub fn curvature(&self, c: usize, k: usize) -> Real {
        if k == 0 || k + 1 >= self.stations {
            return 0.0;
        }
        let i = self.node(c, k);
        let (a, b) = (
            sub(self.position(i), self.position(i - 1)),
            sub(self.position(i + 1), self.position(i)),
        );
        let (la, lb) = (dot(a, a).sqrt(), dot(b, b).sqrt());
        if la == 0.0 || lb == 0.0 {
            return 0.0;
        }
        let cos = (dot(a, b) / (la * lb)).clamp(-1.0, 1.0);
        cos.acos() / (0.5 * (la + lb))
    }

    /// The height's numbers at the main bar ([`ChainTow::watch_z`]);
    /// `tangent_z` is R sin β (m), where the tow leaves it, and `wraps`
    /// the thin tow's wraps round the bars.
    pub fn summary(&self, start: &str, tangent_z: Real, wraps: &[Real]) -> ChainSummary {
        let z0 = self.watch_z;
        let top = self.section(z0);
        let point = SpreadPoint::of(z0, &top);
        let tensions: Vec<Real> = top.iter().map(|d| d.tension).collect();
        let n = tensions.len().max(1) as Real;
        let bar_force: Real = self.bar_force.iter().map(|f| f[1]).sum();
        let segments = self.segments();
        let tangent = 0.5
            * (self.spread_point(z0 - tangent_z).spread_mm
                + self.spread_point(z0 + tangent_z).spread_mm);
        ChainSummary {
            start: start.into(),
            chains: self.chains,
            nodes: self.chains * self.stations,
            segments: self.chains * self.segments(),
            pairs: self.list.pairs.len(),
            top_spread_mm: point.spread_mm,
            top_depth_mm: point.depth_mm,
            tangent_spread_mm: tangent,
            tension_min_n: tensions.iter().copied().fold(Real::INFINITY, Real::min),
            tension_mean_n: tensions.iter().sum::<Real>() / n,
            tension_max_n: tensions.iter().copied().fold(Real::NEG_INFINITY, Real::max),
            clamp_tension_n: [0, segments - 1].map(|k| {
                (0..self.chains)
                    .map(|c| self.tension[c * segments + k])
                    .sum()
            }),
            bar_force_n: bar_force,
            natural_length_mm: self.natural_length * 1e3,
            bars: self.bar_spreads(wraps),
            tow2d_spread_mm: None,
            tow2d_iterations: None,
            cohesion_reference_n_per_m: self.law.cohesion.map(|c| c.reference_force),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::geometry::BarGeometry;
    use crate::math::MM;
    use crate::models::chains::build::TowSpec;

    /// The bundle as built: every chain crosses every plane, the section
    /// at the top is the bundle (the hexagonal spread of N disks), and a
    /// straight span has no curvature while the wrap has 1/(R + y).
    #[test]
    fn sections_and_curvature_of_the_bundle_as_built() {
        let g = BarGeometry::new(96.2 * MM, 3.0 * MM, 10.0 * MM).unwrap();
        let spec = TowSpec::t300(g, 7);
        let tow = spec.build();
        let a = spec.radius();
        let top = tow.section(0.0);
        assert_eq!(top.len(), 7);
        let ids: Vec<usize> = top.iter().map(|d| d.filament).collect();
        assert_eq!(ids, (0..7).collect::<Vec<_>>());
        // Seven disks: a hexagon of three across, 6a wide and deep.
        let p = tow.spread_point(0.0);
        assert!((p.spread_mm - 6.0 * a / MM).abs() < 1e-9, "{p:?}");
        assert!(
            (p.depth_mm - (2.0 + 2.0 * 3f64.sqrt()) * a / MM).abs() < 1e-6,
            "{p:?}"
        );
        assert!(tow.spread_profile().iter().all(|p| p.chains == 7));
        // Every chain wraps the bar on a circle of radius R + its height.
        let c = 0;
        let (_, _, y) = tow.crossing_segment(c, 0.0).unwrap();
        let k_top = (0..tow.stations).min_by(|&i, &j| {
            tow.x[2][tow.node(c, i)]
                .abs()
                .total_cmp(&tow.x[2][tow.node(c, j)].abs())
        });
        let kappa = tow.curvature(c, k_top.unwrap());
        let expected = 1.0 / (3.0 * MM + y);
        assert!(
            (kappa / expected - 1.0).abs() < 1e-3,
            "{kappa} vs {expected}"
        );
        assert!(tow.curvature(c, 2) < 1e-9, "a straight span");
        assert_eq!(tow.curvature(c, 0), 0.0);
    }
}
