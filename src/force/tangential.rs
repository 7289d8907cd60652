//! Cundall–Strack tangential friction (docs/friction.md): a spring k_t and
//! a dashpot γ_t on the tangential displacement ξ each contact keeps,
//! capped at the Coulomb limit μ |F_n|, with ξ rescaled to the cap while
//! the contact slides.
//!
//! In the cross-section the tangent of a contact is a line, t = (−n_y, n_x)
//! for the normal n from j to i, so ξ is a scalar along the current t:
//! stored that way it turns with the contact, which is the projection onto
//! the current tangent plane with its length kept (what LAMMPS does in 3D).
//!
//! The stretch advances by the contact's tangential slip over the step
//! just taken (the slip speed of the drift's velocity times that step:
//! the displacement), so a static relaxer whose step changes as it goes
//! (FIRE) builds the same stretch for the same motion as damped dynamics.

use super::history::{ContactState, ContactStore, PairHistory};
use crate::math::Real;

/// The default k_t/k_n (LAMMPS's granular default, docs/friction.md).
pub const STIFFNESS_RATIO: Real = 2.0 / 7.0;

/// The default γ_t/γ_n (LAMMPS's granular default).
pub const DAMPING_RATIO: Real = 0.5;

/// The spring, dashpot and Coulomb limit of one kind of contact
/// (filament–filament or filament–bar).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CundallStrack {
    /// k_t, N/m.
    pub stiffness: Real,
    /// γ_t, kg/s.
    pub damping: Real,
    /// μ: the tangential force is at most μ |F_n|.
    pub coefficient: Real,
}

/// What one particle–particle contact remembers: its tangential
/// displacement ξ along its tangent t and its rolling displacement, m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stretch {
    /// ξ along t (the Cundall–Strack spring).
    pub slide: Real,
    /// The relative rolling displacement (the rolling spring).
    pub roll: Real,
}

impl ContactState for Stretch {
    /// Seen from the other disk both ξ and t change sign, so ξ·t (what is
    /// stored) does not; the rolling displacement a_eff (θ_i − θ_j)
    /// changes sign.
    fn reversed(self) -> Self {
        Self {
            slide: self.slide,
            roll: -self.roll,
        }
    }

    fn store_in(history: &mut PairHistory) -> &mut ContactStore<Self> {
        history.stretch_mut()
    }
}

/// What the law gives for one contact and one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TangentialForce {
    /// F_t along t on disk i (−F_t t on j), N.
    pub force: Real,
    /// Whether the contact slid (the force at the Coulomb limit).
    pub sliding: bool,
}

impl CundallStrack {
    /// No friction: a law whose force is always zero.
    pub const NONE: Self = Self {
        stiffness: 0.0,
        damping: 0.0,
        coefficient: 0.0,
    };

    /// The law per unit length (stiffness and damping) taken over a
    /// length `weight`: the same μ, k_t and γ_t times `weight` (a
    /// quadrature point of the chain model's line contacts).
    pub fn weighted(&self, weight: Real) -> Self {
        Self {
            stiffness: weight * self.stiffness,
            damping: weight * self.damping,
            coefficient: self.coefficient,
        }
    }

    /// The law with k_t = `stiffness_ratio` · k_n and γ_t = `damping_ratio`
    /// · γ_n.
    pub fn from_normal(
        normal_stiffness: Real,
        normal_damping: Real,
        stiffness_ratio: Real,
        damping_ratio: Real,
        coefficient: Real,
    ) -> Self {
        Self {
            stiffness: stiffness_ratio * normal_stiffness,
            damping: damping_ratio * normal_damping,
            coefficient,
        }
    }

    /// Advance the contact's stretch `xi` by `slip` (the tangential
    /// displacement of i's contact point relative to j's along t since the
    /// last evaluation, m), and return the tangential force for the slip
    /// speed `slip_speed` (m/s, for the dashpot) and the normal force
    /// `normal` (N; the limit is μ |normal|).
    ///
    /// Trial force −k_t ξ − γ_t v_t; above the limit the force is the limit
    /// in the trial's direction and ξ is rescaled so that k_t |ξ| = μ |F_n|
    /// (docs/friction.md). A law of zero μ gives no force and keeps no
    /// stretch.
    #[inline(always)]
    pub fn force(
        &self,
        xi: &mut Real,
        slip: Real,
        slip_speed: Real,
        normal: Real,
    ) -> TangentialForce {
        let limit = self.coefficient * normal.abs();
        if limit == 0.0 || self.stiffness == 0.0 {
            *xi = 0.0;
            return TangentialForce {
                force: 0.0,
                sliding: false,
            };
        }
        let stretched = *xi + slip;
        let trial = -self.stiffness * stretched - self.damping * slip_speed;
        if trial.abs() <= limit {
            *xi = stretched;
            TangentialForce {
                force: trial,
                sliding: false,
            }
        } else {
            let force = limit.copysign(trial);
            *xi = -force / self.stiffness;
            TangentialForce {
                force,
                sliding: true,
            }
        }
    }

    /// [`CundallStrack::force`] for a stretch of several components (the
    /// bar's contact in the sliding protocol: along the bar's tangent and
    /// along the tow's axis z; a capsule contact's tangent plane in 3D);
    /// the Coulomb limit caps the force vector's length. Returns the
    /// force's components and whether the contact slid.
    #[inline(always)]
    pub fn force_vec<const N: usize>(
        &self,
        xi: &mut [Real; N],
        slip: &[Real; N],
        slip_speed: &[Real; N],
        normal: Real,
    ) -> ([Real; N], bool) {
        let limit = self.coefficient * normal.abs();
        if limit == 0.0 || self.stiffness == 0.0 {
            *xi = [0.0; N];
            return ([0.0; N], false);
        }
        let mut trial = [0.0; N];
        let mut size2 = 0.0;
        for k in 0..N {
            xi[k] += slip[k];
            trial[k] = -self.stiffness * xi[k] - self.damping * slip_speed[k];
            size2 += trial[k] * trial[k];
        }
        if size2 <= limit * limit {
            (trial, false)
        } else {
            let scale = limit / size2.sqrt();
            for k in 0..N {
                trial[k] *= scale;
                xi[k] = -trial[k] / self.stiffness;
            }
            (trial, true)
        }
    }

    /// The energy the tangential spring stores, ½ k_t ξ², J.
    pub fn energy(&self, xi: Real) -> Real {
        0.5 * self.stiffness * xi * xi
    }
}

/// The slip speed of disk i's contact point relative to disk j's along
/// t = (−n_y, n_x) (n from j to i): (v_i − v_j)·t − (a_i ω_i + a_j ω_j),
/// ω counter-clockwise. For the bar (j fixed, a_j = 0) pass zeros for j.
#[inline(always)]
pub fn slip_speed(
    (nx, ny): (Real, Real),
    (dvx, dvy): (Real, Real),
    (a_i, omega_i): (Real, Real),
    (a_j, omega_j): (Real, Real),
) -> Real {
    -dvx * ny + dvy * nx - (a_i * omega_i + a_j * omega_j)
}

/// The torques of a tangential force F_t (along t on i, −F_t t on j) about
/// the disks' centres, counter-clockwise positive: −a_i F_t and −a_j F_t
/// (the contact point lies at −a_i n from i and at +a_j n from j).
#[inline(always)]
pub fn torques(force: Real, a_i: Real, a_j: Real) -> (Real, Real) {
    (-a_i * force, -a_j * force)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A disk's moment of inertia about its axis, ½ m a² (a filament per
    /// unit length).
    fn inertia(m: Real, a: Real) -> Real {
        0.5 * m * a * a
    }

    #[test]
    fn below_the_limit_the_spring_holds_above_it_the_force_is_mu_n() {
        let law = CundallStrack {
            stiffness: 1.0e3,
            damping: 0.0,
            coefficient: 0.2,
        };
        let mut s: Real = 0.0;
        // 0.1 mm of slip: −0.1 N, under μN = 0.2 N.
        let f = law.force(&mut s, 1e-4, 0.0, 1.0);
        assert_eq!((f.force, f.sliding), (-0.1, false));
        assert_eq!(s, 1e-4);
        // Another 0.2 mm: the trial −0.3 N is capped at −0.2 N and ξ
        // rescaled to 0.2 mm (k_t ξ = μ N).
        let f = law.force(&mut s, 2e-4, 0.0, 1.0);
        assert_eq!((f.force, f.sliding), (-0.2, true));
        assert!((s - 2e-4).abs() < 1e-18);
        // Back the other way: the spring unloads from the cap at once.
        let f = law.force(&mut s, -1e-4, 0.0, 1.0);
        assert!((f.force + 0.1).abs() < 1e-12 && !f.sliding);
        // The limit uses |F_n| and nothing at zero normal force.
        let mut loose = 1e-3;
        let f = law.force(&mut loose, 0.0, 0.0, 0.0);
        assert_eq!((f.force, loose), (0.0, 0.0));
        let s = Stretch {
            slide: 3.0,
            roll: 2.0,
        };
        assert_eq!(
            s.reversed(),
            Stretch {
                slide: 3.0,
                roll: -2.0
            }
        );
        assert!((law.energy(1e-3) - 5e-4).abs() < 1e-15);
        // Two components: the cap is on the vector's length, ξ rescaled
        // along it.
        let mut xi = [0.0, 0.0];
        let (f, sliding) = law.force_vec(&mut xi, &[3e-4, 4e-4], &[0.0, 0.0], 1.0);
        assert!(sliding);
        assert!((f[0] + 0.12).abs() < 1e-12 && (f[1] + 0.16).abs() < 1e-12);
        assert!((xi[0] - 1.2e-4).abs() < 1e-16 && (xi[1] - 1.6e-4).abs() < 1e-16);
    }

    /// The same motion in one step or in a hundred builds the same stretch
    /// and force (the law is in displacements, not in Δt).
    #[test]
    fn the_stretch_does_not_depend_on_how_the_motion_is_cut() {
        let law = CundallStrack {
            stiffness: 2.0e4,
            damping: 0.0,
            coefficient: 0.3,
        };
        let (mut one, mut many): (Real, Real) = (0.0, 0.0);
        let f1 = law.force(&mut one, 1e-5, 0.0, 1.0).force;
        let mut f100 = 0.0;
        for _ in 0..100 {
            f100 = law.force(&mut many, 1e-7, 0.0, 1.0).force;
        }
        assert!((f1 - f100).abs() < 1e-12 * f1.abs(), "{f1} {f100}");
    }

    /// A block on a flat wall (a disk on the bar) with normal load N and a
    /// lateral pull P, the tangential spring critically damped, integrated
    /// with velocity Verlet: below μN it holds, displaced by at most P/k_t,
    /// above it slides with the kinetic force μN, a = (P − μN)/m. (The
    /// critically damped spring overshoots the pull by e⁻² at most, so
    /// P = 0.8 μN stays below the limit throughout.)
    #[test]
    fn a_disk_on_the_bar_holds_below_mu_n_and_slides_above() {
        let (m, n_load, mu, k_t) = (1.0e-6, 1.0e-3, 0.2, 10.0);
        let law = CundallStrack {
            stiffness: k_t,
            damping: 2.0 * (k_t * m).sqrt(),
            coefficient: mu,
        };
        let dt = 0.02 * (m / k_t).sqrt();
        // The disk does not rotate here (a block): its slip is its own motion.
        let run = |pull: Real, steps: usize| {
            let (mut x, mut v, mut s): (Real, Real, Real) = (0.0, 0.0, 0.0);
            let mut f = law.force(&mut s, 0.0, 0.0, n_load).force;
            let mut max_x: Real = 0.0;
            for _ in 0..steps {
                v += 0.5 * dt * (pull + f) / m;
                x += dt * v;
                // The bar's tangent for n = (0, 1) is t = (−1, 0).
                let t_slip = -dt * v;
                f = -law.force(&mut s, t_slip, -v, n_load).force;
                v += 0.5 * dt * (pull + f) / m;
                max_x = max_x.max(x.abs());
            }
            (x, v, max_x)
        };
        let steps = 20_000;
        let hold = 0.8 * mu * n_load;
        let (x, v, reach) = run(hold, steps);
        assert!(
            reach <= hold / k_t * 1.001,
            "held: {reach} against P/k_t = {}",
            hold / k_t
        );
        assert!(
            (x - hold / k_t).abs() < 1e-6 * hold / k_t && v.abs() < 1e-9,
            "at rest on the spring"
        );
        // Sliding: the acceleration over the later half is (P − μN)/m (the
        // first instants stick on the spring).
        let slide = 1.5 * mu * n_load;
        let (_, v_half, _) = run(slide, steps / 2);
        let (_, v, _) = run(slide, steps);
        let a = (v - v_half) / ((steps - steps / 2) as Real * dt);
        let kinetic = slide - m * a;
        assert!(
            (kinetic - mu * n_load).abs() < 1e-9 * mu * n_load,
            "kinetic friction {kinetic} against μN = {}",
            mu * n_load
        );
    }

    /// The normal and tangential speeds of each disk in the oblique impact, m/s.
    const IMPACT: (Real, Real) = (0.1, 0.05);

    /// Two disks in an oblique impact: linear normal spring, the tangential
    /// spring without sliding (μ large), rotation with I = ½ m a².
    /// Returns (tangential restitution of the contact point's slip speed,
    /// kinetic energy after / before).
    fn oblique_impact(stiffness_ratio: Real, mu: Real, normal_damping: Real) -> (Real, Real) {
        // Stiff enough for the overlap to stay small (δ_max = 2 v_n/ω_n ≈
        // 0.45 % of a), as in the tow: the normal's turn during the contact
        // then mixes little of the normal motion into the tangential one.
        let (m, a, k_n) = (1.0e-6, 1.0e-4, 1.0e5);
        let law = CundallStrack::from_normal(k_n, normal_damping, stiffness_ratio, 0.0, mu);
        let i_m = inertia(m, a);
        // Disk i at the origin moving at (vt, −vn) onto disk j below it,
        // which moves the other way; n from j to i is (0, 1), t = (−1, 0).
        let (vn, vt) = IMPACT;
        let mut pos = [(0.0, 2.0 * a + 1e-9), (0.0, 0.0)];
        let mut vel = [(vt, -vn), (-vt, vn)];
        let mut omega = [0.0, 0.0];
        let mut s: Real = 0.0;
        let kinetic = |vel: &[(Real, Real); 2], omega: &[Real; 2]| {
            vel.iter()
                .map(|(x, y)| 0.5 * m * (x * x + y * y))
                .sum::<Real>()
                + omega.iter().map(|w| 0.5 * i_m * w * w).sum::<Real>()
        };
        let before = kinetic(&vel, &omega);
        let reduced = 0.5 * m;
        let t_c = std::f64::consts::PI * (reduced / k_n).sqrt();
        let dt = t_c / 2000.0;
        // (v_i − v_j)·t for t = (−1, 0), no rotation yet.
        let slip_before = -2.0 * vt;
        let mut forces = ([(0.0, 0.0); 2], [0.0; 2]);
        let eval = |pos: &[(Real, Real); 2],
                    vel: &[(Real, Real); 2],
                    omega: &[Real; 2],
                    s: &mut Real,
                    step: Real| {
            let (dx, dy) = (pos[0].0 - pos[1].0, pos[0].1 - pos[1].1);
            let r = dx.hypot(dy);
            let overlap = 2.0 * a - r;
            if overlap <= 0.0 {
                *s = 0.0;
                return (([(0.0, 0.0); 2], [0.0; 2]), None);
            }
            let n = (dx / r, dy / r);
            let dv = (vel[0].0 - vel[1].0, vel[0].1 - vel[1].1);
            let approach = -(dv.0 * n.0 + dv.1 * n.1);
            let f_n = k_n * overlap + normal_damping * approach;
            let w = slip_speed(n, dv, (a, omega[0]), (a, omega[1]));
            let f_t = law.force(s, w * step, w, f_n).force;
            let t = (-n.1, n.0);
            let fi = (f_n * n.0 + f_t * t.0, f_n * n.1 + f_t * t.1);
            let (ti, tj) = torques(f_t, a, a);
            (([fi, (-fi.0, -fi.1)], [ti, tj]), Some(w))
        };
        let mut touched = false;
        for _ in 0..20_000 {
            for k in 0..2 {
                vel[k].0 += 0.5 * dt * forces.0[k].0 / m;
                vel[k].1 += 0.5 * dt * forces.0[k].1 / m;
                omega[k] += 0.5 * dt * forces.1[k] / i_m;
                pos[k].0 += dt * vel[k].0;
                pos[k].1 += dt * vel[k].1;
            }
            // The slip over the step from the half-step velocities.
            let (f, w) = eval(&pos, &vel, &omega, &mut s, dt);
            forces = f;
            for k in 0..2 {
                vel[k].0 += 0.5 * dt * forces.0[k].0 / m;
                vel[k].1 += 0.5 * dt * forces.0[k].1 / m;
                omega[k] += 0.5 * dt * forces.1[k] / i_m;
            }
            match w {
                Some(_) if !touched => touched = true,
                None if touched => break,
                _ => {}
            }
        }
        assert!(touched);
        let n = {
            let (dx, dy) = (pos[0].0 - pos[1].0, pos[0].1 - pos[1].1);
            let r = dx.hypot(dy);
            (dx / r, dy / r)
        };
        let after = slip_speed(
            n,
            (vel[0].0 - vel[1].0, vel[0].1 - vel[1].1),
            (a, omega[0]),
            (a, omega[1]),
        );
        (after / slip_before, kinetic(&vel, &omega) / before)
    }

    /// Sticking throughout, the contact point's slip oscillates at
    /// ω_t = √(k_t/m_t) with m_t = m/6 for two equal disks of mass m (1/m_t
    /// = 2(1 + m a²/I)/m), while the normal contact lasts t_c = π/ω_n,
    /// ω_n = √(2 k_n/m): the tangential restitution is cos(π √(3 k_t/k_n)),
    /// −0.9733 for k_t/k_n = 2/7 and −1 for 1/3 (equal frequencies). The
    /// spring's energy left when the contact opens, ½ m_t w_0² sin²(ω_t t_c),
    /// is what the impact loses without damping.
    #[test]
    fn an_oblique_impact_gives_the_tangential_restitution_of_the_law() {
        let (vn, vt) = IMPACT;
        for ratio in [2.0 / 7.0, 1.0 / 3.0, 0.1] {
            let (e_t, energy) = oblique_impact(ratio, 1e6, 0.0);
            let phase = std::f64::consts::PI * (3.0 * ratio).sqrt();
            assert!(
                (e_t - phase.cos()).abs() < 0.005,
                "k_t/k_n = {ratio}: e_t {e_t} against {}",
                phase.cos()
            );
            let lost = vt * vt / (3.0 * (vt * vt + vn * vn)) * phase.sin().powi(2);
            assert!(
                (1.0 - energy - lost).abs() < 2e-3,
                "k_t/k_n = {ratio}: lost {} against {lost}",
                1.0 - energy
            );
        }
    }

    /// Energy never grows in a frictional collision: with sliding (small
    /// μ) and with normal damping the kinetic energy after is at most the
    /// one before, and sliding dissipates some.
    #[test]
    fn energy_never_grows_in_a_frictional_collision() {
        for (mu, damping) in [(0.05, 0.0), (0.3, 0.0), (0.05, 2e-4), (1e6, 2e-4)] {
            let (_, energy) = oblique_impact(2.0 / 7.0, mu, damping);
            assert!(energy <= 1.0 + 1e-6, "μ {mu}, γ {damping}: {energy}");
            if mu < 1.0 {
                assert!(energy < 0.999, "sliding dissipates: μ {mu}: {energy}");
            }
        }
    }
}
