//! FIRE 2.0 (Bitzek et al. 2006; Guénolé et al. 2020, Comput. Mater. Sci.
//! 175, 109584, algorithm 2 with the semi-implicit Euler integrator):
//! inertial descent on the conservative forces, stopped when the largest
//! residual force is below `force_tolerance` × the mean external load per
//! particle (MODEL.md §6).

use super::{
    Divergence, EnergyWatch, REFRESH_EVERY, RelaxContext, RelaxOutcome, periodic, residual,
    update_drift,
};
use crate::force::ForceField;
use crate::math::Real;
use crate::neighbor::VerletList;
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
        field: &mut ForceField,
        p: &mut Particles,
        list: &mut VerletList,
        ctx: &RelaxContext,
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
        for it in 1..=self.max_steps {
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
            if it % REFRESH_EVERY == 0 {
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
            .check(field, p, list, out.iterations, &mut watch)?;
        p.stop();
        out.stop_measure = measure;
        out.energy_peak = watch.peak;
        Ok(out)
    }
}
