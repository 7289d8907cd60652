//! Relaxers that bring the tow to static equilibrium (MODEL.md §6): damped
//! dynamics (the thesis's protocol) and FIRE 2.0. Both share the
//! divergence guard and the history they record.

pub mod coarse;
pub mod damped;
pub mod fire;

use crate::force::ForceField;
use crate::math::Real;
use crate::neighbor::VerletList;
use crate::observables;
use crate::particles::Particles;

pub use damped::DampedDynamics;
pub use fire::Fire;

/// A relaxation method, chosen once per run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum Relaxer {
    Damped(DampedDynamics),
    Fire(Fire),
    /// Damped dynamics (the thesis's path, stopped at a looser energy
    /// ratio) handed over to FIRE, which relaxes the state it reached to
    /// the force tolerance (`solver.fire_finish`). The damped stage picks
    /// the metastable state (MODEL.md §6: path dependence); FIRE only
    /// removes the ring-down and the creep left in it.
    DampedThenFire {
        damped: DampedDynamics,
        fire: Fire,
    },
}

impl Relaxer {
    pub fn name(&self) -> &'static str {
        match self {
            Relaxer::Damped(_) => "damped",
            Relaxer::Fire(_) => "fire",
            Relaxer::DampedThenFire { .. } => "damped_then_fire",
        }
    }

    /// The stopping rule as shown to the user: (tolerance, measure); with
    /// a FIRE finish, the damped stage's hand-over.
    pub fn stop_rule(&self) -> (Real, &'static str) {
        match self {
            Relaxer::Damped(d) => (d.energy_tolerance, "energy ratio"),
            Relaxer::Fire(f) => (f.force_tolerance, "residual"),
            Relaxer::DampedThenFire { damped, .. } => {
                (damped.energy_tolerance, "energy ratio (then FIRE)")
            }
        }
    }

    /// Relax `p` under `field` until the method's stopping rule holds.
    pub fn relax(
        &self,
        field: &mut ForceField,
        p: &mut Particles,
        list: &mut VerletList,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        match self {
            Relaxer::Damped(d) => d.relax(field, p, list, ctx),
            Relaxer::Fire(f) => fire_without_dissipation(field, |c| f.relax(c, p, list, ctx)),
            Relaxer::DampedThenFire { damped, fire } => {
                let path = damped.relax(field, p, list, ctx)?;
                if path.interrupted || !path.converged {
                    return Ok(path);
                }
                let offset = path.iterations;
                let finish =
                    fire_without_dissipation(field, |c| fire.relax_from(c, p, list, ctx, offset))?;
                Ok(path.followed_by(finish))
            }
        }
    }
}

/// Run FIRE on the conservative part of `field` (no virtual damping) and
/// carry the slowly updated terms it moved (F_a, ΔL) back.
fn fire_without_dissipation(
    field: &mut ForceField,
    relax: impl FnOnce(&mut ForceField) -> Result<RelaxOutcome, Divergence>,
) -> Result<RelaxOutcome, Divergence> {
    let mut conservative = field.without_dissipation();
    let out = relax(&mut conservative);
    field.cohesion = conservative.cohesion;
    field.extension = conservative.extension;
    out
}

/// What a relaxer needs to know besides the forces.
#[derive(Clone, Debug, PartialEq)]
pub struct RelaxContext {
    /// Mean external load per particle, N (scale of the residual force).
    pub reference_load: Real,
    /// Limits that mean the run has blown up.
    pub guard: Guard,
    /// Record a history point every this many iterations (0: never).
    pub history_every: u64,
    /// Told the iteration count and the current stopping measure now and
    /// then (for a progress display; the physics never prints).
    pub progress: Option<ProgressHook>,
    /// When set to true (Ctrl-C), the relaxer stops at its next guard
    /// check and reports the outcome as interrupted.
    pub stop: Option<StopFlag>,
}

impl RelaxContext {
    /// True once a stop was asked for.
    #[inline]
    pub fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(StopFlag::is_set)
    }
}

/// A shared "please stop" flag (set by a signal handler, read by the
/// relaxers at their guard checks).
#[derive(Clone, Debug, Default)]
pub struct StopFlag(pub std::sync::Arc<std::sync::atomic::AtomicBool>);

impl StopFlag {
    pub fn set(&self) {
        self.0.store(true, std::sync::atomic::Ordering::SeqCst);
    }

    pub fn is_set(&self) -> bool {
        self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

impl PartialEq for StopFlag {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

/// A callback `(iteration, stopping measure)` called every `every`
/// iterations of a relaxation: the energy ratio averaged over the window
/// (damped dynamics; the last ratio before the window is full) or the
/// residual max |F_i| / reference load (FIRE).
#[derive(Clone)]
pub struct ProgressHook {
    pub every: u64,
    pub callback: std::sync::Arc<dyn Fn(u64, Real) + Send + Sync>,
}

impl ProgressHook {
    pub fn new(every: u64, callback: impl Fn(u64, Real) + Send + Sync + 'static) -> Self {
        Self {
            every: every.max(1),
            callback: std::sync::Arc::new(callback),
        }
    }

    /// Call the callback if `iteration` is one of its iterations.
    #[inline]
    pub fn tick(&self, iteration: u64, measure: Real) {
        if iteration.is_multiple_of(self.every) {
            (self.callback)(iteration, measure);
        }
    }
}

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ProgressHook")
            .field("every", &self.every)
            .finish_non_exhaustive()
    }
}

impl PartialEq for ProgressHook {
    fn eq(&self, other: &Self) -> bool {
        self.every == other.every && std::sync::Arc::ptr_eq(&self.callback, &other.callback)
    }
}

/// Limits beyond which a run is declared diverged (§6: stop with a
/// diagnosis, never write NaNs).
#[derive(Clone, Debug, PartialEq)]
pub struct Guard {
    /// Particles with |x| or y beyond this have left the domain, m.
    pub domain: Real,
    /// Overlap (fraction of radius) that no sane state reaches.
    pub overlap_limit: Real,
    /// Check every this many steps.
    pub every: u64,
    /// `H` this share of the vibrational energy above its lowest value
    /// ([`EnergyWatch`]) at `energy_checks` checks in a row means the
    /// integrator is creating energy.
    pub energy_limit: Real,
    pub energy_checks: u32,
}

/// Watches the mechanical energy `H = E_kin + E_elastic + E_cohesion +
/// U_tension` of a relaxation (MODEL.md §6). Damped dynamics and FIRE only
/// ever remove energy from the conservative system, so `H` can rise above
/// its lowest value only by the integrator's error, a small fraction of the
/// vibrational energy `E_kin + E_elastic` for a stable time step. A time
/// step past the stability limit creates energy instead: the excess of `H`
/// over its lowest value becomes most of the vibrational energy, check
/// after check. The watch reports that excess as a share of the
/// vibrational energy (a test measures its peak on every model).
///
/// The strain model's force is not a gradient: it leaves out the wrap
/// term `2 β T_i ŷ` (see [`crate::force::tension::TensionModel::potential`]),
/// whose work `2β Σ T_i Δy_i` the watch adds up between checks (trapezoid
/// rule; T_i varies slowly) and subtracts. A refresh of the cohesion
/// reference moves `H` and restarts the watch.
#[derive(Clone, Debug, Default)]
pub struct EnergyWatch {
    lowest: Option<Real>,
    attraction: Real,
    /// Work of the wrap term so far, J.
    wrap_work: Real,
    /// y and T_i by particle id at the last check (strain model only).
    last: Vec<(Real, Real)>,
    /// Checks in a row whose share was above the guard's limit.
    above: u32,
    /// Largest share seen.
    pub peak: Real,
    /// The kinetic energy in the relaxer's own metric, when it is not
    /// `½ Σ m v²` (FIRE's coarse preconditioner), J; taken once.
    pub kinetic: Option<Real>,
}

impl EnergyWatch {
    /// Take the energy of the current state; returns the share of the
    /// vibrational energy that `H` has gained over its lowest value.
    pub fn observe(&mut self, field: &ForceField, p: &Particles, list: &VerletList) -> Real {
        let kinetic = self.kinetic.take().unwrap_or_else(|| p.kinetic_energy());
        let energy = field.energy(p, list);
        let wrap = field.tension.wrap_angle();
        if wrap != 0.0 {
            if self.last.len() == p.len() {
                let mut work = 0.0;
                for i in 0..p.len() {
                    let (y0, t0) = self.last[p.id[i] as usize];
                    work += 0.5 * (t0 + p.tension[i]) * (p.y[i] - y0);
                }
                self.wrap_work += wrap * work;
            } else {
                self.last = vec![(0.0, 0.0); p.len()];
            }
            for i in 0..p.len() {
                self.last[p.id[i] as usize] = (p.y[i], p.tension[i]);
            }
        }
        let attraction = field.cohesion.attraction();
        if attraction != self.attraction {
            self.lowest = None;
            self.attraction = attraction;
        }
        let h = kinetic + energy.potential() - self.wrap_work;
        let lowest = self.lowest.map_or(h, |l| l.min(h));
        self.lowest = Some(lowest);
        let vibration = kinetic + energy.elastic;
        // Sums of terms as large as the tension's potential lose this much.
        let roundoff = 1e-14 * (energy.tension.abs() + energy.cohesion.abs() + vibration);
        let excess = (h - lowest - roundoff).max(0.0);
        let share = if excess > 0.0 {
            excess / vibration
        } else {
            0.0
        };
        self.peak = self.peak.max(share);
        share
    }
}

/// A run that blew up: where, what, and what to do about it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("diverged at iteration {iteration}: {quantity}; {hint}")]
pub struct Divergence {
    pub iteration: u64,
    pub quantity: String,
    pub hint: String,
}

impl Guard {
    /// Ok, or the first sign of divergence found in `p`: a non-finite
    /// number, energy created for several checks in a row ([`EnergyWatch`]),
    /// a particle out of the domain, an absurd overlap (in this order).
    pub fn check(
        &self,
        field: &ForceField,
        p: &Particles,
        list: &VerletList,
        iteration: u64,
        watch: &mut EnergyWatch,
    ) -> Result<(), Divergence> {
        let hint_dt = "the time step is probably too large for the stiffness: lower solver.time_step_fraction (or raise solver.max_overlap); if solver.stiffness_n_per_m is set, it may be too soft for the load";
        for i in 0..p.len() {
            if !(p.x[i].is_finite()
                && p.y[i].is_finite()
                && p.vx[i].is_finite()
                && p.vy[i].is_finite())
            {
                return Err(Divergence {
                    iteration,
                    quantity: format!("particle {} has a non-finite position or velocity", p.id[i]),
                    hint: hint_dt.into(),
                });
            }
        }
        let share = watch.observe(field, p, list);
        watch.above = if share > self.energy_limit {
            watch.above + 1
        } else {
            0
        };
        if watch.above >= self.energy_checks {
            return Err(Divergence {
                iteration,
                quantity: format!(
                    "the energy is growing: kinetic + potential energy has risen above its lowest value by {:.2} of the vibrational energy (kinetic {:.3e} J) at {} checks in a row, {} iterations apart (limit {}); a stable time step only removes energy",
                    share,
                    p.kinetic_energy(),
                    watch.above,
                    self.every,
                    self.energy_limit,
                ),
                hint: hint_dt.into(),
            });
        }
        for i in 0..p.len() {
            if p.x[i].abs() > self.domain || p.y[i] > self.domain || p.y[i] < -p.radius[i] {
                return Err(Divergence {
                    iteration,
                    quantity: format!(
                        "particle {} left the domain at (x, y) = ({:.4e}, {:.4e}) m",
                        p.id[i], p.x[i], p.y[i]
                    ),
                    hint: hint_dt.into(),
                });
            }
        }
        let worst = observables::max_overlap(p, list);
        if worst > self.overlap_limit {
            return Err(Divergence {
                iteration,
                quantity: format!("overlap reached {:.3} of a radius (limit {})", worst, self.overlap_limit),
                hint: "contacts are too soft for the load or the time step too large: raise solver.stiffness_n_per_m if it is set (else lower solver.max_overlap), or lower solver.time_step_fraction".into(),
            });
        }
        Ok(())
    }
}

/// One point of a relaxation's history (thesis fig. 4.7).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HistoryPoint {
    pub iteration: u64,
    pub spread: Real,
    /// Kinetic/potential energy ratio (damped) or NaN.
    pub energy_ratio: Real,
    /// Largest residual force / reference load.
    pub residual: Real,
}

/// How a relaxation ended.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RelaxOutcome {
    pub iterations: u64,
    pub converged: bool,
    /// Final value of the stopping measure (energy ratio or residual).
    pub stop_measure: Real,
    pub history: Vec<HistoryPoint>,
    /// Stopped early because [`RelaxContext::stop`] was set.
    pub interrupted: bool,
    /// Largest share of the vibrational energy created ([`EnergyWatch`]).
    pub energy_peak: Real,
}

impl RelaxOutcome {
    /// This stage's outcome followed by `next`'s (a later stage whose
    /// history counts on from this one's iterations).
    pub fn followed_by(mut self, next: RelaxOutcome) -> RelaxOutcome {
        self.history.extend(next.history);
        RelaxOutcome {
            iterations: self.iterations + next.iterations,
            converged: next.converged,
            stop_measure: next.stop_measure,
            history: self.history,
            interrupted: next.interrupted,
            energy_peak: self.energy_peak.max(next.energy_peak),
        }
    }
}

/// Iterations between refreshes of slowly updated force terms (the
/// cohesion reference F_a, §4.3.5: "once every thousand time steps").
pub const REFRESH_EVERY: u64 = 1000;

/// A refresh that changes F_a by less than this counts as settled.
pub const REFRESH_SETTLED: Real = 1e-3;

/// Move every particle: optionally kick `v += kick · F/m`, then
/// `x += dt v`; rebuild the neighbour list when some particle moved more
/// than half the skin (checked in the same parallel pass).
pub(crate) fn kick_drift(p: &mut Particles, list: &mut VerletList, kick: Real, dt: Real) {
    update_drift(p, list, dt, |v, f, inv_m| v + kick * f * inv_m);
}

/// Move every particle: `v ← velocity(v, F, 1/m)` per component, then
/// `x += dt v`; rebuild the neighbour list when some particle moved more
/// than half the skin (checked in the same parallel pass).
#[inline(always)]
pub(crate) fn update_drift<V>(p: &mut Particles, list: &mut VerletList, dt: Real, velocity: V)
where
    V: Fn(Real, Real, Real) -> Real + Sync + Send,
{
    debug_assert_eq!(
        list.chunks().last().map_or(0, |c| c.end),
        p.len(),
        "list built for these particles"
    );
    let limit = list.displacement_limit2();
    let moved = {
        let (xr, yr) = list.reference();
        let (fx, fy, inv_m) = (&p.fx, &p.fy, &p.inv_mass);
        crate::parallel::for_chunks(
            list.chunks(),
            [&mut p.x, &mut p.y, &mut p.vx, &mut p.vy],
            |c, [x, y, vx, vy]| {
                // The largest d² by its bit pattern: for d² ≥ 0 the order of
                // the bits is the order of the numbers, and a NaN's bits
                // exceed infinity's (a NaN displacement forces a rebuild).
                let mut worst: u64 = 0;
                let r = c.start..c.end;
                let (fx, fy, inv_m) = (&fx[r.clone()], &fy[r.clone()], &inv_m[r.clone()]);
                let (xr, yr) = (&xr[r.clone()], &yr[r]);
                let len = c.len();
                let (x, y, vx, vy) = (&mut x[..len], &mut y[..len], &mut vx[..len], &mut vy[..len]);
                for l in 0..len {
                    vx[l] = velocity(vx[l], fx[l], inv_m[l]);
                    vy[l] = velocity(vy[l], fy[l], inv_m[l]);
                    x[l] += dt * vx[l];
                    y[l] += dt * vy[l];
                    let (dx, dy) = (x[l] - xr[l], y[l] - yr[l]);
                    worst = worst.max((dx * dx + dy * dy).to_bits());
                }
                let worst = Real::from_bits(worst);
                if worst.is_nan() {
                    Real::INFINITY
                } else {
                    worst
                }
            },
        )
        .into_iter()
        .fold(0.0, Real::max)
    };
    if moved > limit {
        list.rebuild(p);
    }
}

/// The periodic work of a relaxation after iteration `it`: every
/// `guard.every` iterations the divergence checks and a look at the stop
/// flag (`out.interrupted`), every `history_every` a history point with
/// `energy_ratio`. Returns true when the relaxer must stop (interrupted).
#[allow(clippy::too_many_arguments)]
pub(crate) fn periodic(
    ctx: &RelaxContext,
    field: &ForceField,
    p: &Particles,
    list: &VerletList,
    it: u64,
    watch: &mut EnergyWatch,
    energy_ratio: Real,
    out: &mut RelaxOutcome,
) -> Result<bool, Divergence> {
    if it.is_multiple_of(ctx.guard.every) {
        ctx.guard.check(field, p, list, it, watch)?;
        if ctx.stop_requested() {
            out.interrupted = true;
            return Ok(true);
        }
    }
    if ctx.history_every > 0 && it.is_multiple_of(ctx.history_every) {
        out.history.push(HistoryPoint {
            iteration: it,
            spread: observables::spread(p),
            energy_ratio,
            residual: residual(p, ctx.reference_load),
        });
    }
    Ok(false)
}

/// Largest |F_i| over the reference load.
pub(crate) fn residual(p: &Particles, reference_load: Real) -> Real {
    let mut worst: Real = 0.0;
    for i in 0..p.len() {
        worst = worst.max(p.fx[i] * p.fx[i] + p.fy[i] * p.fy[i]);
    }
    worst.sqrt() / reference_load
}
