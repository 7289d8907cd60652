//! Tension in the filaments and the force it exerts on the cross-section
//! (MODEL.md §4 "Tension", thesis §4.2.4, §4.3.2).
//!
//! Each particle is tied to one point on each clamp; the clamp bundle's
//! centroid sits at (0, −h), a free length `z` away along the tow. The force
//! is `F = −T_i Σ_s Δ_s / d_i^s` with `Δ_s = (x_i − x_i^s, y_i − y_i^s)` and
//! `d_i^s = √(Δx² + Δy² + z²)`, i.e. `−T_i ∇(d_left + d_right)`.

use crate::math::Real;
use crate::particles::Particles;

/// How the tension is shared between the filaments.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum TensionModel {
    /// `T_i = T/N` for every particle (§4.2.2).
    Constant { total: Real },
}

impl TensionModel {
    /// Total tension T in the tow (one side), N.
    pub fn total(&self) -> Real {
        match *self {
            TensionModel::Constant { total } => total,
        }
    }

    /// Set `p.tension` for the current configuration.
    pub fn update(&self, p: &mut Particles) {
        match *self {
            TensionModel::Constant { total } => {
                let t = total / p.len() as Real;
                p.tension.fill(t);
            }
        }
    }

    /// True when the tensions depend on the positions (and must be updated
    /// every force evaluation).
    pub fn is_dynamic(&self) -> bool {
        match self {
            TensionModel::Constant { .. } => false,
        }
    }
}

/// How filaments are held at the two side bars.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClampModel {
    /// Every filament at the clamp centroid (the simplified model).
    Point,
}

impl ClampModel {
    /// Set the clamp offsets of every particle from the initial bundle
    /// (positions relative to its centroid).
    pub fn assign(&self, p: &mut Particles) {
        match self {
            ClampModel::Point => {
                p.clamp_left_x.fill(0.0);
                p.clamp_left_y.fill(0.0);
                p.clamp_right_x.fill(0.0);
                p.clamp_right_y.fill(0.0);
            }
        }
    }
}

/// Where the clamps are for the current height.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ClampPlacement {
    /// y of the clamp bundle's centroid: −h, m.
    pub centroid_y: Real,
    /// Horizontal free length z between tangent point and clamp, m.
    pub z: Real,
}

/// Add `−T_i Σ_s Δ_s/d_s` to (fx, fy).
pub fn add_tension_forces(p: &Particles, clamp: &ClampPlacement, fx: &mut [Real], fy: &mut [Real]) {
    let z2 = clamp.z * clamp.z;
    let cy = clamp.centroid_y;
    let n = p.len();
    let (x, y, t) = (&p.x[..n], &p.y[..n], &p.tension[..n]);
    let (lx, ly, rx, ry) = (
        &p.clamp_left_x[..n],
        &p.clamp_left_y[..n],
        &p.clamp_right_x[..n],
        &p.clamp_right_y[..n],
    );
    let (fx, fy) = (&mut fx[..n], &mut fy[..n]);
    for i in 0..n {
        let dxl = x[i] - lx[i];
        let dyl = y[i] - (cy + ly[i]);
        let dxr = x[i] - rx[i];
        let dyr = y[i] - (cy + ry[i]);
        let inv_l = 1.0 / (dxl * dxl + dyl * dyl + z2).sqrt();
        let inv_r = 1.0 / (dxr * dxr + dyr * dyr + z2).sqrt();
        fx[i] -= t[i] * (dxl * inv_l + dxr * inv_r);
        fy[i] -= t[i] * (dyl * inv_l + dyr * inv_r);
    }
}

/// Free lengths `d_left + d_right` of particle i (for tests and the strain model).
pub fn free_lengths(p: &Particles, clamp: &ClampPlacement, i: usize) -> (Real, Real) {
    let z2 = clamp.z * clamp.z;
    let dl = ((p.x[i] - p.clamp_left_x[i]).powi(2)
        + (p.y[i] - clamp.centroid_y - p.clamp_left_y[i]).powi(2)
        + z2)
        .sqrt();
    let dr = ((p.x[i] - p.clamp_right_x[i]).powi(2)
        + (p.y[i] - clamp.centroid_y - p.clamp_right_y[i]).powi(2)
        + z2)
        .sqrt();
    (dl, dr)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_is_minus_tension_times_gradient_of_free_lengths() {
        let mut p = Particles::new(
            vec![0.4e-3, -1.1e-3],
            vec![0.05e-3, 0.2e-3],
            vec![8e-6; 2],
            vec![1.0; 2],
        );
        p.tension = vec![3.9e-3, 2.0e-3];
        // Distinct clamp points on the two sides, as a twisted clamp has.
        p.clamp_left_x = vec![0.02e-3, -0.03e-3];
        p.clamp_left_y = vec![0.01e-3, 0.04e-3];
        p.clamp_right_x = vec![-0.05e-3, 0.01e-3];
        p.clamp_right_y = vec![0.02e-3, -0.02e-3];
        let clamp = ClampPlacement {
            centroid_y: -10e-3,
            z: 95.9e-3,
        };
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_tension_forces(&p, &clamp, &mut fx, &mut fy);
        let h = 1e-9;
        for i in 0..2 {
            let len = |p: &Particles| {
                let (l, r) = free_lengths(p, &clamp, i);
                l + r
            };
            let mut q = p.clone();
            q.x[i] += h;
            let lxp = len(&q);
            q.x[i] -= 2.0 * h;
            let lxm = len(&q);
            let mut q = p.clone();
            q.y[i] += h;
            let lyp = len(&q);
            q.y[i] -= 2.0 * h;
            let lym = len(&q);
            let gx = (lxp - lxm) / (2.0 * h);
            let gy = (lyp - lym) / (2.0 * h);
            let (ex, ey) = (-p.tension[i] * gx, -p.tension[i] * gy);
            assert!(
                (fx[i] - ex).abs() < 1e-6 * fy[i].abs(),
                "fx {} vs {}",
                fx[i],
                ex
            );
            assert!(
                (fy[i] - ey).abs() < 1e-6 * fy[i].abs(),
                "fy {} vs {}",
                fy[i],
                ey
            );
        }
        // The point-clamp limit: y-force is −2 T (y + h)/d (eq. 4.13).
        let mut q = p.clone();
        ClampModel::Point.assign(&mut q);
        let mut fx = vec![0.0; 2];
        let mut fy = vec![0.0; 2];
        add_tension_forces(&q, &clamp, &mut fx, &mut fy);
        let d = (q.x[0].powi(2) + (q.y[0] + 10e-3).powi(2) + clamp.z.powi(2)).sqrt();
        assert!((fy[0] + 2.0 * q.tension[0] * (q.y[0] + 10e-3) / d).abs() < 1e-15);
        assert!((fx[0] + 2.0 * q.tension[0] * q.x[0] / d).abs() < 1e-15);
    }

    #[test]
    fn constant_tension_shares_the_load() {
        let mut p = Particles::new(vec![0.0; 4], vec![0.0; 4], vec![1.0; 4], vec![1.0; 4]);
        TensionModel::Constant { total: 2.0 }.update(&mut p);
        assert_eq!(p.tension, vec![0.5; 4]);
    }
}
