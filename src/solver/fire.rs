//! FIRE 2.0 (Bitzek et al. 2006; Guénolé et al. 2020, Comput. Mater. Sci.
//! 175, 109584, algorithm 2 with the semi-implicit Euler integrator):
//! inertial descent on the conservative forces, stopped when the largest
//! residual force is below `force_tolerance` × the mean external load per
//! particle (MODEL.md §6).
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

use super::{
    Divergence, EnergyWatch, REFRESH_EVERY, RelaxContext, RelaxOutcome, periodic, residual,
    update_drift,
};
use crate::force::ForceField;
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::particles::Particles;

/// The soft-start factor a run with cohesion factor `cohesion` uses:
/// `requested`, or one stage with cohesion (module docs).
pub fn soft_start_with(requested: Real, cohesion: Real) -> Real {
    if cohesion != 0.0 { 1.0 } else { requested }
}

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
    pub shrink: Real,
    /// Mixing α_start and its decay f_α.
    pub alpha_start: Real,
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

    /// `field` must be conservative (see [`ForceField::without_dissipation`]).
    pub fn relax(
        &self,
        field: &mut ForceField,
        p: &mut Particles,
        list: &mut VerletList,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        if soft_start_with(self.soft_start, field.cohesion.factor) <= 1.0 {
            return self.relax_stage(field, p, list, ctx, 0, self.max_steps);
        }
        let mut soft = field.with_softer_contacts(self.soft_start);
        let first = self.for_softer_contacts(self.soft_start).relax_stage(
            &mut soft,
            p,
            list,
            ctx,
            0,
            self.max_steps,
        )?;
        field.cohesion = soft.cohesion;
        field.extension = soft.extension;
        if first.interrupted {
            return Ok(first);
        }
        let budget = self.max_steps.saturating_sub(first.iterations);
        let second = self.relax_stage(field, p, list, ctx, first.iterations, budget)?;
        Ok(first.followed_by(second))
    }

    /// One FIRE relaxation of at most `budget` iterations, counted from
    /// `offset` in the history, the progress display and the diagnoses.
    fn relax_stage(
        &self,
        field: &mut ForceField,
        p: &mut Particles,
        list: &mut VerletList,
        ctx: &RelaxContext,
        offset: u64,
        budget: u64,
    ) -> Result<RelaxOutcome, Divergence> {
        let n = p.len();
        p.stop();
        list.update(p);
        field.refresh(p, list);
        if let Some(f) = field.wall_friction.as_mut() {
            f.time_step = self.time_step;
        }
        // F·v, Σ |F|² and max |F|² of the current forces, from the force
        // pass itself (summed in the order the kick pass would use).
        let power_and_worst =
            |fx: Real, fy: Real, vx: &mut Real, vy: &mut Real, _: Real, _: Real| {
                let f2 = fx * fx + fy * fy;
                [fx * *vx + fy * *vy, f2, 0.0, f2]
            };
        let mut acc = field.compute_forces_then(p, list, power_and_worst);
        let mut watch = EnergyWatch::default();
        let mut dt = self.time_step;
        let mut alpha = self.alpha_start;
        let (mut downhill, mut uphill) = (0u64, 0u64);
        let mut out = RelaxOutcome::default();
        let tol2 = (self.force_tolerance * ctx.reference_load).powi(2);
        let mut measure = residual(p, ctx.reference_load);
        for it in offset + 1..=offset + budget {
            let (power, worst) = (acc[0], acc[3]);
            measure = worst.sqrt() / ctx.reference_load;
            if worst < tol2 {
                // Converged, unless refreshing F_a moves the target: then
                // the forces of the refreshed field must pass the test too.
                if field.refresh(p, list) == 0.0 {
                    out.converged = true;
                    break;
                }
                acc = field.compute_forces_then(p, list, power_and_worst);
                if residual(p, ctx.reference_load) < self.force_tolerance {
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
                for i in 0..n {
                    p.x[i] -= 0.5 * dt * p.vx[i];
                    p.y[i] -= 0.5 * dt * p.vy[i];
                }
                p.stop();
            }
            // Semi-implicit Euler with FIRE mixing: kick, norms, mix, drift.
            let norms = {
                let (fx, fy, inv_m) = (&p.fx, &p.fy, &p.inv_mass);
                crate::parallel::for_chunks(list.chunks(), [&mut p.vx, &mut p.vy], |c, [vx, vy]| {
                    let mut v2 = 0.0;
                    let r = c.start..c.end;
                    let (fx, fy, inv_m) = (&fx[r.clone()], &fy[r.clone()], &inv_m[r]);
                    let (vx, vy) = (&mut vx[..c.len()], &mut vy[..c.len()]);
                    for l in 0..c.len() {
                        vx[l] += dt * fx[l] * inv_m[l];
                        vy[l] += dt * fy[l] * inv_m[l];
                        v2 += vx[l] * vx[l] + vy[l] * vy[l];
                    }
                    [v2, 0.0, 0.0, 0.0]
                })
            };
            let v2 = crate::parallel::combine_all(&norms)[0];
            let f2 = acc[1];
            let mix = if f2 > 0.0 {
                alpha * (v2 / f2).sqrt()
            } else {
                0.0
            };
            let keep = 1.0 - alpha;
            // Mix and drift in one pass (the same operations as two).
            update_drift(p, list, dt, |v, f, _| keep * v + mix * f);
            if (it - offset).is_multiple_of(REFRESH_EVERY) {
                field.refresh(p, list);
            }
            if let Some(f) = field.wall_friction.as_mut() {
                f.time_step = dt;
            }
            acc = field.compute_forces_then(p, list, power_and_worst);
            if periodic(ctx, field, p, list, it, &mut watch, Real::NAN, &mut out)? {
                break;
            }
            if let Some(hook) = &ctx.progress {
                hook.tick(it, measure);
            }
        }
        ctx.guard
            .check(field, p, list, offset + out.iterations, &mut watch)?;
        p.stop();
        out.stop_measure = measure;
        out.energy_peak = watch.peak;
        Ok(out)
    }
}
