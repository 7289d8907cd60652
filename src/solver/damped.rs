//! Damped dynamics (thesis §4.1.3): velocity Verlet with virtual damping,
//! stopped when the kinetic/potential energy ratio averaged over the last
//! `window` steps falls below `energy_tolerance` (docs/model.md §6).

use super::model::dot;
use super::{
    Divergence, EnergyWatch, Model, REFRESH_EVERY, REFRESH_SETTLED, RelaxContext, RelaxOutcome,
    kick_drift, periodic,
};
use crate::math::Real;

/// From this many particles damped dynamics hands over to FIRE by default
/// ([`fire_finish_by_default`]).
pub const FIRE_FINISH_AUTO_PARTICLES: usize = 1000;

/// The energy ratio of the default hand-over.
pub const DEFAULT_FIRE_FINISH: Real = 1e-3;

/// `solver.fire_finish` when the case leaves it out: [`DEFAULT_FIRE_FINISH`]
/// from [`FIRE_FINISH_AUTO_PARTICLES`] particles without bar friction, else
/// 0 (off). Measured (docs/performance.md, "Damped dynamics finished by
/// FIRE"): at N = 3000 the sized tow over 3 seeds took 1.6–1.9 times fewer
/// steps (seed 1 on two threads 112 → 59 s), its mean spread 0.5–0.8 %
/// below the damped rule's (seed sd 2.4–3.6 %, single runs within 4 %);
/// the final model (z_c = 96.2 mm, L_e = 0) 1.5 times fewer steps on the
/// heights, spreads within 2.1 %; the default crystal 1.3 times fewer
/// steps, spreads within 2.3 %. At N = 1000 (sized tow, 4 seeds) the means
/// moved by +2 … +5 %, about half a seed standard deviation; at N = 500
/// the hand-over scattered the sized tow 2–3 times more over seeds (single
/// runs up to 29 % off). FIRE stops on its uphill limit with bar friction.
pub fn fire_finish_by_default(particles: usize, wall_friction: Real) -> Real {
    if particles >= FIRE_FINISH_AUTO_PARTICLES && wall_friction == 0.0 {
        DEFAULT_FIRE_FINISH
    } else {
        0.0
    }
}

/// Damped dynamics (docs/model.md §6.1): velocity Verlet with virtual damping,
/// stopped on the windowed energy ratio.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DampedDynamics {
    /// Δt, s.
    pub time_step: Real,
    /// Stop when ⟨E_kin/E_pot⟩ over the window is below this (thesis: 1e-5).
    pub energy_tolerance: Real,
    /// Averaging window in steps (thesis: 5000).
    pub window: u64,
    /// Give up (not converged) after this many steps.
    pub max_steps: u64,
}

impl DampedDynamics {
    /// One velocity-Verlet step; returns (kinetic, potential) energy after it.
    /// The damping force uses the half-step velocity.
    pub fn step<M: Model<D>, const D: usize>(&self, model: &mut M) -> (Real, Real) {
        let dt = self.time_step;
        let half = 0.5 * dt;
        kick_drift(model, half, dt);
        let (potential, acc) = model.forces_then(true, |f, v, inv_m, m| {
            for k in 0..D {
                v[k] += half * f[k] * inv_m;
            }
            [m * dot(v, v), 0.0, 0.0, 0.0]
        });
        (0.5 * acc[0], potential)
    }

    /// Relax `model` from its current state (see the module's docs).
    pub fn relax<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        // Forces that stop a body within one step (friction's slip) see
        // this relaxer's step.
        model.set_time_step(self.time_step);
        model.update_neighbours();
        model.refresh();
        model.forces_then(true, |_, _, _, _| [0.0; 4]);
        let mut watch = EnergyWatch::default();
        let mut last_change: Real = 0.0;
        let window = self.window.max(1) as usize;
        let mut ring = vec![0.0; window];
        let mut sum = 0.0;
        let mut out = RelaxOutcome::default();
        let mut average = Real::INFINITY;
        for step in 1..=self.max_steps {
            let (kinetic, potential) = self.step(model);
            let ratio = if potential > 0.0 {
                (kinetic / potential).min(1e30)
            } else {
                1e30
            };
            let slot = (step as usize - 1) % window;
            sum += ratio - ring[slot];
            ring[slot] = ratio;
            if slot == window - 1 {
                // Re-sum once per window so round-off cannot accumulate.
                sum = ring.iter().sum();
            }
            out.iterations = step;
            if step % REFRESH_EVERY == 0 {
                last_change = model.refresh();
            }
            if periodic(ctx, model, step, &mut watch, ratio, &mut out)? {
                break;
            }
            if step as usize >= window {
                average = sum / window as Real;
                if average < self.energy_tolerance && last_change < REFRESH_SETTLED {
                    out.converged = true;
                    break;
                }
            }
            if let Some(hook) = &ctx.progress {
                hook.tick(step, if average.is_finite() { average } else { ratio });
            }
        }
        ctx.guard.check(model, out.iterations, &mut watch)?;
        out.stop_measure = average;
        out.energy_peak = watch.peak;
        Ok(out)
    }
}
