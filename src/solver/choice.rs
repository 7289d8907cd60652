//! `solver.method = "auto"`: which relaxer a run uses, picked once from the
//! model's features (docs/model.md §6), with the reason shown to the
//! user, and a warning where an explicit choice is known to mislead.

use serde::{Deserialize, Serialize};

use crate::math::Real;
use crate::simulation::Method;

/// `solver.method` as a case asks for it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodRequest {
    /// Picked from the model's features by [`choose`].
    #[default]
    Auto,
    /// Damped dynamics, whatever the model.
    Damped,
    /// FIRE, whatever the model.
    Fire,
}

/// What of a model decides its relaxer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Features {
    /// Cohesion factor s (docs/model.md §4.9).
    pub cohesion: Real,
    /// The thesis's bar friction μ (docs/model.md §4.8).
    pub wall_friction: Real,
    /// The largest Cundall–Strack μ, between filaments or on the bar
    /// (docs/friction.md).
    pub friction: Real,
    /// The rolling resistance μ_r.
    pub rolling_friction: Real,
    /// Radii drawn from a distribution (not all equal).
    pub polydisperse: bool,
    /// Particles in the cross-section.
    pub particles: usize,
    /// `solver.fire_finish` when the case sets it.
    pub fire_finish: Option<Real>,
    /// `solver.fire_coarse_gain` when the case sets it.
    pub coarse_gain: Option<Real>,
}

/// The relaxer a run uses and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Choice {
    /// What the case asked for.
    pub requested: MethodRequest,
    /// The relaxer used.
    pub method: Method,
    /// Why, in a sentence a user can check (docs/validation.md).
    pub reason: String,
    /// The energy ratio at which damped dynamics hands over to FIRE
    /// (0: off), resolved from the case or its default.
    pub fire_finish: Real,
    /// The gain of FIRE's coarse lateral preconditioner (0: off), resolved
    /// from the case or its default.
    pub coarse_gain: Real,
    /// Set where the case's explicit method is known to stop the tow in a
    /// state the thesis's damped protocol does not reach.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub warning: Option<String>,
}

/// Why FIRE must not relax a model, if it must not: cohesion glues the
/// tow where FIRE first lets the glue hold, bar friction stops FIRE on its
/// uphill limit (docs/validation.md, cohesion and bar-friction sections).
fn fire_misleads(f: &Features) -> Option<String> {
    if f.cohesion > 0.0 {
        Some(format!(
            "model.cohesion = {}: FIRE glues a cohesive tow far narrower than damped \
             dynamics (the sized final model at h = 10 mm: 0.955 against 1.647 mm)",
            f.cohesion
        ))
    } else if f.wall_friction > 0.0 {
        Some(format!(
            "model.wall_friction = {}: FIRE stops on its uphill limit with the \
             thesis's bar friction, barely spread",
            f.wall_friction
        ))
    } else if f.friction > 0.0 || f.rolling_friction > 0.0 {
        Some(format!(
            "Cundall–Strack friction (μ up to {}, μ_r = {}) makes the state depend on the \
             path, and damped dynamics follows a physical one: FIRE stopped the static \
             final model at μ = 0.2 about 14 % narrower (docs/validation.md, friction)",
            f.friction, f.rolling_friction
        ))
    } else {
        None
    }
}

/// The relaxer for a model (docs/model.md §6): damped dynamics where
/// FIRE misleads (cohesion, friction), else FIRE, the cheaper one by
/// 10–30 times (docs/validation.md).
pub fn choose(requested: MethodRequest, f: &Features) -> Choice {
    let misleads = fire_misleads(f);
    // Any friction: FIRE's preconditioner moves the disks without their
    // turns, and FIRE's finish of damped dynamics is not known to keep
    // its state under friction.
    let friction = f.wall_friction.max(f.friction).max(f.rolling_friction);
    let fire_finish = f
        .fire_finish
        .unwrap_or_else(|| crate::solver::damped::fire_finish_by_default(f.particles, friction));
    let coarse_gain = f.coarse_gain.unwrap_or_else(|| {
        crate::models::tow2d::coarse::gain_by_default(
            f.particles,
            f.polydisperse,
            f.cohesion,
            friction,
        )
    });
    let finish = if fire_finish > 0.0 {
        format!(
            ", finished by FIRE below an energy ratio of {fire_finish:e} (solver.fire_finish{})",
            match f.fire_finish {
                Some(_) => String::new(),
                None => format!(
                    ", the default from {} particles",
                    crate::solver::damped::FIRE_FINISH_AUTO_PARTICLES
                ),
            }
        )
    } else {
        String::new()
    };
    let coarse = if coarse_gain > 0.0 {
        format!(" (with its coarse lateral preconditioner, gain {coarse_gain})")
    } else {
        String::new()
    };
    let (method, reason, warning) = match requested {
        MethodRequest::Auto => match misleads {
            Some(why) => (
                Method::Damped,
                format!("auto: damped dynamics{finish}, since {why}"),
                None,
            ),
            None => (
                Method::Fire,
                format!(
                    "auto: FIRE{coarse}, since without cohesion or friction it reaches a \
                     static equilibrium 10–30 times faster than damped dynamics; damped \
                     dynamics stops in other, wider metastable states (docs/validation.md, \
                     protocols)"
                ),
                None,
            ),
        },
        MethodRequest::Damped => (
            Method::Damped,
            format!("solver.method = \"damped\"{finish}"),
            None,
        ),
        MethodRequest::Fire => (
            Method::Fire,
            format!("solver.method = \"fire\"{coarse}"),
            misleads.map(|why| {
                format!(
                    "solver.method = \"fire\" with {why}; \"auto\" (the default) uses damped dynamics here"
                )
            }),
        ),
    };
    Choice {
        requested,
        method,
        reason,
        fire_finish,
        coarse_gain,
        warning,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn features(cohesion: Real, wall_friction: Real) -> Features {
        Features {
            cohesion,
            wall_friction,
            friction: 0.0,
            rolling_friction: 0.0,
            polydisperse: false,
            particles: 500,
            fire_finish: None,
            coarse_gain: None,
        }
    }

    #[test]
    fn auto_picks_damped_dynamics_where_fire_misleads_and_fire_elsewhere() {
        let auto = |c, w| choose(MethodRequest::Auto, &features(c, w));
        assert_eq!(auto(0.0, 0.0).method, Method::Fire);
        assert_eq!(auto(4.0, 0.0).method, Method::Damped);
        assert_eq!(auto(0.0, 0.1).method, Method::Damped);
        assert_eq!(auto(1.0, 0.1).method, Method::Damped);
        assert!(auto(4.0, 0.0).reason.contains("model.cohesion = 4"));
        assert!(auto(0.0, 0.1).reason.contains("model.wall_friction = 0.1"));
        for (c, w) in [(0.0, 0.0), (4.0, 0.0), (0.0, 0.1)] {
            assert_eq!(auto(c, w).warning, None);
        }
        // Cundall–Strack friction or rolling resistance: damped dynamics,
        // without a FIRE finish or the preconditioner.
        for (mu, mu_r) in [(0.2, 0.0), (0.0, 0.05)] {
            let f = Features {
                friction: mu,
                rolling_friction: mu_r,
                particles: 3000,
                ..features(0.0, 0.0)
            };
            let c = choose(MethodRequest::Auto, &f);
            assert_eq!(c.method, Method::Damped);
            assert!(c.reason.contains("Cundall–Strack"), "{}", c.reason);
            assert_eq!((c.fire_finish, c.coarse_gain), (0.0, 0.0));
        }
    }

    #[test]
    fn an_explicit_method_is_kept_and_fire_is_warned_about_where_it_misleads() {
        let with = |m, c, w| choose(m, &features(c, w));
        assert_eq!(
            with(MethodRequest::Fire, 4.0, 0.0).method,
            Method::Fire,
            "an explicit choice is the user's"
        );
        let warning = with(MethodRequest::Fire, 4.0, 0.0).warning.unwrap();
        assert!(warning.contains("model.cohesion = 4"), "{warning}");
        assert!(with(MethodRequest::Fire, 0.0, 0.2).warning.is_some());
        assert_eq!(with(MethodRequest::Fire, 0.0, 0.0).warning, None);
        assert_eq!(with(MethodRequest::Damped, 0.0, 0.0).method, Method::Damped);
        assert_eq!(with(MethodRequest::Damped, 4.0, 0.1).warning, None);
    }

    #[test]
    fn the_reason_names_the_fire_finish_from_its_particle_count_or_the_case() {
        let finished = |f: Features| {
            let c = choose(MethodRequest::Auto, &f);
            assert_eq!(c.reason.contains("finished by FIRE"), c.fire_finish > 0.0);
            c.fire_finish
        };
        let big = Features {
            particles: 3000,
            ..features(4.0, 0.0)
        };
        assert_eq!(finished(big), 1e-3);
        assert_eq!(finished(features(4.0, 0.0)), 0.0);
        let rubbed = Features {
            particles: 3000,
            ..features(0.0, 0.1)
        };
        assert_eq!(finished(rubbed), 0.0);
        // An explicit solver.fire_finish wins both ways, and the reason says so.
        assert_eq!(
            finished(Features {
                fire_finish: Some(0.0),
                ..big
            }),
            0.0
        );
        let asked = Features {
            fire_finish: Some(1e-2),
            ..features(4.0, 0.0)
        };
        assert_eq!(finished(asked), 1e-2);
        let reason = choose(MethodRequest::Damped, &asked).reason;
        assert!(
            reason.contains("1e-2") && !reason.contains("default"),
            "{reason}"
        );
    }

    #[test]
    fn the_reason_names_the_coarse_preconditioner_only_where_fire_uses_it() {
        let fire = |f: Features| choose(MethodRequest::Auto, &f);
        let big = Features {
            particles: 3000,
            ..features(0.0, 0.0)
        };
        let on = fire(big);
        assert!(
            on.coarse_gain > 0.0 && on.reason.contains("coarse"),
            "{}",
            on.reason
        );
        let off = fire(Features {
            coarse_gain: Some(0.0),
            ..big
        });
        assert!(
            off.coarse_gain == 0.0 && !off.reason.contains("coarse"),
            "{}",
            off.reason
        );
    }
}
