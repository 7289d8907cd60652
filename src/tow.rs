//! The tow: filament material, the scaling of filaments to particles and the
//! initial circular hexagonal bundle (docs/model.md §1, §3, thesis §4.2.5).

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

/// Filament size distribution (docs/model.md §3, thesis §4.3.4). Radii are
/// relative to the mean radius; the scale factor √(n/N) multiplies all of
/// them (and so the standard deviation too).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum SizeDistribution {
    /// All radii equal to the mean.
    Monodisperse,
    /// Normal with standard deviation `sd` × the mean.
    Normal {
        /// Standard deviation as a fraction of the mean radius.
        sd: Real,
    },
    /// Two sizes: `size_ratio` R_s = a_1/a_2 ≤ 1, number fraction
    /// `small_fraction` n_1 of the small ones, mean radius kept.
    Bidisperse {
        /// Size ratio R_s = a_1/a_2 ≤ 1 of small to large radius.
        size_ratio: Real,
        /// Number fraction n_1 of small particles.
        small_fraction: Real,
    },
}

impl SizeDistribution {
    /// Draw `n` radii of mean `mean_radius` (sizes shuffled over the
    /// particles; bidisperse counts are exact: round(n_1 N) small ones).
    pub fn draw(&self, n: usize, mean_radius: Real, rng: &mut impl rand::Rng) -> Vec<Real> {
        use rand::seq::SliceRandom;
        match *self {
            SizeDistribution::Monodisperse => vec![mean_radius; n],
            SizeDistribution::Normal { sd } => {
                let normal =
                    rand_distr::Normal::new(mean_radius, sd * mean_radius).expect("valid normal");
                (0..n)
                    .map(|_| {
                        loop {
                            let a: Real = rand_distr::Distribution::sample(&normal, rng);
                            if a > 0.0 {
                                break a;
                            }
                        }
                    })
                    .collect()
            }
            SizeDistribution::Bidisperse {
                size_ratio,
                small_fraction,
            } => {
                let large = mean_radius / (small_fraction * size_ratio + 1.0 - small_fraction);
                let small = size_ratio * large;
                let n_small = (small_fraction * n as Real).round() as usize;
                let mut radii: Vec<Real> = (0..n)
                    .map(|i| if i < n_small { small } else { large })
                    .collect();
                radii.shuffle(rng);
                radii
            }
        }
    }
}

/// Moments of a set of radii and the dimensionless ratios of Ogarko &
/// Luding: A = ⟨a⟩²/⟨a²⟩, O_1 = ⟨a⟩⟨a²⟩/⟨a³⟩, O_2 = ⟨a²⟩³/⟨a³⟩².
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RadiusMoments {
    /// First moment ⟨a⟩, in the radii's unit (m; µm once scaled).
    pub mean: Real,
    /// Second moment ⟨a²⟩, in that unit squared.
    pub second: Real,
    /// Third moment ⟨a³⟩, in that unit cubed.
    pub third: Real,
    /// A = ⟨a⟩²/⟨a²⟩.
    pub a: Real,
    /// O_1 = ⟨a⟩⟨a²⟩/⟨a³⟩.
    pub o1: Real,
    /// O_2 = ⟨a²⟩³/⟨a³⟩².
    pub o2: Real,
}

impl RadiusMoments {
    /// Moments and ratios from the moments ⟨a⟩, ⟨a²⟩, ⟨a³⟩.
    pub fn from_moments(m1: Real, m2: Real, m3: Real) -> Self {
        Self {
            mean: m1,
            second: m2,
            third: m3,
            a: m1 * m1 / m2,
            o1: m1 * m2 / m3,
            o2: m2.powi(3) / (m3 * m3),
        }
    }

    /// Moments and ratios of the radii `radii`.
    pub fn of(radii: &[Real]) -> Self {
        let n = radii.len() as Real;
        let m = |k: i32| radii.iter().map(|a| a.powi(k)).sum::<Real>() / n;
        Self::from_moments(m(1), m(2), m(3))
    }

    /// The same moments for radii in units of `1/factor` (e.g. 1e6: µm).
    pub fn scaled(&self, factor: Real) -> Self {
        Self {
            mean: self.mean * factor,
            second: self.second * factor.powi(2),
            third: self.third * factor.powi(3),
            ..*self
        }
    }

    /// Analytic moments of a normal distribution of mean μ and sd σ.
    pub fn of_normal(mean: Real, sd: Real) -> Self {
        let v = sd * sd;
        Self::from_moments(mean, mean * mean + v, mean.powi(3) + 3.0 * mean * v)
    }

    /// The equivalent bidisperse system (Ogarko & Luding): the two-size
    /// mixture with the same ⟨a⟩, ⟨a²⟩, ⟨a³⟩ — hence the same A, O_1, O_2.
    /// Its sizes are the nodes of the two-point Gauss quadrature of the
    /// distribution (roots of x² + b x + c orthogonal to 1 and x).
    /// Returns `(size_ratio, small_fraction)`.
    pub fn equivalent_bidisperse(&self) -> (Real, Real) {
        let (m1, m2, m3) = (self.mean, self.second, self.third);
        let var = m2 - m1 * m1;
        assert!(
            var > 0.0,
            "a monodisperse distribution has no bidisperse equivalent"
        );
        let b = (m1 * m2 - m3) / var;
        let c = -m2 - b * m1;
        let disc = (b * b - 4.0 * c).sqrt();
        let (small, large) = ((-b - disc) / 2.0, (-b + disc) / 2.0);
        let small_fraction = (large - m1) / (large - small);
        (small / large, small_fraction)
    }
}

#[cfg(test)]
mod distribution_tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn normal_sampler_matches_mean_and_sd() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let r = SizeDistribution::Normal { sd: 0.0956 / 6.99 }.draw(200_000, 8.56, &mut rng);
        let m = RadiusMoments::of(&r);
        let sd = (m.second - m.mean * m.mean).sqrt();
        // Standard errors: σ/√n = 2.6e-4 on the mean, ~1.9e-4 on the sd.
        assert!((m.mean - 8.56).abs() < 1.5e-3, "mean {}", m.mean);
        assert!((sd - 8.56 * 0.0956 / 6.99).abs() < 1.5e-3, "sd {sd}");
    }

    #[test]
    fn equivalent_bidisperse_reproduces_the_moments() {
        // T300 (docs/model.md §3): R_s = 0.973, n_1 = 0.5.
        let m = RadiusMoments::of_normal(3.495, 0.0478);
        let (rs, n1) = m.equivalent_bidisperse();
        assert!((rs - 0.973).abs() < 5e-4, "R_s = {rs}");
        assert!((n1 - 0.5).abs() < 1e-9, "n_1 = {n1}");
        // A skewed source: a lognormal-like sample.
        let radii: Vec<Real> = (0..1000)
            .map(|k| 1.0 + 0.3 * ((k as Real) / 1000.0).powi(3))
            .collect();
        for src in [m, RadiusMoments::of(&radii)] {
            let (rs, n1) = src.equivalent_bidisperse();
            let large = src.mean / (n1 * rs + 1.0 - n1);
            let small = rs * large;
            let m = |k: i32| n1 * small.powi(k) + (1.0 - n1) * large.powi(k);
            let eq = RadiusMoments::from_moments(m(1), m(2), m(3));
            assert!((eq.mean - src.mean).abs() < 1e-4 * src.mean);
            assert!(
                (eq.a - src.a).abs() < 1e-4
                    && (eq.o1 - src.o1).abs() < 1e-4
                    && (eq.o2 - src.o2).abs() < 1e-4
            );
        }
    }

    #[test]
    fn bidisperse_draw_has_exact_counts_and_mean() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let r = SizeDistribution::Bidisperse {
            size_ratio: 0.9,
            small_fraction: 0.5,
        }
        .draw(500, 1.0, &mut rng);
        let small = r.iter().filter(|&&a| a < 1.0).count();
        assert_eq!(small, 250);
        assert!((RadiusMoments::of(&r).mean - 1.0).abs() < 1e-12);
        let large = r.iter().cloned().fold(0.0, Real::max);
        let least = r.iter().cloned().fold(Real::INFINITY, Real::min);
        assert!((least / large - 0.9).abs() < 1e-12);
        assert_ne!(
            r[..250].iter().filter(|&&a| a < 1.0).count(),
            250,
            "shuffled"
        );
    }
}
