//! What a relaxer needs of a model (docs/model.md §6): the [`Model`]
//! trait. FIRE, damped dynamics and their combination are written against
//! it alone; the 2D tow ([`crate::models::tow2d`]) is one implementation.
//!
//! A model has bodies with `D` degrees of freedom each (translations,
//! and a disk's turn in a frictional tow),
//! stored as structure-of-arrays ([`Dofs`]), cut into the fixed chunks of
//! the parallel passes ([`crate::parallel`]). The trait is called once per
//! step (a force evaluation, a drift), never per pair: the pair loop stays
//! inside the model, monomorphised for its force laws.

use crate::math::Real;
use crate::parallel::{Acc, Chunk};

use super::{Divergence, Guard};

/// A per-body callback of the force pass: `finish(force, velocity, 1/m,
/// m)` with the body's final force, free to change its velocity (an
/// integrator's kick), returning what the pass adds up
/// ([`crate::parallel::combine`]: three sums and a maximum).
pub trait Finish<const D: usize>: Fn(&[Real; D], &mut [Real; D], Real, Real) -> Acc + Sync {}

impl<const D: usize, F> Finish<D> for F where
    F: Fn(&[Real; D], &mut [Real; D], Real, Real) -> Acc + Sync
{
}

/// The degrees of freedom of a model, borrowed for one pass: positions,
/// velocities and forces by component, masses, and what the neighbour
/// search needs to decide on a rebuild.
pub struct Dofs<'a, const D: usize> {
    /// Positions, m.
    pub x: [&'a mut [Real]; D],
    /// Velocities, m/s.
    pub v: [&'a mut [Real]; D],
    /// Forces of the last evaluation, N (a preconditioner may replace them
    /// by the direction it mixes in).
    pub f: [&'a mut [Real]; D],
    /// Masses m_i, kg.
    pub mass: &'a [Real],
    /// 1/m_i, 1/kg.
    pub inv_mass: &'a [Real],
    /// The fixed chunks of the parallel passes.
    pub chunks: &'a [Chunk],
    /// Positions at the last neighbour-list build (of the first
    /// `spatial` components).
    pub reference: [&'a [Real]; D],
    /// The components that move a body in space (the neighbour list's
    /// displacement check): the first `spatial` of the `D`; a disk's turn
    /// (docs/friction.md) does not.
    pub spatial: usize,
    /// Largest squared displacement from `reference` before the neighbour
    /// list must be rebuilt, m².
    pub rebuild_limit2: Real,
}

/// The energy of a model's conservative forces for the energy watch
/// ([`super::EnergyWatch`]), J.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MechanicalEnergy {
    /// The potential energy of every conservative force.
    pub potential: Real,
    /// Its elastic part (springs of the contacts): with the kinetic energy
    /// the vibrational energy the watch compares against.
    pub elastic: Real,
    /// The size of the potential's large terms that cancel (tension,
    /// attraction): sums of them lose about 1e-14 of it to round-off.
    pub magnitude: Real,
    /// Work done so far by forces that are not the gradient of the
    /// potential (added up by the model between observations).
    pub nonconservative_work: Real,
    /// A value that changes when a refresh moves the model's slowly
    /// updated terms (the energy's origin then moves: the watch restarts).
    pub reference: Real,
}

/// Anything FIRE and damped dynamics can relax.
pub trait Model<const D: usize> {
    /// What the model keeps between two observations of the energy watch
    /// (e.g. positions to integrate a non-conservative force's work).
    type WatchMemory: Default;

    /// Number of bodies.
    fn len(&self) -> usize;

    /// True without bodies.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The stable identity of body `i` (its storage order may change).
    fn id(&self, i: usize) -> u32;

    /// The degrees of freedom for one pass.
    fn dofs(&mut self) -> Dofs<'_, D>;

    /// Rebuild the neighbour search now (bodies may be re-sorted).
    fn rebuild_neighbours(&mut self);

    /// Rebuild the neighbour search if some body moved too far.
    fn update_neighbours(&mut self);

    /// Evaluate every force into [`Dofs::f`], then call `finish` on every
    /// body (see [`Finish`]). Returns the elastic energy (0 unless
    /// `with_energy`) and `finish`'s accumulators combined in chunk order.
    fn forces_then<F: Finish<D>>(&mut self, with_energy: bool, finish: F) -> (Real, Acc);

    /// Refresh slowly updated force terms; returns their relative change
    /// (0 when nothing moved or there are none).
    fn refresh(&mut self) -> Real;

    /// The integrator's current time step (forces that stop a body within
    /// one step need it), s.
    fn set_time_step(&mut self, dt: Real);

    /// With `false`, every dissipative force (dashpots, virtual damping) is
    /// switched off until switched on again: what a static relaxer
    /// minimises.
    fn set_dissipation(&mut self, on: bool);

    /// Whether a softer first stage leads to the same equilibrium (false
    /// where a slowly built-up term makes the path matter).
    fn allows_soft_start(&self) -> bool;

    /// Make the contacts `factor` times softer (restitution kept) until
    /// [`Model::harden`].
    fn soften(&mut self, factor: Real);

    /// Pad the bodies' contact sizes so that contacts `factor` times
    /// softer, at the current forces, sit at the real stiffness's centre
    /// distances (FIRE's matched soft stage); undone by [`Model::harden`].
    fn match_soft_contacts(&mut self, factor: Real);

    /// Undo [`Model::soften`] and [`Model::match_soft_contacts`] exactly.
    fn harden(&mut self);

    /// The energy watch's look at the current state.
    fn energy(&self, memory: &mut Self::WatchMemory) -> MechanicalEnergy;

    /// Model-specific signs of divergence against the `guard`'s limits
    /// (bodies out of the domain, absurd overlaps), in that order;
    /// non-finite numbers and energy growth are checked by the relaxer.
    fn check(&self, iteration: u64, guard: &Guard) -> Result<(), Divergence>;

    /// The model's headline observable for the history (the tow's spread), m.
    fn observable(&self) -> Real;

    /// Whether FIRE mixes its velocities in the mass metric,
    /// `v ← (1 − α) v + α (|v|_M / |F|_M⁻¹) M⁻¹F`, FIRE in the coordinates
    /// √m x, instead of `v ← (1 − α) v + α (|v| / |F|) F`
    /// (docs/chains.md §2.3). The two agree for equal masses; a model whose
    /// fictitious masses span orders of magnitude needs the first, since
    /// the second gives a stiff, heavy body a velocity out of all proportion
    /// to its own dynamics.
    fn mixes_in_mass_metric(&self) -> bool {
        false
    }

    /// Start a preconditioner of gain `gain` for FIRE's next stage; false
    /// when the model has none (FIRE then kicks with the plain masses).
    fn start_preconditioner(&mut self, _gain: Real) -> bool {
        false
    }

    /// FIRE's kick in the preconditioned metric at iteration `it`:
    /// `v += Δt M⁻¹F`, leaving `m M⁻¹F` in the forces; returns
    /// `(vᵀ M v, Fᵀ M⁻¹ F)` after the kick. Only after
    /// [`Model::start_preconditioner`] returned true.
    fn preconditioned_kick(&mut self, _dt: Real, _it: u64) -> (Real, Real) {
        unreachable!("no preconditioner was started")
    }

    /// `½ vᵀ M v` in the preconditioner's metric, if one is running, J.
    fn metric_kinetic_energy(&mut self) -> Option<Real> {
        None
    }

    /// End the preconditioner of [`Model::start_preconditioner`].
    fn stop_preconditioner(&mut self) {}
}

/// `Σ_d a_d b_d` of one body (summed from zero in component order).
#[inline(always)]
pub fn dot<const D: usize>(a: &[Real; D], b: &[Real; D]) -> Real {
    let mut s = 0.0;
    for d in 0..D {
        s += a[d] * b[d];
    }
    s
}
