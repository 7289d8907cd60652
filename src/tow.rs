//! The tow: filament material, the scaling of filaments to particles and the
//! initial circular hexagonal bundle (MODEL.md §1, §3, thesis §4.2.5).

use crate::math::{Real, Vec2};

/// Material and size of the real tow.
#[derive(Clone, Debug, PartialEq)]
pub struct TowMaterial {
    /// n: number of filaments in the tow.
    pub filaments: u64,
    /// Mean filament radius a_f, m.
    pub filament_radius: Real,
    /// Young's modulus E, Pa.
    pub modulus: Real,
    /// Tensile strength σ_T, Pa.
    pub strength: Real,
    /// Nominal tow cross-section A used by Wilson's formula, m².
    pub cross_section: Real,
    /// Fibre density, kg/m³ (sets the fictitious masses only).
    pub density: Real,
}

impl TowMaterial {
    /// Radius scale factor `sqrt(n/N)` that keeps the total area (§3).
    pub fn radius_scale(&self, particles: usize) -> Real {
        (self.filaments as Real / particles as Real).sqrt()
    }

    /// Particle radius for a filament radius `a_f`: `a = a_f sqrt(n/N)`.
    pub fn particle_radius(&self, particles: usize) -> Real {
        self.filament_radius * self.radius_scale(particles)
    }
}

/// Positions of a circular bundle of disks on a hexagonal lattice whose
/// spacing is the largest diameter (so no two disks overlap, whatever their
/// radii), resting on the bar: the lowest disk touches y = 0 and the bundle's
/// centroid is at x = 0. Sites are the lattice points nearest the bundle
/// centre, ties broken by angle, so the shape is deterministic.
pub fn hex_bundle(radii: &[Real]) -> Vec<Vec2> {
    let n = radii.len();
    if n == 0 {
        return Vec::new();
    }
    let a_max = radii.iter().cloned().fold(0.0, Real::max);
    let spacing = 2.0 * a_max;
    // Enough rings to hold n sites: a disk of radius r holds ~ (π r²)/(√3/2 s²) sites.
    let rings =
        ((n as Real * 3f64.sqrt() / (2.0 * std::f64::consts::PI)).sqrt() + 3.0).ceil() as i64;
    // Offset the centre slightly off any lattice symmetry point so distance ties are rare.
    let centre = Vec2::new(0.0, 0.0);
    let mut sites: Vec<(Real, Real, Vec2)> = Vec::new();
    for j in -2 * rings..=2 * rings {
        for i in -2 * rings..=2 * rings {
            let p = Vec2::new(
                (i as Real + 0.5 * j as Real) * spacing,
                j as Real * spacing * 3f64.sqrt() / 2.0,
            );
            let r = (p - centre).norm();
            if r <= (rings as Real + 1.0) * spacing {
                sites.push((r, p.y.atan2(p.x), p));
            }
        }
    }
    // Round the distance to a lattice-relative tolerance so ties are decided by angle alone.
    sites.sort_by(|a, b| {
        let ra = (a.0 / spacing * 1e9).round();
        let rb = (b.0 / spacing * 1e9).round();
        ra.total_cmp(&rb).then(a.1.total_cmp(&b.1))
    });
    assert!(sites.len() >= n, "hex bundle: not enough lattice sites");
    let mut pos: Vec<Vec2> = sites[..n].iter().map(|s| s.2).collect();
    let mean_x = pos.iter().map(|p| p.x).sum::<Real>() / n as Real;
    let bottom = pos
        .iter()
        .zip(radii)
        .map(|(p, a)| p.y - a)
        .fold(Real::INFINITY, Real::min);
    for p in &mut pos {
        p.x -= mean_x;
        p.y -= bottom;
    }
    pos
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particle_radius_keeps_area() {
        let t300 = TowMaterial {
            filaments: 3000,
            filament_radius: 3.495e-6,
            modulus: 230e9,
            strength: 4210e6,
            cross_section: 0.11e-6,
            density: 1760.0,
        };
        // Table 4.2: a = 8.56 µm for N = 500.
        assert!((t300.particle_radius(500) - 8.56e-6).abs() < 0.005e-6);
        let area_f = 3000.0 * t300.filament_radius.powi(2);
        let area_p = 500.0 * t300.particle_radius(500).powi(2);
        assert!((area_f - area_p).abs() / area_f < 1e-12);
    }

    #[test]
    fn bundle_is_round_dense_and_touches_the_bar() {
        let radii = vec![1.0; 500];
        let pos = hex_bundle(&radii);
        assert_eq!(pos.len(), 500);
        let min_y = pos.iter().map(|p| p.y).fold(Real::INFINITY, Real::min);
        assert!((min_y - 1.0).abs() < 1e-12, "lowest disk rests on the bar");
        let mean_x: Real = pos.iter().map(|p| p.x).sum::<Real>() / 500.0;
        assert!(mean_x.abs() < 1e-9);
        // No overlaps; the nearest distance is one diameter.
        let mut min_d = Real::INFINITY;
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                min_d = min_d.min((pos[i] - pos[j]).norm());
            }
        }
        assert!((min_d - 2.0).abs() < 1e-9);
        // Round: the outer radius is close to that of a disk of the same area at ν = 0.9069.
        let cy = pos.iter().map(|p| p.y).sum::<Real>() / 500.0;
        let r_out = pos
            .iter()
            .map(|p| (p.x.powi(2) + (p.y - cy).powi(2)).sqrt())
            .fold(0.0, Real::max);
        let r_eq = (500.0 / 0.9069 as Real).sqrt();
        assert!(
            r_out < r_eq + 2.0 && r_out > r_eq - 2.0,
            "r_out={r_out} r_eq={r_eq}"
        );
    }
}
