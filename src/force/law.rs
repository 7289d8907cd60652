//! Contact laws composed from slots (docs/model.md §4.1), as LAMMPS's
//! granular sub-models are: a law is one choice per slot — elastic normal
//! force, normal damping, tangential force, rolling resistance, adhesion —
//! made once per run. [`ContactLaw::with_pair_law`] turns the choices into
//! one concrete [`PairLaw`] type before a pair loop starts, so the loop is
//! compiled for that combination and never branches on a slot.
//!
//! The families today:
//! - normal: linear spring `k δ` (thesis eq. 4.1);
//! - damping: none, or a viscous dashpot `γ (−v_ij·n)` (eq. 4.2);
//! - tangential: none, the thesis's one-step Coulomb limiter on the bar
//!   ([`WallFriction`], §4.10; bar contacts only), or Cundall–Strack
//!   friction ([`CundallStrack`], docs/friction.md; the disks rotate);
//! - rolling: none, or a capped spring–dashpot on the rolling displacement
//!   (the same law as Cundall–Strack's, docs/friction.md);
//! - adhesion: none, or the thesis's constant attraction `s F_a` while in
//!   contact ([`Cohesion`], §4.9).

use super::contact::{LinearSpring, LinearSpringDashpot, NormalForce};
use super::history::ContactState;
pub use super::tangential::CundallStrack;
use crate::math::Real;

/// The elastic normal force.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Normal {
    /// `F = k δ`.
    Linear {
        /// k, N/m.
        stiffness: Real,
    },
}

/// The normal force's dissipation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Damping {
    /// None (a static relaxer's conservative forces).
    None,
    /// `γ (−v_ij·n)`.
    Viscous {
        /// γ, kg/s.
        coefficient: Real,
    },
}

/// The tangential force.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Tangential {
    /// None: contacts are frictionless.
    None,
    /// The thesis's bar friction (bar contacts only, §4.10).
    ThesisClip(WallFriction),
    /// Cundall–Strack: a spring and dashpot on the stored tangential
    /// displacement, capped at μ |F_n| (docs/friction.md).
    CundallStrack(CundallStrack),
}

/// The rolling resistance.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Rolling {
    /// None.
    None,
    /// A spring and dashpot on the relative rolling displacement, the
    /// resisting force capped at μ_r |F_n| (a torque a_eff times it,
    /// docs/friction.md).
    Resistance(CundallStrack),
}

/// The attraction between touching surfaces.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Adhesion {
    /// None.
    None,
    /// The thesis's cohesion (§4.9): `s F_a` along −n while touching.
    Constant(Cohesion),
}

/// Cohesion (eq. 4.21): touching particles attract with `s · F_a` along −n,
/// F_a the mean contact force near the packing's bottom centre, refreshed
/// periodically and zero at the start.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Cohesion {
    /// s.
    pub factor: Real,
    /// F_a, N (the last refresh).
    pub reference_force: Real,
}

impl Cohesion {
    /// The attraction s · F_a, N.
    pub fn attraction(&self) -> Real {
        self.factor * self.reference_force
    }

    /// Refresh F_a self-consistently from the mean elastic push ⟨k δ⟩ of
    /// the contacts at the core (None: no contact there, F_a = 0):
    /// F_a = ⟨k δ⟩ − s F_a, so F_a = ⟨k δ⟩ / (1 + s) (docs/model.md §4.9).
    /// Returns F_a's relative change (0 when it did not move).
    pub fn refresh(&mut self, mean_push: Option<Real>) -> Real {
        let new = mean_push.map_or(0.0, |push| (push / (1.0 + self.factor)).max(0.0));
        let old = std::mem::replace(&mut self.reference_force, new);
        if new == old {
            0.0
        } else {
            (new - old).abs() / new.abs().max(old.abs())
        }
    }
}

/// Coulomb friction of the bar on touching particles: opposes the lateral
/// motion and force, at most μ N. The friction force is
/// `−clip(F_x + (m/Δt) v_x, ±μ N)`: it cancels the other lateral forces and
/// stops the particle within one step when it can, and slides it with μ N
/// when it cannot (so it holds a resting particle and stops a sliding one).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct WallFriction {
    /// μ.
    pub coefficient: Real,
    /// Δt of the integrator, s.
    pub time_step: Real,
}

impl WallFriction {
    /// The friction to subtract from the lateral force `lateral` of a
    /// particle of mass `mass` moving at `vx` with bar normal force
    /// `normal`: `clip(F_x + (m/Δt) v_x, ±μ N)`, zero off the bar.
    #[inline(always)]
    pub fn force(&self, lateral: Real, vx: Real, mass: Real, normal: Real) -> Real {
        if normal > 0.0 {
            let limit = self.coefficient * normal;
            (lateral + mass / self.time_step * vx).clamp(-limit, limit)
        } else {
            0.0
        }
    }
}

/// One contact law: a choice in every slot.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ContactLaw {
    /// Elastic normal force.
    pub normal: Normal,
    /// Normal damping.
    pub damping: Damping,
    /// Tangential force.
    pub tangential: Tangential,
    /// Rolling resistance.
    pub rolling: Rolling,
    /// Adhesion.
    pub adhesion: Adhesion,
}

/// A pair law as the pair loop calls it: the normal force and elastic
/// energy ([`NormalForce`]) and what a contact remembers ([`ContactState`],
/// kept per pair by [`super::history::ContactStore`]).
pub trait PairLaw: NormalForce {
    /// What one contact of this law remembers (`()`: nothing).
    type State: ContactState;

    /// The normal force of a touching pair (as [`NormalForce::force`]),
    /// reading and updating the contact's state.
    #[inline(always)]
    fn pair_force(&self, overlap: Real, approach_speed: Real, _state: &mut Self::State) -> Real {
        self.force(overlap, approach_speed)
    }
}

impl PairLaw for LinearSpring {
    type State = ();
}

impl PairLaw for LinearSpringDashpot {
    type State = ();
}

impl<L: PairLaw> PairLaw for Cohesive<L> {
    type State = L::State;
}

/// A normal law with a constant attraction while in contact (the
/// [`Adhesion::Constant`] slot).
#[derive(Clone, Copy, Debug)]
pub struct Cohesive<L> {
    /// The law without the attraction.
    pub law: L,
    /// s F_a, N.
    pub attraction: Real,
}

impl<L: NormalForce> NormalForce for Cohesive<L> {
    #[inline(always)]
    fn force(&self, overlap: Real, approach_speed: Real) -> Real {
        self.law.force(overlap, approach_speed) - self.attraction
    }
    /// The elastic energy only (the stopping ratio stays positive).
    #[inline(always)]
    fn energy(&self, overlap: Real) -> Real {
        self.law.energy(overlap)
    }
}

/// Code to run with the concrete pair law of a [`ContactLaw`] (a generic
/// closure: Rust closures cannot be generic, so this is a trait).
pub trait WithPairLaw {
    /// What the code returns.
    type Output;
    /// Run with `law`.
    fn run<L: PairLaw>(self, law: &L) -> Self::Output;
}

impl ContactLaw {
    /// A linear spring–dashpot without tangential force, rolling
    /// resistance or adhesion (the thesis's frictionless contact).
    pub fn spring_dashpot(law: LinearSpringDashpot) -> Self {
        Self {
            normal: Normal::Linear {
                stiffness: law.stiffness,
            },
            damping: Damping::Viscous {
                coefficient: law.damping,
            },
            tangential: Tangential::None,
            rolling: Rolling::None,
            adhesion: Adhesion::None,
        }
    }

    /// Spring stiffness k, N/m.
    pub fn stiffness(&self) -> Real {
        match self.normal {
            Normal::Linear { stiffness } => stiffness,
        }
    }

    /// The dashpot's γ (0 without one), kg/s.
    pub fn damping_coefficient(&self) -> Real {
        match self.damping {
            Damping::None => 0.0,
            Damping::Viscous { coefficient } => coefficient,
        }
    }

    /// The normal spring and dashpot as one law (γ = 0 without a dashpot).
    pub fn normal_law(&self) -> LinearSpringDashpot {
        LinearSpringDashpot {
            stiffness: self.stiffness(),
            damping: self.damping_coefficient(),
        }
    }

    /// The same law without its dashpots (normal, tangential, rolling).
    pub fn without_damping(self) -> Self {
        let undamped = |law: CundallStrack| CundallStrack {
            damping: 0.0,
            ..law
        };
        Self {
            damping: Damping::None,
            tangential: match self.tangential {
                Tangential::CundallStrack(t) => Tangential::CundallStrack(undamped(t)),
                other => other,
            },
            rolling: match self.rolling {
                Rolling::Resistance(r) => Rolling::Resistance(undamped(r)),
                Rolling::None => Rolling::None,
            },
            ..self
        }
    }

    /// The Cundall–Strack law of the tangential slot, if any.
    pub fn friction(&self) -> Option<CundallStrack> {
        match self.tangential {
            Tangential::CundallStrack(t) => Some(t),
            _ => None,
        }
    }

    /// The rolling resistance of the rolling slot, if any.
    pub fn rolling_resistance(&self) -> Option<CundallStrack> {
        match self.rolling {
            Rolling::Resistance(r) => Some(r),
            Rolling::None => None,
        }
    }

    /// Whether the law makes the disks turn (a tangential force at the
    /// contact point or a rolling torque: docs/friction.md).
    pub fn turns(&self) -> bool {
        self.friction().is_some() || self.rolling_resistance().is_some()
    }

    /// The law `factor` times softer, restitution kept (k/factor,
    /// γ/√factor, see [`LinearSpringDashpot::softer`]).
    pub fn softer(self, factor: Real) -> Self {
        let soft = self.normal_law().softer(factor);
        Self {
            normal: Normal::Linear {
                stiffness: soft.stiffness,
            },
            damping: match self.damping {
                Damping::None => Damping::None,
                Damping::Viscous { .. } => Damping::Viscous {
                    coefficient: soft.damping,
                },
            },
            ..self
        }
    }

    /// The cohesion of the adhesion slot, if any.
    pub fn cohesion(&self) -> Option<&Cohesion> {
        match &self.adhesion {
            Adhesion::Constant(c) => Some(c),
            Adhesion::None => None,
        }
    }

    /// The same, to be refreshed.
    pub fn cohesion_mut(&mut self) -> Option<&mut Cohesion> {
        match &mut self.adhesion {
            Adhesion::Constant(c) => Some(c),
            Adhesion::None => None,
        }
    }

    /// The attraction s F_a of the adhesion slot (0 without one), N.
    pub fn attraction(&self) -> Real {
        self.cohesion().map_or(0.0, Cohesion::attraction)
    }

    /// The thesis's bar friction of the tangential slot, if any.
    pub fn wall_friction(&self) -> Option<WallFriction> {
        match self.tangential {
            Tangential::ThesisClip(f) => Some(f),
            _ => None,
        }
    }

    /// Run `code` with the concrete pair law of this choice of normal and
    /// adhesion slots: a spring, a spring–dashpot (γ ≠ 0), each with a
    /// constant attraction when the adhesion slot holds a non-zero one. A
    /// zero γ or attraction takes the law without it, which gives the same
    /// bits for any finite state and skips the arithmetic. The tangential
    /// and rolling slots (Cundall–Strack) are the frictional pair loop's
    /// ([`super::friction`]).
    ///
    /// # Panics
    /// On the thesis's limiter in a particle–particle law: it acts on bar
    /// contacts only.
    pub fn with_pair_law<U: WithPairLaw>(&self, code: U) -> U::Output {
        assert!(
            !matches!(self.tangential, Tangential::ThesisClip(_)),
            "the thesis's bar friction acts on bar contacts only"
        );
        let attraction = self.attraction();
        let law = self.normal_law();
        match (law.damping == 0.0, attraction == 0.0) {
            (true, true) => code.run(&LinearSpring {
                stiffness: law.stiffness,
            }),
            (false, true) => code.run(&law),
            (true, false) => code.run(&Cohesive {
                law: LinearSpring {
                    stiffness: law.stiffness,
                },
                attraction,
            }),
            (false, false) => code.run(&Cohesive { law, attraction }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> ContactLaw {
        ContactLaw::spring_dashpot(LinearSpringDashpot {
            stiffness: 2.0e5,
            damping: 0.03,
        })
    }

    /// Which concrete law the dispatch picks, seen through its forces.
    struct Probe;
    impl WithPairLaw for Probe {
        type Output = (Real, Real, Real);
        fn run<L: PairLaw>(self, law: &L) -> Self::Output {
            let mut state = L::State::default();
            (
                law.force(4.0e-8, 0.5),
                law.pair_force(4.0e-8, 0.5, &mut state),
                law.energy(4.0e-8),
            )
        }
    }

    /// Golden snapshots of the four combinations the slots give today
    /// (fixed numbers: a regression guard on each law's formula).
    #[test]
    fn golden_force_snapshots_per_combination() {
        let k = 2.0e5;
        let (overlap, speed) = (4.0e-8, 0.5);
        let spring_dashpot = k * overlap + 0.03 * speed;
        let elastic = 0.5 * k * overlap * overlap;
        let law = sample();
        assert_eq!(
            law.with_pair_law(Probe),
            (spring_dashpot, spring_dashpot, elastic)
        );
        let spring = law.without_damping();
        assert_eq!(
            spring.with_pair_law(Probe),
            (k * overlap, k * overlap, elastic)
        );
        let glued = ContactLaw {
            adhesion: Adhesion::Constant(Cohesion {
                factor: 4.0,
                reference_force: 1.0e-3,
            }),
            ..law
        };
        assert_eq!(glued.attraction(), 4.0e-3);
        assert_eq!(
            glued.with_pair_law(Probe),
            (spring_dashpot - 4.0e-3, spring_dashpot - 4.0e-3, elastic)
        );
        assert_eq!(
            glued.without_damping().with_pair_law(Probe),
            (k * overlap - 4.0e-3, k * overlap - 4.0e-3, elastic)
        );
        assert!((spring_dashpot - 0.023).abs() < 1e-15);
        assert!((elastic - 1.6e-10).abs() < 1e-24);
    }

    /// A cohesion of zero reference force is the law without it, bit for bit.
    #[test]
    fn a_zero_attraction_is_no_adhesion() {
        let law = sample();
        let unsettled = ContactLaw {
            adhesion: Adhesion::Constant(Cohesion {
                factor: 4.0,
                reference_force: 0.0,
            }),
            ..law
        };
        assert_eq!(unsettled.with_pair_law(Probe), law.with_pair_law(Probe));
    }

    /// Softening scales the normal slots only and keeps the restitution;
    /// without a dashpot it stays without one.
    #[test]
    fn softening_touches_the_normal_slots_only() {
        let law = ContactLaw {
            adhesion: Adhesion::Constant(Cohesion {
                factor: 2.0,
                reference_force: 1.0,
            }),
            ..sample()
        };
        let soft = law.softer(4.0);
        assert_eq!(soft.stiffness(), 5.0e4);
        assert_eq!(soft.damping_coefficient(), 0.015);
        assert_eq!(soft.adhesion, law.adhesion);
        assert_eq!(law.without_damping().softer(4.0).damping, Damping::None);
        let m = 1e-7;
        let (hard, softened) = (law.normal_law(), soft.normal_law());
        assert!((hard.restitution(m) - softened.restitution(m)).abs() < 1e-12);
    }

    /// The bar's limiter: holds below μN (cancels the lateral force plus
    /// the momentum of one step), slides with μN above it, nothing off the bar.
    #[test]
    fn the_thesis_limiter_clips_at_mu_n() {
        let f = WallFriction {
            coefficient: 0.2,
            time_step: 1e-3,
        };
        assert_eq!(f.force(0.05, 0.0, 1.0, 1.0), 0.05);
        assert_eq!(f.force(0.5, 0.0, 1.0, 1.0), 0.2);
        assert_eq!(f.force(-0.5, 0.0, 1.0, 1.0), -0.2);
        assert!((f.force(0.0, 1e-4, 1.0, 1.0) - 0.1).abs() < 1e-15);
        assert_eq!(f.force(0.5, 1.0, 1.0, 0.0), 0.0);
        let bar = ContactLaw {
            tangential: Tangential::ThesisClip(f),
            ..sample()
        };
        assert_eq!(bar.wall_friction(), Some(f));
        assert_eq!(sample().wall_friction(), None);
    }

    #[test]
    #[should_panic(expected = "bar contacts only")]
    fn the_limiter_is_refused_between_particles() {
        let law = ContactLaw {
            tangential: Tangential::ThesisClip(WallFriction {
                coefficient: 0.1,
                time_step: 1.0,
            }),
            ..sample()
        };
        law.with_pair_law(Probe);
    }
}
