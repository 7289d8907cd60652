//! FIRE 2.0 (Bitzek et al. 2006; Guénolé et al. 2020, Comput. Mater. Sci.
//! 175, 109584, algorithm 2 with the semi-implicit Euler integrator):
//! inertial descent on the conservative forces, stopped when the largest
//! residual force is below `force_tolerance` × the mean external load per
//! particle (MODEL.md §6).

use super::{Divergence, HistoryPoint, RelaxContext, RelaxOutcome, residual};
use crate::force::ForceField;
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::observables;
use crate::particles::Particles;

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
    pub max_steps: u64,
}

impl Fire {
    /// The published FIRE 2.0 defaults around an MD time step `dt`, with
    /// Δt_max = `max_factor` dt.
    pub fn with_defaults(
        dt: Real,
        max_factor: Real,
        force_tolerance: Real,
        max_steps: u64,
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
        }
    }

    /// `field` must be conservative (see [`ForceField::without_dissipation`]).
    pub fn relax(
        &self,
        field: &ForceField,
        p: &mut Particles,
        list: &mut VerletList,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        let n = p.len();
        p.stop();
        list.update(p);
        field.compute(p, list);
        let mut dt = self.time_step;
        let mut alpha = self.alpha_start;
        let (mut downhill, mut uphill) = (0u64, 0u64);
        let mut out = RelaxOutcome::default();
        let tol2 = (self.force_tolerance * ctx.reference_load).powi(2);
        let mut measure = residual(p, ctx.reference_load);
        for it in 1..=self.max_steps {
            // Power P = F·v and the convergence test of the current forces in one pass.
            let mut power = 0.0;
            let mut worst: Real = 0.0;
            for i in 0..n {
                power += p.fx[i] * p.vx[i] + p.fy[i] * p.vy[i];
                worst = worst.max(p.fx[i] * p.fx[i] + p.fy[i] * p.fy[i]);
            }
            measure = worst.sqrt() / ctx.reference_load;
            if worst < tol2 {
                out.converged = true;
                break;
            }
            out.iterations = it;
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
                if it >= self.delay {
                    dt = (dt * self.shrink).max(self.min_time_step);
                    alpha = self.alpha_start;
                }
                for i in 0..n {
                    p.x[i] -= 0.5 * dt * p.vx[i];
                    p.y[i] -= 0.5 * dt * p.vy[i];
                }
                p.stop();
            }
            // Semi-implicit Euler with FIRE mixing.
            let (mut v2, mut f2) = (0.0, 0.0);
            for i in 0..n {
                p.vx[i] += dt * p.fx[i] * p.inv_mass[i];
                p.vy[i] += dt * p.fy[i] * p.inv_mass[i];
                v2 += p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i];
                f2 += p.fx[i] * p.fx[i] + p.fy[i] * p.fy[i];
            }
            let mix = if f2 > 0.0 {
                alpha * (v2 / f2).sqrt()
            } else {
                0.0
            };
            let keep = 1.0 - alpha;
            for i in 0..n {
                p.vx[i] = keep * p.vx[i] + mix * p.fx[i];
                p.vy[i] = keep * p.vy[i] + mix * p.fy[i];
                p.x[i] += dt * p.vx[i];
                p.y[i] += dt * p.vy[i];
            }
            list.update(p);
            field.compute(p, list);
            if it % ctx.guard.every == 0 {
                ctx.guard.check(p, list, it)?;
            }
            if ctx.history_every > 0 && it % ctx.history_every == 0 {
                out.history.push(HistoryPoint {
                    iteration: it,
                    spread: observables::spread(p),
                    energy_ratio: Real::NAN,
                    residual: residual(p, ctx.reference_load),
                });
            }
            if let Some(hook) = &ctx.progress {
                hook.tick(it, measure);
            }
        }
        ctx.guard.check(p, list, out.iterations)?;
        p.stop();
        out.stop_measure = measure;
        Ok(out)
    }
}
