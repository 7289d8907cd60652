//! FIRE's coarse lateral preconditioner (docs/performance.md, "The coarse
//! lateral preconditioner").
//!
//! A tow's slowest motion is its sideways flow: whole stretches of the pile
//! sliding along the bar against the tension's weak lateral trap (~10⁶
//! times softer than a contact), the mode whose period in iterations sets
//! FIRE's iteration count. The pile is cut into vertical slices one
//! largest diameter wide, so that contacts join neighbouring slices only.
//! The slices' lateral translations form a chain with stiffness
//! `A = R Hₓₓ Rᵀ` (R sums a slice): the contacts between two slices,
//! `k nₓ²` each (pairs within the neighbour list's skin of touching count
//! too, so that a contact forming before the next rebuild finds the chain
//! no softer than itself, see [`REBUILD_EVERY`]), and on each slice the
//! tension's lateral stiffness at fixed ΔL (at least [`ONSITE_FLOOR`] of
//! the mean, for slack filaments). FIRE's kick then uses the inverse mass
//!
//! `M⁻¹ = diag(1/mᵢ) + g ω_c² Rᵀ A⁻¹ R`,  `ω_c² = k / m̄`,
//!
//! so a slice's share of the lateral force moves the chain as the chain's
//! static response would, at a fraction √g of a contact's frequency,
//! instead of at the trap's. `M` is symmetric positive definite: FIRE's
//! power test `F·v` still descends the same energy and the stop is the
//! same residual test of the real forces. FIRE's mixing and the energy
//! guard use the metric's kinetic energy `½ vᵀ M v` (Woodbury's identity,
//! [`LateralCoarse::metric_kinetic_x`]); with the Euclidean one the mixing
//! pumped energy into the slices and FIRE restarted ten times as often.
//! No particle moves more than [`MAX_STEP`] skins in one iteration (a
//! stretch cut off by a gap would otherwise cross it at once). Each
//! iteration costs two O(N) passes on the chunks and two tridiagonal
//! solves more, a rebuild every [`REBUILD_EVERY`] iterations one pass over
//! the neighbour list.

use crate::force::ForceField;
use crate::force::pairs::{Pair, PairVisitor, visit_pairs};
use crate::force::tension::{TensionModel, free_lengths};
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::parallel::Chunk;
use crate::particles::Particles;

/// Slice width in largest particle diameters: 1, the narrowest for which
/// every contact joins a slice to itself or to a neighbour (measured with
/// a first version: 1.5 and 2 diameters took 2 and 13 times more
/// iterations).
pub const SLICE_DIAMETERS: Real = 1.0;

/// Iterations between rebuilds of the chain, which is also rebuilt at
/// every rebuild of the neighbour list (that re-sorts the particles).
/// Between list rebuilds no particle moves more than half the skin, so
/// no pair closes by more than the skin: a contact that forms is in the
/// chain already (it counts every pair within the skin of touching), and the periodic rebuild only drops contacts that
/// opened (the chain is then stiffer than the pile: slower, never
/// unstable) and refreshes the tension's stiffness. Measured (N = 3000,
/// z_c = 96.2 mm, 2 seeds): every 10 and every 100 iterations take the
/// same iterations, 100 about 5 % less time per iteration.
pub const REBUILD_EVERY: u64 = 100;

/// The most a particle may move in one iteration, in neighbour-list skins.
/// A stretch of the pile cut off by a gap wider than the skin has only its
/// trap in the chain: its static response can be many radii, and without
/// a cap it crossed the gap in a few iterations and hit its neighbour
/// (measured at N = 3000: overlaps of 0.6–1.3 radii and divergences in
/// the default case at h = 20 mm, the bundle, randomized and twisted
/// clamps). Plain FIRE moves far less per iteration.
pub const MAX_STEP: Real = 0.1;

/// Each slice's lateral stiffness is at least this share of the tow's
/// mean per particle times its particles (see [`LateralCoarse::build`]).
pub const ONSITE_FLOOR: Real = 0.1;

/// The default gain g (see [`gain_by_default`]).
pub const DEFAULT_GAIN: Real = 0.1;

/// The smallest monodisperse tow for which the preconditioner is on by
/// default (a polydisperse one has it at any size).
pub const COARSE_AUTO_PARTICLES: usize = 1000;

/// The gain a run without an explicit `solver.fire_coarse_gain` uses:
/// [`DEFAULT_GAIN`] without cohesion and without bar friction for a
/// polydisperse tow, or a monodisperse one of at least
/// [`COARSE_AUTO_PARTICLES`] particles; else 0 (off). Measured
/// (docs/performance.md, "The preconditioner at 500 particles"): at 500
/// polydisperse particles (7 cases, 6 seeds) 3–5 times fewer iterations,
/// mean spreads within 1.7 % (about one seed sd) except z_c = 35 mm with
/// high stiffness, which moves up to 7.7 % towards damped dynamics; the
/// 500-particle monodisperse crystal jumps between column counts with
/// any change of path (+1.0 and +1.6 % in the default case), so it keeps
/// plain FIRE. With cohesion the glue's reference force F_a builds up over
/// a fixed number of iterations (§4.3.5), so a pile that flows in fewer
/// iterations spreads before the glue holds it: the sized tow at N = 3000 settled to 1.23 mm with the
/// preconditioner and 0.69 mm without (the soft start stays off with
/// cohesion for the same reason). Bar friction is not conservative and
/// not in the chain: FIRE with μ = 0.1 at N = 3000 stopped unconverged
/// either way, with the preconditioner at residuals 17–180 times larger
/// and a pile that hardly spread (0.41 against 1.03 mm at h = 5 mm).
pub fn gain_by_default(
    particles: usize,
    polydisperse: bool,
    cohesion: Real,
    wall_friction: Real,
) -> Real {
    if (polydisperse || particles >= COARSE_AUTO_PARTICLES)
        && cohesion == 0.0
        && wall_friction == 0.0
    {
        DEFAULT_GAIN
    } else {
        0.0
    }
}

/// A symmetric tridiagonal matrix `tridiag(−off, diag, −off)`, factorised
/// (Thomas): pivots `p_s = d_s − off_{s−1}² / p_{s−1}`, kept as
/// reciprocals and `off_s / p_s` (no division in a solve).
#[derive(Clone, Debug, Default)]
struct Chain {
    off: Vec<Real>,
    inv_pivot: Vec<Real>,
    ratio: Vec<Real>,
}

impl Chain {
    fn factor(&mut self, diag: &[Real], off: &[Real]) {
        self.off.clear();
        self.off.extend_from_slice(off);
        self.inv_pivot.clear();
        self.ratio.clear();
        let mut pivot: Real = 0.0;
        for (s, &d) in diag.iter().enumerate() {
            pivot = if s == 0 {
                d
            } else {
                d - off[s - 1] * off[s - 1] / pivot
            };
            self.inv_pivot.push(1.0 / pivot);
            self.ratio.push(off[s] / pivot);
        }
    }

    /// Solve in place.
    fn solve(&self, b: &mut [Real]) {
        let m = b.len();
        // Forward: b_s ← (b_s + off_{s−1} b_{s−1}) / p_s (off_{−1} = 0).
        let mut prev = 0.0;
        let mut carry_off = 0.0;
        for ((x, &ip), &o) in b.iter_mut().zip(&self.inv_pivot).zip(&self.off) {
            *x = (*x + carry_off * prev) * ip;
            prev = *x;
            carry_off = o;
        }
        for s in (0..m.saturating_sub(1)).rev() {
            b[s] += self.ratio[s] * b[s + 1];
        }
    }
}

/// Per slice (`slices` of them), the sum of `values` over the particles
/// whose slices `slice_of` gives, in order.
fn slice_sums(slice_of: &[u32], slices: usize, values: impl Iterator<Item = Real>) -> Vec<Real> {
    let mut sums = vec![0.0; slices];
    for (&s, v) in slice_of.iter().zip(values) {
        sums[s as usize] += v;
    }
    sums
}

/// `out` ← the per-chunk sums added up in chunk order.
fn add_parts(out: &mut [Real], parts: &[Vec<Real>]) {
    out.fill(0.0);
    for sums in parts {
        for (o, x) in out.iter_mut().zip(sums) {
            *o += x;
        }
    }
}

/// The slice chain of one state, rebuilt now and then.
#[derive(Clone, Debug, Default)]
pub struct LateralCoarse {
    /// g.
    gain: Real,
    /// Slice of each particle (storage order at the build).
    slice_of: Vec<u32>,
    /// The chain's stiffness A, N/m, factorised.
    stiffness: Chain,
    /// `A / (g ω_c²) + diag(slice masses)`, kg, factorised.
    inertia: Chain,
    /// Per slice scratch: summed force, then acceleration; momenta.
    work: Vec<Real>,
    momenta: Vec<Real>,
    /// g ω_c², 1/s².
    rate: Real,
    /// The list's rebuild count at the build.
    built_at_rebuild: u64,
    /// Iteration of the build.
    built_at: u64,
    /// Kicks whose step was capped ([`MAX_STEP`]).
    pub capped: u64,
}

impl LateralCoarse {
    /// A preconditioner of gain `gain` (0 … 1; docs/model.md §6.5).
    pub fn new(gain: Real) -> Self {
        Self {
            gain,
            ..Default::default()
        }
    }

    /// Rebuild when the particles were re-sorted or the chain is
    /// [`REBUILD_EVERY`] iterations old (`list` up to date).
    pub fn refresh(&mut self, field: &ForceField, p: &Particles, list: &VerletList, it: u64) {
        if self.slice_of.len() != p.len()
            || self.built_at_rebuild != list.rebuilds
            || it >= self.built_at + REBUILD_EVERY
        {
            self.build(field, p, list, it);
        }
    }

    /// Build the chain for the current state.
    pub fn build(&mut self, field: &ForceField, p: &Particles, list: &VerletList, it: u64) {
        let n = p.len();
        self.built_at_rebuild = list.rebuilds;
        self.built_at = it;
        self.slice_of.clear();
        if n == 0 {
            return;
        }
        let a_max = p.radius.iter().cloned().fold(0.0, Real::max);
        let width = SLICE_DIAMETERS * 2.0 * a_max;
        let x_min = p.x.iter().cloned().fold(Real::INFINITY, Real::min);
        let x_max = p.x.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
        let slices = ((x_max - x_min) / width) as usize + 1;
        self.slice_of.extend(
            p.x.iter()
                .map(|&x| (((x - x_min) / width) as usize).min(slices - 1) as u32),
        );
        let mut diag = vec![0.0; slices];
        let mut off = vec![0.0; slices];
        let mut count = vec![0u32; slices];
        // On each slice: −∂Fₓ/∂x of the tension at fixed ΔL,
        // T Σ_s (1/d_s − Δx_s²/d_s³) + c (Σ_s Δx_s/d_s)² for a taut
        // strain-model filament.
        let strain = match field.tension {
            TensionModel::Strain(s) => Some(s),
            TensionModel::Constant { .. } => None,
        };
        for i in 0..n {
            let (dl, dr) = free_lengths(p, &field.clamp, i);
            let (el, er) = (p.x[i] - p.clamp_left_x[i], p.x[i] - p.clamp_right_x[i]);
            let t = p.tension[i];
            let mut k =
                t * (1.0 / dl - el * el / (dl * dl * dl) + 1.0 / dr - er * er / (dr * dr * dr));
            if let Some(s) = strain
                && t > 0.0
            {
                let g = el / dl + er / dr;
                k += s.stiffness(p.radius[i]) * g * g;
            }
            diag[self.slice_of[i] as usize] += k.max(0.0);
            count[self.slice_of[i] as usize] += 1;
        }
        // Slack filaments hold nothing: a stretch of slices without a taut
        // one would be a free body of the chain (a zero pivot, measured: a
        // NaN at z_c = 35 mm, N = 500). Every slice keeps at least
        // [`ONSITE_FLOOR`] of the tow's mean lateral stiffness per particle;
        // an empty one (a gap in the pile, no pairs either) a pivot of its
        // own.
        let k_c = field.contact.stiffness();
        let floor = 1e-9 * k_c;
        let least = (ONSITE_FLOOR * diag.iter().sum::<Real>() / n as Real).max(floor);
        for (d, &c) in diag.iter_mut().zip(&count) {
            *d = d.max(if c > 0 { least * c as Real } else { floor });
        }
        // Between neighbouring slices: k nₓ² per contact or pair within the
        // skin of touching.
        struct Couplings<'a> {
            slice_of: &'a [u32],
            k_c: Real,
            diag: &'a mut [Real],
            off: &'a mut [Real],
        }
        impl PairVisitor for Couplings<'_> {
            fn pair(&mut self, pair: &Pair) {
                let (si, sj) = (
                    self.slice_of[pair.i] as usize,
                    self.slice_of[pair.j] as usize,
                );
                if si.abs_diff(sj) == 1 {
                    let k = self.k_c * pair.dx * pair.dx / pair.r2;
                    self.off[si.min(sj)] += k;
                    self.diag[si] += k;
                    self.diag[sj] += k;
                }
            }
        }
        let mut couplings = Couplings {
            slice_of: &self.slice_of,
            k_c,
            diag: &mut diag,
            off: &mut off,
        };
        visit_pairs(p, list, 0..n, list.skin, &mut couplings);
        let mean_inv_m = p.inv_mass.iter().sum::<Real>() / n as Real;
        self.rate = self.gain * k_c * mean_inv_m;
        self.stiffness.factor(&diag, &off);
        let mut slice_mass = vec![0.0; slices];
        for (&s, &m) in self.slice_of.iter().zip(&p.mass) {
            slice_mass[s as usize] += m;
        }
        let inertia_diag: Vec<Real> = diag
            .iter()
            .zip(&slice_mass)
            .map(|(d, m)| d / self.rate + m)
            .collect();
        let inertia_off: Vec<Real> = off.iter().map(|o| o / self.rate).collect();
        self.inertia.factor(&inertia_diag, &inertia_off);
        self.work.resize(slices, 0.0);
        self.momenta.resize(slices, 0.0);
    }

    /// The per-slice lateral accelerations `g ω_c² A⁻¹ R fx`, m/s², the
    /// slice sums on the list's chunks, combined in chunk order (the same
    /// bits for any thread count).
    pub fn accelerations(&mut self, fx: &[Real], chunks: &[Chunk]) -> &[Real] {
        let slices = self.work.len();
        let parts = crate::parallel::map_chunks(chunks.len(), |c| {
            let r = chunks[c].start..chunks[c].end;
            slice_sums(&self.slice_of[r.clone()], slices, fx[r].iter().copied())
        });
        add_parts(&mut self.work, &parts);
        let w = &mut self.work;
        self.stiffness.solve(w);
        for v in w.iter_mut() {
            *v *= self.rate;
        }
        &self.work
    }

    /// `vₓᵀ M vₓ` of the lateral velocities in the preconditioned metric
    /// (the y part is `Σ m v_y²`): by Woodbury's identity
    /// `Σ m vₓ² − pᵀ (A/(g ω_c²) + diag M_s)⁻¹ p`, p the slices' momenta
    /// and M_s their masses, J × 2.
    pub fn metric_kinetic_x(&mut self, vx: &[Real], mass: &[Real]) -> Real {
        self.momenta.fill(0.0);
        let mut plain = 0.0;
        for ((v, m), &s) in vx.iter().zip(mass).zip(&self.slice_of) {
            self.momenta[s as usize] += m * v;
            plain += m * v * v;
        }
        plain - self.coupled_kinetic()
    }

    /// `pᵀ (A/(g ω_c²) + diag M_s)⁻¹ p` of the slices' momenta in
    /// `self.momenta`.
    fn coupled_kinetic(&mut self) -> Real {
        let (w, momenta) = (&mut self.work, &self.momenta);
        w.copy_from_slice(momenta);
        self.inertia.solve(w);
        momenta.iter().zip(w.iter()).map(|(p, q)| p * q).sum()
    }

    /// FIRE's kick with the preconditioned inverse mass, `v += Δt M⁻¹F`
    /// (the chain `list`'s current one, see [`LateralCoarse::refresh`]).
    /// Leaves `m M⁻¹F` in `p.fx` (the direction FIRE mixes in) and returns
    /// `(vᵀ M v, Fᵀ M⁻¹ F)` after the kick.
    pub fn kick(&mut self, p: &mut Particles, list: &VerletList, dt: Real) -> (Real, Real) {
        self.accelerations(&p.fx, list.chunks());
        let (accel, slice_of) = (&self.work, &self.slice_of);
        let slices = accel.len();
        let (fy, inv_m, mass) = (&p.fy, &p.inv_mass, &p.mass);
        let per_chunk = crate::parallel::for_chunks(
            list.chunks(),
            [&mut p.vx, &mut p.vy, &mut p.fx],
            |c, [vx, vy, fx]| {
                let (mut v2, mut fg, mut fastest) = (0.0, 0.0, 0.0);
                // The slices' momenta of this chunk, for vᵀ M v.
                let mut momenta = vec![0.0; slices];
                let r = c.start..c.end;
                let (fy, inv_m, mass) = (&fy[r.clone()], &inv_m[r.clone()], &mass[r.clone()]);
                let slice = &slice_of[r];
                let (vx, vy, fx) = (&mut vx[..c.len()], &mut vy[..c.len()], &mut fx[..c.len()]);
                for l in 0..c.len() {
                    let a = accel[slice[l] as usize];
                    // F·M⁻¹F, M⁻¹F = F/m + a in x.
                    fg += fx[l] * (fx[l] * inv_m[l] + a) + fy[l] * fy[l] * inv_m[l];
                    fx[l] += mass[l] * a;
                    vx[l] += dt * fx[l] * inv_m[l];
                    vy[l] += dt * fy[l] * inv_m[l];
                    let speed2 = vx[l] * vx[l] + vy[l] * vy[l];
                    v2 += mass[l] * speed2;
                    fastest = Real::max(fastest, speed2);
                    momenta[slice[l] as usize] += mass[l] * vx[l];
                }
                ([v2, fg, 0.0, fastest], momenta)
            },
        );
        let sums: Vec<_> = per_chunk.iter().map(|(acc, _)| *acc).collect();
        let sums = crate::parallel::combine_all(&sums);
        let parts: Vec<_> = per_chunk.into_iter().map(|(_, m)| m).collect();
        add_parts(&mut self.momenta, &parts);
        // vᵀ M v is a difference of two sums, which round-off can take
        // below zero when v is almost all coarse.
        let mut vmv = (sums[0] - self.coupled_kinetic()).max(0.0);
        // The largest step: no particle moves more than MAX_STEP skins in
        // one iteration (the velocities scaled down together, which only
        // removes kinetic energy).
        let limit = MAX_STEP * list.skin;
        let step = dt * sums[3].sqrt();
        if step > limit {
            let scale = limit / step;
            crate::parallel::for_chunks(list.chunks(), [&mut p.vx, &mut p.vy], |c, [vx, vy]| {
                for (x, y) in vx[..c.len()].iter_mut().zip(&mut vy[..c.len()]) {
                    *x *= scale;
                    *y *= scale;
                }
            });
            vmv *= scale * scale;
            self.capped += 1;
        }
        (vmv, sums[1].max(0.0))
    }

    /// The metric's kinetic energy `½ vᵀ M v` of `p`, J.
    pub fn metric_kinetic_energy(&mut self, p: &Particles) -> Real {
        let vy2: Real = p.vy.iter().zip(&p.mass).map(|(v, m)| m * v * v).sum();
        0.5 * (vy2 + self.metric_kinetic_x(&p.vx, &p.mass))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_solve_inverts_the_tridiagonal_matrix() {
        let diag = [5.0, 7.0, 4.0, 6.0];
        let off = [2.0, 3.0, 1.5, 0.0];
        let mut c = Chain::default();
        c.factor(&diag, &off);
        let b = [1.0, -2.0, 0.5, 3.0];
        let mut u = b;
        c.solve(&mut u);
        for s in 0..4 {
            let mut au = diag[s] * u[s];
            if s > 0 {
                au -= off[s - 1] * u[s - 1];
            }
            if s < 3 {
                au -= off[s] * u[s + 1];
            }
            assert!((au - b[s]).abs() < 1e-12, "row {s}: {au} vs {}", b[s]);
        }
    }

    /// Dense Gauss–Jordan inverse (test only).
    fn inverse(mut a: Vec<Vec<Real>>) -> Vec<Vec<Real>> {
        let n = a.len();
        let mut inv: Vec<Vec<Real>> = (0..n)
            .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
            .collect();
        for c in 0..n {
            let piv = a[c][c];
            for j in 0..n {
                a[c][j] /= piv;
                inv[c][j] /= piv;
            }
            for r in 0..n {
                if r != c {
                    let f = a[r][c];
                    for j in 0..n {
                        a[r][j] -= f * a[c][j];
                        inv[r][j] -= f * inv[c][j];
                    }
                }
            }
        }
        inv
    }

    /// The Woodbury form of `vᵀ M v` equals the metric built by brute
    /// force: M = (diag(1/m) + rate Rᵀ A⁻¹ R)⁻¹ on five particles in three
    /// slices.
    #[test]
    fn the_metric_kinetic_energy_is_that_of_the_preconditioned_mass() {
        let mass = [1.0, 2.0, 1.5, 0.5, 3.0];
        let slice_of = vec![0u32, 0, 1, 2, 2];
        let diag = [4.0, 9.0, 5.0];
        let off = [3.0, 2.0, 0.0];
        let rate = 0.7;
        let mut c = LateralCoarse {
            slice_of: slice_of.clone(),
            rate,
            work: vec![0.0; 3],
            momenta: vec![0.0; 3],
            ..Default::default()
        };
        c.stiffness.factor(&diag, &off);
        let slice_mass = [3.0, 1.5, 3.5];
        let idiag: Vec<Real> = (0..3).map(|s| diag[s] / rate + slice_mass[s]).collect();
        let ioff: Vec<Real> = off.iter().map(|o| o / rate).collect();
        c.inertia.factor(&idiag, &ioff);
        // Dense A⁻¹, then M⁻¹ and M.
        let a: Vec<Vec<Real>> = (0..3)
            .map(|s| {
                (0..3)
                    .map(|t| {
                        if s == t {
                            diag[s]
                        } else if s.abs_diff(t) == 1 {
                            -off[s.min(t)]
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let a_inv = inverse(a);
        let m_inv: Vec<Vec<Real>> = (0..5)
            .map(|i| {
                (0..5)
                    .map(|j| {
                        let own = if i == j { 1.0 / mass[i] } else { 0.0 };
                        own + rate * a_inv[slice_of[i] as usize][slice_of[j] as usize]
                    })
                    .collect()
            })
            .collect();
        let m = inverse(m_inv.clone());
        let v = [0.3, -1.2, 0.8, 2.0, -0.4];
        let brute: Real = (0..5)
            .map(|i| (0..5).map(|j| v[i] * m[i][j] * v[j]).sum::<Real>())
            .sum();
        let woodbury = c.metric_kinetic_x(&v, &mass);
        assert!(
            (woodbury - brute).abs() < 1e-12 * brute.abs(),
            "{woodbury} vs {brute}"
        );
        // And the accelerations are the coarse part of M⁻¹ F.
        let f = [0.5, -0.25, 1.0, 0.75, -2.0];
        let whole = [Chunk {
            start: 0,
            end: 5,
            reach: 5,
        }];
        let accel = c.accelerations(&f, &whole).to_vec();
        for i in 0..5 {
            let coarse: Real = (0..5)
                .map(|j| rate * a_inv[slice_of[i] as usize][slice_of[j] as usize] * f[j])
                .sum();
            let got = accel[slice_of[i] as usize];
            assert!((got - coarse).abs() < 1e-12, "{got} vs {coarse}");
        }
    }

    /// Slack filaments carry no lateral stiffness: with every filament
    /// slack the chain would be singular (free slices), and the floor keeps
    /// every pivot positive and the accelerations finite.
    #[test]
    fn slack_filaments_leave_no_free_slice() {
        let case = crate::case::Case::default_case(&["model.particles=200".to_string()]).unwrap();
        let mut sim = crate::simulation::Simulation::new(case.spec()).unwrap();
        let field = sim.field(10e-3, 0.0).unwrap();
        sim.list.rebuild(&mut sim.particles);
        let p = &mut sim.particles;
        p.tension.fill(0.0);
        for (i, f) in p.fx.iter_mut().enumerate() {
            *f = if i % 2 == 0 { 1e-6 } else { -3e-7 };
        }
        let mut c = LateralCoarse::new(0.1);
        c.build(&field, p, &sim.list, 0);
        assert!(
            c.stiffness
                .inv_pivot
                .iter()
                .all(|&x| x.is_finite() && x > 0.0)
        );
        let fx = p.fx.clone();
        assert!(
            c.accelerations(&fx, sim.list.chunks())
                .iter()
                .all(|a| a.is_finite())
        );
    }

    /// The slice sums by chunk, added up in chunk order, are the sums over
    /// the whole tow (exact here: small integers).
    #[test]
    fn slice_sums_by_chunk_add_up_to_the_whole() {
        let slice_of = [0u32, 0, 1, 1, 2, 1, 2, 3, 3, 4];
        let value = |i: usize| (i * i) as Real;
        let whole = slice_sums(&slice_of, 5, (0..10).map(value));
        assert_eq!(
            whole,
            vec![1.0, 4.0 + 9.0 + 25.0, 16.0 + 36.0, 49.0 + 64.0, 81.0]
        );
        let parts = vec![
            slice_sums(&slice_of[..4], 5, (0..4).map(value)),
            slice_sums(&slice_of[4..], 5, (4..10).map(value)),
        ];
        let mut out = vec![7.0; 5];
        add_parts(&mut out, &parts);
        assert_eq!(out, whole);
    }
}
