//! Relaxers that bring a model to static equilibrium (docs/model.md §6): damped
//! dynamics (the thesis's protocol) and FIRE 2.0. Both share the
//! divergence guard and the history they record, and know a model only
//! through the [`Model`] trait.

pub mod choice;
pub mod damped;
pub mod fire;
pub mod model;

use crate::math::Real;

pub use choice::{Choice, Features, MethodRequest};
pub use damped::DampedDynamics;
pub use fire::Fire;
pub use model::{Dofs, Finish, MechanicalEnergy, Model};

/// A relaxation method, chosen once per run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum Relaxer {
    /// Damped dynamics (docs/model.md §6.1).
    Damped(DampedDynamics),
    /// FIRE 2.0 (docs/model.md §6.2).
    Fire(Fire),
    /// Damped dynamics (the thesis's path, stopped at a looser energy
    /// ratio) handed over to FIRE, which relaxes the state it reached to
    /// the force tolerance (`solver.fire_finish`). The damped stage picks
    /// the metastable state (docs/model.md §6: path dependence); FIRE only
    /// removes the ring-down and the creep left in it.
    DampedThenFire {
        /// The first, damped stage.
        damped: DampedDynamics,
        /// The FIRE stage that finishes it.
        fire: Fire,
    },
}

impl Relaxer {
    /// The relaxer's name in the outputs ("damped", "fire", "damped_then_fire").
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

    /// The same method stopping at `tolerance` instead: the energy ratio
    /// of damped dynamics, the residual of FIRE (and of the FIRE finish
    /// of damped-then-FIRE, whose hand-over stays).
    pub fn with_tolerance(&self, tolerance: Real) -> Relaxer {
        match self {
            Relaxer::Damped(d) => Relaxer::Damped(DampedDynamics {
                energy_tolerance: tolerance,
                ..d.clone()
            }),
            Relaxer::Fire(f) => Relaxer::Fire(Fire {
                force_tolerance: tolerance,
                ..f.clone()
            }),
            Relaxer::DampedThenFire { damped, fire } => Relaxer::DampedThenFire {
                damped: damped.clone(),
                fire: Fire {
                    force_tolerance: tolerance,
                    ..fire.clone()
                },
            },
        }
    }

    /// Relax `model` until the method's stopping rule holds.
    pub fn relax<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        ctx: &RelaxContext,
    ) -> Result<RelaxOutcome, Divergence> {
        match self {
            Relaxer::Damped(d) => d.relax(model, ctx),
            Relaxer::Fire(f) => without_dissipation(model, |m| f.relax(m, ctx)),
            Relaxer::DampedThenFire { damped, fire } => {
                let path = damped.relax(model, ctx)?;
                if path.interrupted || !path.converged {
                    return Ok(path);
                }
                let offset = path.iterations;
                let finish = without_dissipation(model, |m| fire.relax_from(m, ctx, offset))?;
                Ok(path.followed_by(finish))
            }
        }
    }
}

/// Run a static relaxer (FIRE) on the conservative part of `model` (no
/// dashpots, no virtual damping), whatever its outcome.
fn without_dissipation<M: Model<D>, const D: usize>(
    model: &mut M,
    relax: impl FnOnce(&mut M) -> Result<RelaxOutcome, Divergence>,
) -> Result<RelaxOutcome, Divergence> {
    model.set_dissipation(false);
    let out = relax(model);
    model.set_dissipation(true);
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
    /// A context that records no history, shows no progress and cannot
    /// be stopped: the tests' and the examples'.
    pub fn quiet(reference_load: Real, guard: Guard) -> Self {
        Self {
            reference_load,
            guard,
            history_every: 0,
            progress: None,
            stop: None,
        }
    }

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
    /// Ask for a stop.
    pub fn set(&self) {
        self.0.store(true, std::sync::atomic::Ordering::SeqCst);
    }

    /// Whether a stop was asked for.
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
    /// Call every this many iterations (≥ 1).
    pub every: u64,
    /// Called with the iteration and the stopping measure.
    pub callback: std::sync::Arc<dyn Fn(u64, Real) + Send + Sync>,
}

impl ProgressHook {
    /// A hook calling `callback` every `every` iterations (at least 1).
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
    /// Consecutive checks over `energy_limit` that stop the run.
    pub energy_checks: u32,
}

/// Watches the mechanical energy `H = E_kin + U − W` of a relaxation
/// (docs/model.md §6; U the model's potential, W the work of its
/// non-conservative forces, [`MechanicalEnergy`]). Damped dynamics and
/// FIRE only ever remove energy from the conservative system, so `H` can
/// rise above its lowest value only by the integrator's error, a small
/// fraction of the vibrational energy `E_kin + E_elastic` for a stable time
/// step. A time step past the stability limit creates energy instead: the
/// excess of `H` over its lowest value becomes most of the vibrational
/// energy, check after check. The watch reports that excess as a share of
/// the vibrational energy (a test measures its peak on every model). A
/// refresh of the model's slow terms ([`MechanicalEnergy::reference`])
/// moves `H` and restarts the watch.
#[derive(Debug, Default)]
pub struct EnergyWatch<W> {
    lowest: Option<Real>,
    reference: Real,
    /// What the model keeps between observations.
    memory: W,
    /// Checks in a row whose share was above the guard's limit.
    above: u32,
    /// Largest share seen.
    pub peak: Real,
    /// The kinetic energy in the relaxer's own metric, when it is not
    /// `½ Σ m v²` (FIRE's preconditioner), J; taken once.
    pub kinetic: Option<Real>,
}

impl<W: Default> EnergyWatch<W> {
    /// Take the energy of the current state; returns the share of the
    /// vibrational energy that `H` has gained over its lowest value.
    pub fn observe<M: Model<D, WatchMemory = W>, const D: usize>(&mut self, model: &mut M) -> Real {
        let kinetic = match self.kinetic.take() {
            Some(k) => k,
            None => kinetic_energy(&model.dofs()),
        };
        let energy = model.energy(&mut self.memory);
        if energy.reference != self.reference {
            self.lowest = None;
            self.reference = energy.reference;
        }
        let h = kinetic + energy.potential - energy.nonconservative_work;
        let lowest = self.lowest.map_or(h, |l| l.min(h));
        self.lowest = Some(lowest);
        let vibration = kinetic + energy.elastic;
        // Sums of terms as large as the tension's potential lose this much.
        let roundoff = 1e-14 * (energy.magnitude + vibration);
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

/// Kinetic energy `Σ ½ m |v|²` of a model's bodies, J.
pub fn kinetic_energy<const D: usize>(d: &Dofs<'_, D>) -> Real {
    let mut e = 0.0;
    for i in 0..d.mass.len() {
        let mut v2 = 0.0;
        for c in 0..D {
            v2 += d.v[c][i] * d.v[c][i];
        }
        e += 0.5 * d.mass[i] * v2;
    }
    e
}

/// A run that blew up: where, what, and what to do about it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("diverged at iteration {iteration}: {quantity}; {hint}")]
pub struct Divergence {
    /// Iteration at which it was seen.
    pub iteration: u64,
    /// What went out of range, with its value.
    pub quantity: String,
    /// What to do about it.
    pub hint: String,
}

/// The hint of a divergence that a too large time step explains.
pub const HINT_TIME_STEP: &str = "the time step is probably too large for the stiffness: lower solver.time_step_fraction (or raise solver.max_overlap); if solver.stiffness_n_per_m is set, it may be too soft for the load";

/// Energy created beyond this share of the vibrational energy at
/// [`ENERGY_CHECKS`] divergence checks in a row stops a run as diverged
/// (see [`EnergyWatch`]).
pub const ENERGY_LIMIT: Real = 0.5;
/// Consecutive divergence checks over [`ENERGY_LIMIT`] that stop a run as diverged.
pub const ENERGY_CHECKS: u32 = 3;

impl Guard {
    /// The guard every run uses: bodies within ±`domain` m, overlaps
    /// below half a radius, the energy watch's [`ENERGY_LIMIT`] and
    /// [`ENERGY_CHECKS`], checked every `every` iterations.
    pub fn standard(domain: Real, every: u64) -> Self {
        Self {
            domain,
            overlap_limit: 0.5,
            every,
            energy_limit: ENERGY_LIMIT,
            energy_checks: ENERGY_CHECKS,
        }
    }

    /// Ok, or the first sign of divergence found in `model`: a non-finite
    /// number, energy created for several checks in a row ([`EnergyWatch`]),
    /// then the model's own signs ([`Model::check`]: a body out of the
    /// domain, an absurd overlap), in this order.
    pub fn check<M: Model<D>, const D: usize>(
        &self,
        model: &mut M,
        iteration: u64,
        watch: &mut EnergyWatch<M::WatchMemory>,
    ) -> Result<(), Divergence> {
        let bad = {
            let d = model.dofs();
            (0..d.mass.len())
                .find(|&i| !(0..D).all(|c| d.x[c][i].is_finite() && d.v[c][i].is_finite()))
        };
        if let Some(i) = bad {
            return Err(Divergence {
                iteration,
                quantity: format!(
                    "particle {} has a non-finite position or velocity",
                    model.id(i)
                ),
                hint: HINT_TIME_STEP.into(),
            });
        }
        let share = watch.observe(model);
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
                    kinetic_energy(&model.dofs()),
                    watch.above,
                    self.every,
                    self.energy_limit,
                ),
                hint: HINT_TIME_STEP.into(),
            });
        }
        model.check(iteration, self)
    }
}

/// One point of a relaxation's history (thesis fig. 4.7).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct HistoryPoint {
    /// Iteration.
    pub iteration: u64,
    /// Spread w, m.
    pub spread: Real,
    /// Kinetic/potential energy ratio (damped) or NaN.
    pub energy_ratio: Real,
    /// Largest residual force / reference load.
    pub residual: Real,
}

/// How a relaxation ended.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RelaxOutcome {
    /// Iterations run.
    pub iterations: u64,
    /// Whether the stopping rule was met.
    pub converged: bool,
    /// Final value of the stopping measure (energy ratio or residual).
    pub stop_measure: Real,
    /// History points, when recorded.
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

/// Move every body: optionally kick `v += kick · F/m`, then `x += dt v`;
/// rebuild the neighbour list when some body moved more than the list
/// allows (checked in the same parallel pass).
pub(crate) fn kick_drift<M: Model<D>, const D: usize>(model: &mut M, kick: Real, dt: Real) {
    update_drift(model, dt, |v, f, inv_m| v + kick * f * inv_m);
}

/// Move every body: `v ← velocity(v, F, 1/m)` per component, then
/// `x += dt v`; rebuild the neighbour list when some body moved more than
/// the list allows (checked in the same parallel pass).
#[inline(always)]
pub(crate) fn update_drift<M: Model<D>, const D: usize, V>(model: &mut M, dt: Real, velocity: V)
where
    V: Fn(Real, Real, Real) -> Real + Sync + Send,
{
    let (moved, limit) = {
        let Dofs {
            x,
            v,
            f,
            inv_mass,
            chunks,
            reference,
            rebuild_limit2,
            spatial,
            ..
        } = model.dofs();
        let f: [&[Real]; D] = f.map(|f| &*f);
        let moved = crate::parallel::for_chunks2(chunks, x, v, |c, x, v| {
            // The largest d² by its bit pattern: for d² ≥ 0 the order of
            // the bits is the order of the numbers, and a NaN's bits
            // exceed infinity's (a NaN displacement forces a rebuild).
            let mut worst: u64 = 0;
            let r = c.start..c.end;
            let len = c.len();
            let inv_m = &inv_mass[r.clone()];
            let f: [&[Real]; D] = std::array::from_fn(|k| &f[k][r.clone()]);
            let xr: [&[Real]; D] = std::array::from_fn(|k| &reference[k][r.clone()]);
            let x = x.map(|x| &mut x[..len]);
            let v = v.map(|v| &mut v[..len]);
            for l in 0..len {
                let mut d2 = 0.0;
                for k in 0..D {
                    v[k][l] = velocity(v[k][l], f[k][l], inv_m[l]);
                    x[k][l] += dt * v[k][l];
                    if k < spatial {
                        let d = x[k][l] - xr[k][l];
                        d2 += d * d;
                    }
                }
                worst = worst.max(Real::to_bits(d2));
            }
            let worst = Real::from_bits(worst);
            if worst.is_nan() {
                Real::INFINITY
            } else {
                worst
            }
        })
        .into_iter()
        .fold(0.0, Real::max);
        (moved, rebuild_limit2)
    };
    if moved > limit {
        model.rebuild_neighbours();
    }
}

/// Set every velocity to zero.
pub(crate) fn stop<M: Model<D>, const D: usize>(model: &mut M) {
    for v in model.dofs().v {
        v.fill(0.0);
    }
}

/// The periodic work of a relaxation after iteration `it`: every
/// `guard.every` iterations the divergence checks and a look at the stop
/// flag (`out.interrupted`), every `history_every` a history point with
/// `energy_ratio`. Returns true when the relaxer must stop (interrupted).
pub(crate) fn periodic<M: Model<D>, const D: usize>(
    ctx: &RelaxContext,
    model: &mut M,
    it: u64,
    watch: &mut EnergyWatch<M::WatchMemory>,
    energy_ratio: Real,
    out: &mut RelaxOutcome,
) -> Result<bool, Divergence> {
    if it.is_multiple_of(ctx.guard.every) {
        ctx.guard.check(model, it, watch)?;
        if ctx.stop_requested() {
            out.interrupted = true;
            return Ok(true);
        }
    }
    if ctx.history_every > 0 && it.is_multiple_of(ctx.history_every) {
        out.history.push(HistoryPoint {
            iteration: it,
            spread: model.observable(),
            energy_ratio,
            residual: residual(model, ctx.reference_load),
        });
    }
    Ok(false)
}

/// Largest |F_i| over the reference load.
pub(crate) fn residual<M: Model<D>, const D: usize>(model: &mut M, reference_load: Real) -> Real {
    let d = model.dofs();
    let mut worst: Real = 0.0;
    for i in 0..d.mass.len() {
        let mut f2 = 0.0;
        for c in 0..D {
            f2 += d.f[c][i] * d.f[c][i];
        }
        worst = worst.max(f2);
    }
    worst.sqrt() / reference_load
}
