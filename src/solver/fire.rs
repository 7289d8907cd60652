//! FIRE 2.0 (Bitzek et al. 2006; Guénolé et al. 2020, Comput. Mater. Sci.
//! 175, 109584, algorithm 2 with the semi-implicit Euler integrator):
//! inertial descent on the conservative forces, stopped when the largest
//! residual force is below `force_tolerance` × the mean external load per
//! particle (docs/model.md §6).
//!
//! Stiffness continuation ([`Fire::soft_start`]): the slowest mode of a
//! tow is its sideways flow, whose period in iterations grows as the
//! square root of the contact stiffness over the soft tension stiffness
//! (at Δt_max a 500-particle pile sloshes with a period of ~10⁴
//! iterations when nothing damps it). A first stage with contacts
//! `soft_start` times softer — and a time step √`soft_start` times longer,
//! so that the stiff contacts stay exactly as stable — lets the pile flow
//! to its shape in about 1/√`soft_start` of the iterations; a second stage
//! at the real stiffness then re-expands the overlaps (a few hundred
//! iterations with constant tension at N = 500; a strain-tension pile at
//! N = 3000 creeps on for tens of thousands). The end state is an
//! equilibrium of the real model to the same tolerance; which metastable
//! state it is depends on the path (docs/performance.md measures the
//! spreads against one stage over 6 seeds: the mean moves by 0.0 … 1.3 %
//! at the default factor 8 and up to 2 % at 16 for constant tension, within
//! the scatter for the final models). Cohesion keeps one stage: its reference force F_a builds up from
//! zero over a fixed number of iterations (§4.3.5), so a pile that flows in
//! fewer iterations spreads before the attraction holds it, and cohesive
//! piles barely flow anyway (no iterations saved, measured).
//!
//! Matched soft stage ([`Fire::matched_stage`]; by default on for strain
//! tension from [`MATCHED_STAGE_AUTO_PARTICLES`] particles): when the
//! contacts stiffen, every soft overlap shrinks to 1/`soft_start` of
//! itself and the pile grows; a strain-tension pile at N = 3000 then
//! slides apart by about two radii on each side, the slowest motion there
//! is, for tens of thousands of iterations. A second soft stage with each
//! particle's contact radius padded ([`Model::match_soft_contacts`]; the tow's pads: `models::tow2d::matched_pads`) has the real
//! centre distances at the soft forces, so that growth happens at the
//! soft stage's pace and the real stage has a third of the slide left
//! (docs/performance.md: 5–13 % fewer iterations at N = 3000, none at
//! N = 500; each iteration ~5 % dearer, so 1–5 % less time). The strain
//! model keeps the real cross-sections
//! (`ForceField::set_filament_radii`) and the radii are restored exactly.

use super::model::dot;
use super::{
    Divergence, Dofs, EnergyWatch, Model, REFRESH_EVERY, REFRESH_SETTLED, RelaxContext,
    RelaxOutcome, periodic, residual, stop, update_drift,
};
use crate::math::Real;

/// The soft-start factor a run with cohesion factor `cohesion` uses:
/// `requested`, or one stage with cohesion (module docs).
pub fn soft_start_with(requested: Real, cohesion: Real) -> Real {
    if cohesion != 0.0 { 1.0 } else { requested }
}

/// Iterations of a stage after which a settled cohesion reference F_a is
/// held (see `relax_from`): 100 refreshes. Measured: the sized tow at
/// N = 3000 cycled with a period of ~900 k iterations at h = 20 mm
/// (residual 0.06–0.10 of the load, never below the tolerance) with F_a
/// refreshed every 1000 iterations; stages that converge earlier are
/// unaffected.
pub const HOLD_REFERENCE_AFTER: u64 = 100 * REFRESH_EVERY;

/// The smallest tow for which the matched soft stage is on by default
/// (strain tension only). Measured (docs/performance.md, z_c = 96.2 mm,
/// L_e = 0, settling + 5 + 10 mm, mean over seeds): 8 % fewer iterations
/// at 1000 and 2000 particles, 10 % at 3000; none at 500 (the shipped
/// cases' size, −3 … +7 % for the final models over 6 seeds).
pub const MATCHED_STAGE_AUTO_PARTICLES: usize = 1000;

/// Whether a run without an explicit `solver.fire_matched_stage` gets the
/// matched soft stage: strain tension with at least
/// [`MATCHED_STAGE_AUTO_PARTICLES`] particles, where the real-stiffness
/// creep it shortens is long. Constant tension keeps two stages (its real
/// stage re-expands the overlaps in a few hundred iterations at N = 500).
pub fn matched_stage_by_default(strain_tension: bool, particles: usize) -> bool {
    strain_tension && particles >= MATCHED_STAGE_AUTO_PARTICLES
}

/// FIRE 2.0 (docs/model.md §6.2): stopped when the residual force is below
/// `force_tolerance` × the reference load.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fire {
    /// Initial Δt (the MD time step), s.
    pub time_step: Real,
    /// Largest Δt, s (stability of the stiffest contact bounds it).
    pub max_time_step: Real,
    /// Smallest Δt, s.
    pub min_time_step: Real,
    /// Steps of downhill motion before Δt may grow (N_delay).
    pub delay: u64,
    /// Δt growth and shrink factors (f_inc, f_dec).
    pub grow: Real,
    /// Δt shrink factor f_dec.
    pub shrink: Real,
    /// Mixing α_start and its decay f_α.
    pub alpha_start: Real,
    /// Decay f_α of the mixing.
    pub alpha_decay: Real,
    /// Give up after this many consecutive uphill steps (N_neg,max).
    pub max_uphill: u64,
    /// Converged when max |F_i| < this × the reference load.
    pub force_tolerance: Real,
    /// Iterations in all (both stages).
    pub max_steps: u64,
    /// Contacts this many times softer in a first stage (1: one stage at
    /// the real stiffness). Not used with cohesion (module docs).
    pub soft_start: Real,
    /// After the soft stage, a soft stage with matched contact radii
    /// ([`Model::match_soft_contacts`]) before the real stiffness (module docs).
    pub matched_stage: bool,
    /// Gain g of the coarse lateral preconditioner ([`Model::start_preconditioner`]; the tow's: `models::tow2d::coarse`);
    /// 0: off.
    pub coarse_gain: Real,
    /// Iterations of a stage after which a settled cohesion reference F_a
    /// is held ([`HOLD_REFERENCE_AFTER`]).
    pub hold_reference_after: u64,
}

impl Fire {
    /// The published FIRE 2.0 defaults around an MD time step `dt`, with
    /// Δt_max = `max_factor` dt.
    pub fn with_defaults(
        dt: Real,
        max_factor: Real,
        force_tolerance: Real,
        max_steps: u64,
        soft_start: Real,
    ) -> Self {
        Self {
            time_step: dt,
            max_time_step: max_factor * dt,
            min_time_step: 0.02 * dt,
            delay: 20,
            grow: 1.1,
            shrink: 0.5,
            alpha_start: 0.25,
            alpha_decay: 0.99,
            max_uphill: 2000,
            force_tolerance,
            max_steps,
            soft_start,
            matched_stage: false,
            coarse_gain: 0.0,
            hold_reference_after: HOLD_REFERENCE_AFTER,
        }
    }

    /// The same method for contacts `factor` times softer: every time step
    /// √factor times longer, so that ω Δt is unchanged.
    fn for_softer_contacts(&self, factor: Real) -> Self {
        let stretch = factor.sqrt();
        Self {
            time_step: self.time_step * stretch,
            max_time_step: self.max_time_step * stretch,
            min_time_step: self.min_time_step * stretch,
            soft_start: 1.0,
            ..self.clone()
        }
    }

    /// `model`'s dissipation must be off (see [`Model::set_dissipation`]).
    ///
    /// With a soft start: the contacts `soft_start` times softer, then
    /// (with [`Fire::matched_stage`]) the same soft contacts with every
    /// body's contact size padded so that the soft equilibrium has the
    /// real stiffness's centre distances ([`Model::match_soft_contacts`]),
    /// then the real contacts.
    pub fn relax<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        if self.soft_start <= 1.0 || !model.allows_soft_start() {
            return self.relax_from(model, ctx, 0);
        }
        let soft_fire = self.for_softer_contacts(self.soft_start);
        model.soften(self.soft_start);
        let mut done = match soft_fire.relax_from(model, ctx, 0) {
            Ok(done) => done,
            Err(e) => {
                model.harden();
                return Err(e);
            }
        };
        if !done.interrupted && self.matched_stage {
            model.update_neighbours();
            model.match_soft_contacts(self.soft_start);
            let matched = soft_fire.relax_from(model, ctx, done.iterations);
            // The real sizes again (exactly), whatever the stage's outcome.
            model.harden();
            done = done.followed_by(matched?);
        } else {
            model.harden();
        }
        if done.interrupted {
            return Ok(done);
        }
        let real = self.relax_from(model, ctx, done.iterations)?;
        Ok(done.followed_by(real))
    }

    /// A divergence with the coarse preconditioner on names it as a
    /// suspect and the key that turns it off.
    fn with_coarse_hint(&self, mut e: Divergence) -> Divergence {
        if self.coarse_gain > 0.0 {
            e.hint.push_str(&format!(
                "; FIRE's coarse lateral preconditioner was on (gain {}): --set solver.fire_coarse_gain=0 turns it off",
                self.coarse_gain
            ));
        }
        e
    }

    /// One FIRE stage from the state `p` is in, its iterations counted
    /// from `offset` (the stages before it: the history, the progress
    /// display and the diagnoses count on) within [`Fire::max_steps`] in
    /// all: each stage of [`Fire::relax`] and the finish of
    /// [`super::Relaxer::DampedThenFire`].
    pub fn relax_from<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        ctx: &RelaxContext,
        offset: u64,
    ) -> Result<RelaxOutcome, Divergence> {
        let budget = self.max_steps.saturating_sub(offset);
        stop(model);
        model.update_neighbours();
        model.refresh();
        model.set_time_step(self.time_step);
        let mut acc = model.forces_then(false, power_and_worst::<D>).1;
        let mut watch = EnergyWatch::default();
        let mut out = RelaxOutcome::default();
        let mut measure = residual(model, ctx.reference_load);
        let preconditioned = self.coarse_gain > 0.0 && model.start_preconditioner(self.coarse_gain);
        let result = self.iterate(
            model,
            ctx,
            offset,
            budget,
            preconditioned,
            &mut acc,
            &mut watch,
            &mut out,
            &mut measure,
        );
        if preconditioned {
            model.stop_preconditioner();
        }
        result?;
        stop(model);
        out.stop_measure = measure;
        out.energy_peak = watch.peak;
        Ok(out)
    }

    /// The iterations of [`Fire::relax_from`] and its final check.
    #[allow(clippy::too_many_arguments)]
    fn iterate<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        ctx: &RelaxContext,
        offset: u64,
        budget: u64,
        preconditioned: bool,
        acc: &mut crate::parallel::Acc,
        watch: &mut EnergyWatch<M::WatchMemory>,
        out: &mut RelaxOutcome,
        measure: &mut Real,
    ) -> Result<(), Divergence> {
        let mut dt = self.time_step;
        let mut alpha = self.alpha_start;
        let in_mass_metric = !preconditioned && model.mixes_in_mass_metric();
        let (mut downhill, mut uphill) = (0u64, 0u64);
        let tol2 = (self.force_tolerance * ctx.reference_load).powi(2);
        let mut settled_reference = false;
        for it in offset + 1..=offset + budget {
            let (power, worst) = (acc[0], acc[3]);
            *measure = worst.sqrt() / ctx.reference_load;
            if worst < tol2 {
                // Converged, unless refreshing F_a moves the target: then
                // the forces of the refreshed field must pass the test too
                // (and a held F_a follows the pile again).
                if model.refresh() == 0.0 {
                    out.converged = true;
                    break;
                }
                settled_reference = false;
                *acc = model.forces_then(false, power_and_worst::<D>).1;
                if residual(model, ctx.reference_load) < self.force_tolerance {
                    out.converged = true;
                    break;
                }
                continue;
            }
            out.iterations = it - offset;
            if power > 0.0 {
                downhill += 1;
                uphill = 0;
                if downhill > self.delay {
                    dt = (dt * self.grow).min(self.max_time_step);
                    alpha *= self.alpha_decay;
                }
            } else {
                downhill = 0;
                uphill += 1;
                if uphill > self.max_uphill {
                    break;
                }
                if it - offset >= self.delay {
                    dt = (dt * self.shrink).max(self.min_time_step);
                    alpha = self.alpha_start;
                }
                step_back(model, 0.5 * dt);
                stop(model);
            }
            // Semi-implicit Euler with FIRE mixing: kick, norms, mix, drift.
            // The norms are those of the metric: |v|²_M and |M⁻¹F|²_M.
            let (v2, f2) = if preconditioned {
                model.preconditioned_kick(dt, it)
            } else if in_mass_metric {
                kick(model, dt, true)
            } else {
                (kick(model, dt, false).0, acc[1])
            };
            let mix = if f2 > 0.0 {
                alpha * (v2 / f2).sqrt()
            } else {
                0.0
            };
            let keep = 1.0 - alpha;
            // Mix and drift in one pass (the same operations as two). The
            // preconditioned kick left m M⁻¹F in the forces.
            if preconditioned || in_mass_metric {
                update_drift(model, dt, |v, f, inv_m| keep * v + mix * f * inv_m);
            } else {
                update_drift(model, dt, |v, f, _| keep * v + mix * f);
            }
            // F_a follows the pile; in a long stage it is held once a
            // refresh moves it by less than REFRESH_SETTLED (a cohesive
            // pile chasing a target that moves every REFRESH_EVERY
            // iterations can cycle for ever), and checked again at the stop.
            if !settled_reference && (it - offset).is_multiple_of(REFRESH_EVERY) {
                let change = model.refresh();
                settled_reference =
                    it - offset >= self.hold_reference_after && change < REFRESH_SETTLED;
            }
            model.set_time_step(dt);
            *acc = model.forces_then(false, power_and_worst::<D>).1;
            if preconditioned && it.is_multiple_of(ctx.guard.every) {
                watch.kinetic = model.metric_kinetic_energy();
            }
            let stop = periodic(ctx, model, it, watch, Real::NAN, out);
            if stop.map_err(|e| self.with_coarse_hint(e))? {
                break;
            }
            if let Some(hook) = &ctx.progress {
                hook.tick(it, *measure);
            }
        }
        if preconditioned {
            watch.kinetic = model.metric_kinetic_energy();
        }
        ctx.guard
            .check(model, offset + out.iterations, watch)
            .map_err(|e| self.with_coarse_hint(e))
    }
}

/// F·v, Σ |F|² and max |F|² of the current forces, from the force pass
/// itself (summed in the order the kick pass would use).
fn power_and_worst<const D: usize>(
    f: &[Real; D],
    v: &mut [Real; D],
    _: Real,
    _: Real,
) -> crate::parallel::Acc {
    let f2 = dot(f, f);
    [dot(f, v), f2, 0.0, f2]
}

/// FIRE's step back after an uphill step: `x −= back · v`.
fn step_back<M: Model<D>, const D: usize>(model: &mut M, back: Real) {
    let Dofs { x, v, .. } = model.dofs();
    for (x, v) in x.into_iter().zip(v) {
        for (x, v) in x.iter_mut().zip(v.iter()) {
            *x -= back * *v;
        }
    }
}

/// FIRE's kick `v += Δt F/m`; returns the norms after it: `(Σ |v|², 0)`,
/// or in the mass metric ([`Model::mixes_in_mass_metric`])
/// `(Σ m |v|², Σ |F|²/m)`.
fn kick<M: Model<D>, const D: usize>(
    model: &mut M,
    dt: Real,
    in_mass_metric: bool,
) -> (Real, Real) {
    let Dofs {
        v,
        f,
        mass,
        inv_mass,
        chunks,
        ..
    } = model.dofs();
    let f: [&[Real]; D] = f.map(|f| &*f);
    let norms = crate::parallel::for_chunks(chunks, v, |c, v| {
        let (mut v2, mut f2) = (0.0, 0.0);
        let r = c.start..c.end;
        let (m, inv_m) = (&mass[r.clone()], &inv_mass[r.clone()]);
        let f: [&[Real]; D] = std::array::from_fn(|k| &f[k][r.clone()]);
        let v = v.map(|v| &mut v[..c.len()]);
        for l in 0..c.len() {
            let (mut sv, mut sf) = (0.0, 0.0);
            for k in 0..D {
                v[k][l] += dt * f[k][l] * inv_m[l];
                sv += v[k][l] * v[k][l];
                sf += f[k][l] * f[k][l];
            }
            if in_mass_metric {
                v2 += m[l] * sv;
                f2 += inv_m[l] * sf;
            } else {
                v2 += sv;
            }
        }
        [v2, f2, 0.0, 0.0]
    });
    let total = crate::parallel::combine_all(&norms);
    (total[0], total[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parallel::{Acc, Chunk, combine};
    use crate::solver::{Guard, MechanicalEnergy, model::Finish};

    /// Independent springs at rest at 0: body i of stiffness k_i with the
    /// scaled mass k_i τ², as the chains' mass scaling gives its nodes.
    struct Springs {
        x: Vec<Real>,
        v: Vec<Real>,
        f: Vec<Real>,
        k: Vec<Real>,
        m: Vec<Real>,
        inv_m: Vec<Real>,
        chunks: Vec<Chunk>,
        reference: Vec<Real>,
        in_mass_metric: bool,
    }

    impl Springs {
        fn new(k: Vec<Real>, tau: Real, in_mass_metric: bool) -> Self {
            let n = k.len();
            let m: Vec<Real> = k.iter().map(|k| k * tau * tau).collect();
            Self {
                x: vec![1e-3; n],
                v: vec![0.0; n],
                f: vec![0.0; n],
                inv_m: m.iter().map(|m| 1.0 / m).collect(),
                m,
                k,
                chunks: crate::parallel::chunks_for(n),
                reference: vec![0.0; n],
                in_mass_metric,
            }
        }
    }

    impl Model<1> for Springs {
        type WatchMemory = ();
        fn len(&self) -> usize {
            self.x.len()
        }
        fn id(&self, i: usize) -> u32 {
            i as u32
        }
        fn dofs(&mut self) -> Dofs<'_, 1> {
            Dofs {
                x: [&mut self.x],
                v: [&mut self.v],
                f: [&mut self.f],
                mass: &self.m,
                inv_mass: &self.inv_m,
                chunks: &self.chunks,
                reference: [&self.reference],
                spatial: 1,
                rebuild_limit2: Real::INFINITY,
            }
        }
        fn rebuild_neighbours(&mut self) {}
        fn update_neighbours(&mut self) {}
        fn forces_then<F: Finish<1>>(&mut self, _: bool, finish: F) -> (Real, Acc) {
            let mut acc = [0.0; 4];
            for i in 0..self.x.len() {
                self.f[i] = -self.k[i] * self.x[i];
                let mut v = [self.v[i]];
                acc = combine(acc, finish(&[self.f[i]], &mut v, self.inv_m[i], self.m[i]));
                self.v[i] = v[0];
            }
            (0.0, acc)
        }
        fn refresh(&mut self) -> Real {
            0.0
        }
        fn set_time_step(&mut self, _: Real) {}
        fn set_dissipation(&mut self, _: bool) {}
        fn allows_soft_start(&self) -> bool {
            false
        }
        fn soften(&mut self, _: Real) {}
        fn match_soft_contacts(&mut self, _: Real) {}
        fn harden(&mut self) {}
        fn energy(&self, _: &mut ()) -> MechanicalEnergy {
            let e: Real = (self.k.iter().zip(&self.x))
                .map(|(k, x)| 0.5 * k * x * x)
                .sum();
            MechanicalEnergy {
                potential: e,
                elastic: e,
                ..Default::default()
            }
        }
        fn check(&self, _: u64, _: &Guard) -> Result<(), Divergence> {
            Ok(())
        }
        fn observable(&self) -> Real {
            0.0
        }
        fn mixes_in_mass_metric(&self) -> bool {
            self.in_mass_metric
        }
    }

    /// FIRE on `springs` at Δt = τ/2 to 10⁻⁶ of the softest spring's
    /// first force: (converged, iterations).
    fn relax_springs(springs: &mut Springs, tau: Real, budget: u64) -> (bool, u64) {
        let fire = Fire::with_defaults(0.5 * tau, 1.0, 1e-6, budget, 1.0);
        let reference = springs.k[0] * 1e-3;
        let ctx = RelaxContext::quiet(reference, Guard::standard(1.0, 100));
        let out = fire.relax::<_, 1>(springs, &ctx).unwrap();
        (out.converged, out.iterations)
    }

    #[test]
    fn mixing_in_the_mass_metric_relaxes_springs_whose_scaled_masses_span_four_decades() {
        let tau = 1e-3;
        let k: Vec<Real> = (0..5).map(|i| 10f64.powf(i as Real)).collect();
        let mut metric = Springs::new(k.clone(), tau, true);
        let (converged, iterations) = relax_springs(&mut metric, tau, 20_000);
        assert!(converged && iterations < 200, "{iterations}");
        // 60 iterations; plain mixing takes 3 877. It gives the stiff,
        // heavy springs α |v|/|F| F_i, far beyond their own dynamics: they
        // flip every step and FIRE restarts until its step has shrunk.
        let mut plain = Springs::new(k, tau, false);
        let (converged, iterations) = relax_springs(&mut plain, tau, 20_000);
        assert!(!converged || iterations > 1000, "{iterations}");
    }

    #[test]
    fn mixing_in_the_mass_metric_is_plain_mixing_for_equal_masses() {
        let tau = 1e-3;
        let mut metric = Springs::new(vec![2.0; 4], tau, true);
        metric.x = vec![1e-3, -2e-3, 3e-3, 0.5e-3];
        let mut plain = Springs::new(vec![2.0; 4], tau, false);
        plain.x = metric.x.clone();
        let a = relax_springs(&mut metric, tau, 50);
        let b = relax_springs(&mut plain, tau, 50);
        assert_eq!(a, b);
        for (p, q) in metric.x.iter().zip(&plain.x) {
            assert!((p - q).abs() <= 1e-12 * 3e-3, "{p} {q}");
        }
    }

    #[test]
    fn a_divergence_names_the_coarse_preconditioner_when_it_was_on() {
        let e = Divergence {
            iteration: 7,
            quantity: "overlap".into(),
            hint: "lower the time step".into(),
        };
        let mut fire = Fire::with_defaults(1e-8, 10.0, 1e-3, 100, 8.0);
        assert_eq!(fire.with_coarse_hint(e.clone()), e);
        fire.coarse_gain = 0.1;
        let hinted = fire.with_coarse_hint(e.clone());
        assert!(hinted.hint.starts_with("lower the time step; "));
        assert!(
            hinted.hint.contains("--set solver.fire_coarse_gain=0"),
            "{}",
            hinted.hint
        );
    }
}
