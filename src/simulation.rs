//! The protocol (docs/model.md §6, thesis §4.2.5): a circular hexagonal bundle
//! resting on the bar is settled at a small height with large virtual
//! damping, then the heights are run in order, each from the previous
//! equilibrium. Physics only: no files, no printing.

use std::time::Instant;

use rand::SeedableRng;

use crate::force::contact::LinearSpringDashpot;
use crate::force::history::PairHistory;
use crate::force::law::{Adhesion, CundallStrack, Rolling, Tangential};
use crate::force::tension::{ClampModel, ClampPlacement, StrainTension, TensionModel};
use crate::force::{Cohesion, ContactLaw, ForceField, WallFriction};
use crate::geometry::{BarGeometry, GeometryError};
use crate::math::{G, Real};
use crate::models::tow2d::TowModel;
use crate::neighbor::VerletList;
use crate::numerics::{Numerics, NumericsInput, expected_contact_force};
use crate::observables::{self, Balance, TensionStats};
use crate::particles::Particles;
use crate::solver::{DampedDynamics, Divergence, Fire, Guard, HistoryPoint, RelaxContext, Relaxer};
use crate::tow::{RadiusMoments, SizeDistribution, TowMaterial, hex_bundle};
use crate::wilson;

pub use crate::solver::{ENERGY_CHECKS, ENERGY_LIMIT};

/// Positions and radii `(x, y, radius)` of a given configuration, m.
pub type InitialState = (Vec<Real>, Vec<Real>, Vec<Real>);

/// Which relaxer a run uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Damped dynamics (docs/model.md §6.1).
    Damped,
    /// FIRE 2.0 (docs/model.md §6.2).
    Fire,
}

/// How the tension is shared (the model behind [`TensionModel`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TensionKind {
    /// T_i = T/N.
    Constant,
    /// Strain-dependent (§4.3.1).
    Strain,
}

/// Solver settings in SI / dimensionless form.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverSpec {
    /// The relaxer and why it was picked.
    pub choice: crate::solver::Choice,
    /// Stiffness, damping and time step inputs (docs/model.md §5).
    pub numerics: NumericsInput,
    /// Virtual damping b as a fraction of the critical damping of the lateral tension mode.
    pub virtual_damping: Real,
    /// Height of the initial settling stage, m.
    pub settle_height: Real,
    /// Virtual damping ratio during settling.
    pub settle_virtual_damping: Real,
    /// Damped dynamics stops when the mean kinetic/potential energy ratio over
    /// `energy_window` steps falls below this.
    pub energy_tolerance: Real,
    /// Steps the damped energy ratio is averaged over.
    pub energy_window: u64,
    /// FIRE stops when the residual force falls below this fraction of the mean
    /// external load per particle.
    pub force_tolerance: Real,
    /// FIRE's Δt_max as a multiple of the MD time step.
    pub fire_max_time_step: Real,
    /// FIRE's first stage runs with contacts this many times softer (1: one
    /// stage; capped by [`crate::numerics::SOFT_OVERLAP_LIMIT`]).
    pub fire_soft_start: Real,
    /// FIRE's matched soft stage after the soft one (see
    /// [`crate::solver::Fire::matched_stage`]); None: chosen by
    /// [`crate::solver::fire::matched_stage_by_default`].
    pub fire_matched_stage: Option<bool>,
    /// Gain of FIRE's coarse lateral preconditioner
    /// ([`crate::models::tow2d::coarse`]; 0: off); None: chosen by
    /// [`crate::models::tow2d::coarse::gain_by_default`].
    pub fire_coarse_gain: Option<Real>,
    /// Damped dynamics hands over to FIRE below this energy ratio
    /// ([`Relaxer::DampedThenFire`]); 0: off; None: chosen by
    /// [`crate::solver::damped::fire_finish_by_default`].
    pub fire_finish: Option<Real>,
    /// Iteration limit of one stage.
    pub max_steps: u64,
    /// Verlet skin as a fraction of the mean radius.
    pub skin: Real,
    /// Multiplies every mass (must change nothing; for tests).
    pub mass_scale: Real,
    /// Record a history point every this many iterations (0: none).
    pub history_every: u64,
    /// Run the divergence checks every this many iterations (256; smaller
    /// for tests that watch the energy budget closely).
    pub guard_every: u64,
}

/// A complete run description in SI units (built from a case file by `case`).
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationSpec {
    /// Filament material and tow cross-section.
    pub material: TowMaterial,
    /// z_c, m.
    pub clamp_distance: Real,
    /// R, m.
    pub bar_radius: Real,
    /// Heights h in run order, m.
    pub heights: Vec<Real>,
    /// Dead weight per side, kg.
    pub weight: Real,
    /// Number of particles N.
    pub particles: usize,
    /// Seed of the random numbers (docs/model.md §3.4).
    pub seed: u64,
    /// Random displacement of the initial bundle's disks as a fraction of
    /// the largest radius (docs/model.md §3.3); 0: the exact hexagonal bundle.
    pub bundle_jitter: Real,
    /// Tension cycles after the relaxation at every height (docs/model.md §6.8).
    pub cycles: Cycles,
    /// How the tension is shared.
    pub tension: TensionKind,
    /// L_e of the strain model, m.
    pub extra_length: Real,
    /// Where the filament ends are clamped (docs/model.md §4.8).
    pub clamp: ClampModel,
    /// Particle size distribution (docs/model.md §3.2).
    pub distribution: SizeDistribution,
    /// Cohesion factor s (§4.3.5).
    pub cohesion: Real,
    /// Bar friction coefficient μ (§4.3.6); 0 for none.
    pub wall_friction: Real,
    /// Cundall–Strack friction and rolling resistance (docs/friction.md).
    pub friction: FrictionSpec,
    /// Solver settings.
    pub solver: SolverSpec,
}

/// Cundall–Strack friction, rolling resistance and the sliding bar
/// (docs/friction.md), in SI units.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrictionSpec {
    /// μ between filaments (0: none).
    pub filaments: Real,
    /// μ between filaments and the bar (0: none).
    pub bar: Real,
    /// μ_r of every contact (0: none).
    pub rolling: Real,
    /// k_t/k_n of the tangential and rolling springs.
    pub stiffness_ratio: Real,
    /// γ_t/γ_n of their dashpots.
    pub damping_ratio: Real,
    /// The bar's speed along z under the tow after settling, m/s (0:
    /// static).
    pub slide_speed: Real,
}

impl FrictionSpec {
    /// Whether any contact has friction or rolling resistance (the disks
    /// turn).
    pub fn turns(&self) -> bool {
        self.filaments > 0.0 || self.bar > 0.0 || self.rolling > 0.0
    }

    /// The tangential and rolling slots of a law with normal spring k and
    /// dashpot γ and friction coefficient `mu`.
    fn slots(&self, law: &LinearSpringDashpot, mu: Real) -> (Tangential, Rolling) {
        let capped = |mu: Real| {
            CundallStrack::from_normal(
                law.stiffness,
                law.damping,
                self.stiffness_ratio,
                self.damping_ratio,
                mu,
            )
        };
        (
            if mu > 0.0 {
                Tangential::CundallStrack(capped(mu))
            } else {
                Tangential::None
            },
            if self.rolling > 0.0 {
                Rolling::Resistance(capped(self.rolling))
            } else {
                Rolling::None
            },
        )
    }
}

/// Why a simulation could not run or finish.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// The bar geometry cannot be built.
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// A stage diverged (docs/model.md §6.7).
    #[error("{stage}: {source}")]
    Diverged {
        /// Label of the stage.
        stage: String,
        /// What the divergence guard saw.
        #[source]
        source: Divergence,
    },
    /// [`Simulation::stop`] was set during this stage (Ctrl-C).
    #[error("{stage}: interrupted at iteration {iteration}")]
    Interrupted {
        /// Label of the stage.
        stage: String,
        /// Iteration at which the stop was seen.
        iteration: u64,
    },
    /// A stage of the protocol cannot run ([`Protocol::check`]).
    #[error("protocol: {0}")]
    Protocol(String),
}

/// The experiment's tension cycles at every height (thesis §3.2): one
/// side's weight raised by `amplitude` (a fraction of the case's weight)
/// and the tow relaxed, then the other side's, then both back to the
/// case's weight and relaxed again; `count` times.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cycles {
    /// Cycles per height (0: none).
    pub count: u32,
    /// The extra weight on the pulled side, a fraction of the case's weight.
    pub amplitude: Real,
    /// The left side is pulled first.
    pub left_first: bool,
}

/// A stage of a height's protocol and where it left the tow.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageSpread {
    /// The stage's label.
    pub label: String,
    /// The spread it ended with, mm.
    pub spread_mm: Real,
    /// Its relaxer's iterations.
    pub iterations: u64,
    /// Whether its relaxer met its tolerance.
    pub converged: bool,
}

/// Move every disk of the bundle `positions` by a random vector of length
/// up to `jitter` times the largest radius, the bundle first widened
/// about its centre by `1 + jitter` so that no two disks that did not
/// overlap come to overlap; then set back on the bar (docs/model.md §3.3).
fn jitter_bundle(
    positions: &mut [crate::math::Vec2],
    radii: &[Real],
    jitter: Real,
    rng: &mut impl rand::Rng,
) {
    use rand::RngExt;
    let n = positions.len() as Real;
    let a_max = radii.iter().cloned().fold(0.0, Real::max);
    let cx = positions.iter().map(|p| p.x).sum::<Real>() / n;
    let cy = positions.iter().map(|p| p.y).sum::<Real>() / n;
    let bottom = |ps: &[crate::math::Vec2]| {
        ps.iter()
            .zip(radii)
            .map(|(p, a)| p.y - a)
            .fold(Real::INFINITY, Real::min)
    };
    let rest = bottom(positions);
    for p in positions.iter_mut() {
        let (r, angle) = (
            jitter * a_max * rng.random_range(0.0..1.0f64).sqrt(),
            rng.random_range(0.0..std::f64::consts::TAU),
        );
        p.x = cx + (p.x - cx) * (1.0 + jitter) + r * angle.cos();
        p.y = cy + (p.y - cy) * (1.0 + jitter) + r * angle.sin();
    }
    let lift = rest - bottom(positions);
    for p in positions.iter_mut() {
        p.y += lift;
    }
}

/// One stage of a protocol (docs/model.md §6.8): relax the tow from the
/// state the previous stage left, at one height under one load, with one
/// damping and stopping rule.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stage {
    /// How messages and progress displays name the stage.
    pub label: String,
    /// Height h, m.
    pub height: Real,
    /// Virtual damping as a fraction of the critical damping of the
    /// lateral tension mode (damped dynamics; FIRE relaxes without it).
    pub damping: Real,
    /// The dead weight on the left and on the right as multiples of the
    /// case's weight (docs/model.md §6.8): their mean sets the tension T,
    /// their ratio how hard each side pulls ([`ClampPlacement::sides`]).
    pub weights: [Real; 2],
    /// The relaxer's stopping tolerance for this stage (energy ratio or
    /// residual); None: the relaxer's own.
    pub tolerance: Option<Real>,
    /// A height of the results (false: a preparation, e.g. settling).
    pub reported: bool,
    /// The bar's speed along the tow's axis under the tow, m/s (the
    /// sliding protocol, docs/friction.md; 0: static).
    #[serde(default)]
    pub slide_speed: Real,
}

impl Stage {
    /// Why the stage cannot run, if it cannot: a weight that is not
    /// positive and finite.
    pub fn check(&self) -> Result<(), String> {
        match self.weights.iter().find(|w| !(w.is_finite() && **w > 0.0)) {
            Some(w) => Err(format!(
                "{}: weight {w} (a multiple of the case's weight): must be positive and finite",
                self.label
            )),
            None if !(self.slide_speed.is_finite() && self.slide_speed >= 0.0) => Err(format!(
                "{}: slide speed {} m/s: must be finite and not negative",
                self.label, self.slide_speed
            )),
            None => Ok(()),
        }
    }
}

/// A protocol: the stages of a run, in order (docs/model.md §6.8).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Protocol {
    /// The stages, in run order.
    pub stages: Vec<Stage>,
}

impl Protocol {
    /// The thesis's protocol (§4.2.5): settle at a small height with large
    /// virtual damping, then every height of `spec` in order.
    pub fn settle_then_heights(spec: &SimulationSpec) -> Self {
        let s = &spec.solver;
        let settle = Stage {
            label: "settling".into(),
            height: s.settle_height,
            damping: s.settle_virtual_damping,
            weights: [1.0; 2],
            tolerance: None,
            reported: false,
            slide_speed: 0.0,
        };
        let mut stages = vec![settle];
        let c = spec.cycles;
        for &h in &spec.heights {
            let at = |label: String, weights: [Real; 2], reported: bool| Stage {
                label,
                height: h,
                damping: s.virtual_damping,
                weights,
                tolerance: None,
                reported,
                slide_speed: spec.friction.slide_speed,
            };
            let name = format!("height {} mm", h * 1e3);
            stages.push(at(name.clone(), [1.0; 2], c.count == 0));
            let pulled = 1.0 + c.amplitude;
            let (first, second) = if c.left_first {
                (("left", [pulled, 1.0]), ("right", [1.0, pulled]))
            } else {
                (("right", [1.0, pulled]), ("left", [pulled, 1.0]))
            };
            for k in 1..=c.count {
                for (side, w) in [first, second] {
                    stages.push(at(format!("{name}, cycle {k}: {side} pulled"), w, false));
                }
                stages.push(at(
                    format!("{name}, cycle {k}: released"),
                    [1.0; 2],
                    k == c.count,
                ));
            }
        }
        Self { stages }
    }

    /// Why a stage cannot run, if one cannot ([`Stage::check`]).
    pub fn check(&self) -> Result<(), String> {
        self.stages.iter().try_for_each(Stage::check)
    }

    /// The stages that make the `k`-th reported one (its height): every
    /// stage after the previous reported stage (or after settling) up to
    /// and with it.
    pub fn height_stages(&self, k: usize) -> &[Stage] {
        let reported: Vec<usize> = (0..self.stages.len())
            .filter(|&i| self.stages[i].reported)
            .collect();
        let end = reported[k];
        let start = if k == 0 {
            self.stages
                .iter()
                .position(|s| !s.reported)
                .map_or(0, |settle| settle + 1)
        } else {
            reported[k - 1] + 1
        };
        &self.stages[start..=end]
    }

    /// The reported stages (the heights of the results), in order.
    pub fn reported(&self) -> impl Iterator<Item = &Stage> {
        self.stages.iter().filter(|s| s.reported)
    }
}

/// The state a run continues from after a finished stage: the particle
/// arrays in their current (cell-sorted) order, the neighbour list built
/// for them and the cohesion reference F_a. Restoring it into a fresh
/// [`Simulation`] of the same spec continues bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct SimState {
    /// Particle arrays, in their current order.
    pub particles: Particles,
    /// Row offsets of the neighbour list: the neighbours of i are
    /// `list_nbr[list_start[i]..list_start[i + 1]]`.
    pub list_start: Vec<u32>,
    /// Neighbour indices of the pairs.
    pub list_nbr: Vec<u32>,
    /// x positions at the last list rebuild, m.
    pub list_x_ref: Vec<Real>,
    /// y positions at the last list rebuild, m.
    pub list_y_ref: Vec<Real>,
    /// Neighbour-list rebuilds so far.
    pub list_rebuilds: u64,
    /// F_a of the cohesion model (docs/model.md §4.9), N.
    pub cohesion_reference: Real,
    /// What the contacts remember (the frictional stretches by pair ids,
    /// docs/friction.md).
    pub history: PairHistory,
}

/// Everything reported for one height (docs/model.md §7).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeightResult {
    /// Height h, mm.
    pub h_mm: Real,
    /// Wrap angle β, degrees (docs/model.md §2.2).
    pub beta_deg: Real,
    /// Free length of the tow, mm.
    pub free_length_mm: Real,
    /// Contact length h_p on the bar, mm (docs/model.md §2.3).
    pub contact_length_mm: Real,
    /// Spread w = max(x+a) − min(x−a), mm (docs/model.md §7.1).
    pub spread_mm: Real,
    /// Narrowest lateral window holding 95 % of the disks, mm.
    pub spread95_mm: Real,
    /// Narrowest lateral window holding 99 % of the disks, mm.
    pub spread99_mm: Real,
    /// Thickness t = max(y+a), mm.
    pub thickness_mm: Real,
    /// Equivalent number of hexagonal layers, 1 + (t − 2ā)/(√3 ā).
    pub layers: Real,
    /// Particle–particle contacts.
    pub contacts: usize,
    /// Particles touching the bar.
    pub bar_contacts: usize,
    /// Relaxer iterations of the stage.
    pub iterations: u64,
    /// Whether the relaxer met its tolerance within the step limit.
    pub converged: bool,
    /// Energy ratio (damped) or residual (FIRE) when the relaxer stopped.
    pub stop_measure: Real,
    /// Largest
    /// F_i
    /// over the mean external load per particle.
    pub max_residual: Real,
    /// Largest overlap δ/ā_ij (pairs) or δ/a_i (bar).
    pub max_overlap: Real,
    /// Wall time of the stage, s.
    pub seconds: Real,
    /// Wilson's spread (12 A h)^(1/3), mm (docs/model.md §7.5).
    pub wilson_mm: Real,
    /// Particle tension statistics (docs/model.md §7.2).
    pub tension: TensionStats,
    /// Largest filament tension over its strength σ_T · (filament area).
    pub max_tension_over_strength: Real,
    /// Force balance of the final state (docs/model.md §7.3).
    pub balance: Balance,
    /// Virtual damping used, kg/s.
    pub virtual_damping: Real,
    /// F_a of the cohesion model at the end (0 without cohesion), N.
    pub cohesion_reference_n: Real,
    /// Largest share of the vibrational energy that the total energy rose
    /// above its lowest value, seen at the divergence checks
    /// ([`crate::solver::EnergyWatch`]): ≪ 1 in a sound run; above
    /// [`ENERGY_LIMIT`] for [`ENERGY_CHECKS`] checks in a row the run stops.
    #[serde(default)]
    pub energy_peak: Real,
    /// Relaxer history, one point every `history_every` iterations (not serialised).
    #[serde(skip)]
    pub history: Vec<HistoryPoint>,
    /// With tension cycles: every stage of the height in order, the
    /// relaxation before the cycles first (the last is this result).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageSpread>,
    /// Continuum-field statistics (docs/model.md §7), when computed (see [`crate::fields`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fields: Option<crate::fields::FieldSummary>,
    /// The 3D chain model's own numbers at this height (docs/chains.md
    /// §8), when the case runs it (`model.kind = "chains"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chains: Option<crate::models::chains::observe::ChainSummary>,
}

/// One particle of an equilibrium, in filament order (for `particles.csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleRecord {
    /// Centre x, m.
    pub x: Real,
    /// Centre y, m.
    pub y: Real,
    /// Radius a, m.
    pub radius: Real,
    /// Net static force x, N.
    pub fx: Real,
    /// Net static force y, N.
    pub fy: Real,
    /// Tension T_i, N.
    pub tension: Real,
    /// Contacts of the particle (pairs and bar).
    pub contacts: u32,
}

/// A running simulation: state plus the numerics derived once per case.
pub struct Simulation {
    /// The run description.
    pub spec: SimulationSpec,
    /// Numerics derived from the spec (docs/model.md §5).
    pub numerics: Numerics,
    /// The particle state.
    pub particles: Particles,
    /// The neighbour list.
    pub list: VerletList,
    relaxer: Relaxer,
    /// F_a of the cohesion model, carried from height to height (zero at start).
    cohesion_reference: Real,
    /// Moments of the radii actually drawn (§3; thesis table 4.2).
    pub radii_moments: RadiusMoments,
    /// The result of the settling stage, once run.
    pub settled: Option<HeightResult>,
    /// Passed to the relaxer of every following stage (progress display).
    pub progress: Option<crate::solver::ProgressHook>,
    /// Set to true to stop the running stage at its next check (Ctrl-C):
    /// it then fails with [`SimulationError::Interrupted`].
    pub stop: Option<crate::solver::StopFlag>,
    /// The stages of the run ([`Protocol::settle_then_heights`] unless
    /// replaced before the first stage runs).
    pub protocol: Protocol,
    /// The weights (left, right) of the last stage run (the loads of
    /// [`Simulation::field`]).
    weights: [Real; 2],
    /// What the contacts remember, carried from stage to stage.
    history: PairHistory,
}

impl Simulation {
    /// Draw the radii, build the initial bundle, fix the numerics.
    pub fn new(spec: SimulationSpec) -> Result<Self, SimulationError> {
        Self::with_state(spec, None)
    }

    /// As [`Simulation::new`], but starting from given positions and radii
    /// `(x, y, radius)` in metres (their count overrides `spec.particles`).
    pub fn with_state(
        mut spec: SimulationSpec,
        initial: Option<InitialState>,
    ) -> Result<Self, SimulationError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
        let (positions, radii) = match initial {
            Some((x, y, r)) => {
                spec.particles = r.len();
                (
                    x.into_iter()
                        .zip(y)
                        .map(|(x, y)| crate::math::Vec2::new(x, y))
                        .collect::<Vec<_>>(),
                    r,
                )
            }
            None => {
                let n = spec.particles;
                let radius = spec.material.particle_radius(n);
                let radii = spec.distribution.draw(n, radius, &mut rng);
                let mut bundle = hex_bundle(&radii);
                if spec.bundle_jitter > 0.0 {
                    jitter_bundle(&mut bundle, &radii, spec.bundle_jitter, &mut rng);
                }
                (bundle, radii)
            }
        };
        let masses: Vec<Real> = radii
            .iter()
            .map(|a| spec.material.density * std::f64::consts::PI * a * a * spec.solver.mass_scale)
            .collect();
        let mut particles = Particles::new(
            positions.iter().map(|p| p.x).collect(),
            positions.iter().map(|p| p.y).collect(),
            radii,
            masses,
        );
        spec.clamp.assign(&mut particles, &positions, &mut rng);
        let total_tension = spec.weight * G;
        // T/N until the first force evaluation sets the model's own tensions.
        particles
            .tension
            .fill(total_tension / spec.particles as Real);
        let radii_moments = RadiusMoments::of(&particles.radius);

        // Stiffness from the largest expected contact force over all heights.
        let mean_radius = observables::mean_radius(&particles);
        let tow_area = particles
            .radius
            .iter()
            .map(|a| std::f64::consts::PI * a * a)
            .sum::<Real>()
            / 0.9069;
        let mut load: Real = 0.0;
        for &h in spec
            .heights
            .iter()
            .chain(std::iter::once(&spec.solver.settle_height))
        {
            let g = BarGeometry::new(spec.clamp_distance, spec.bar_radius, h)?;
            let normal_load = 2.0 * total_tension * h / g.free_length;
            let width = wilson::spread_width(tow_area, h);
            load = load.max(expected_contact_force(normal_load, width, mean_radius));
        }
        let numerics = Numerics::new(&spec.solver.numerics, mean_radius, &particles.mass, load);
        // The relaxer's choice again, now that the particles are known (an
        // initial state sets their count and radii).
        spec.solver.choice = crate::solver::choice::choose(
            spec.solver.choice.requested,
            &crate::solver::Features {
                cohesion: spec.cohesion,
                wall_friction: spec.wall_friction,
                friction: spec.friction.filaments.max(spec.friction.bar),
                rolling_friction: spec.friction.rolling,
                // Polydisperse: any two radii differ.
                polydisperse: particles.radius.iter().any(|&a| a != particles.radius[0]),
                particles: spec.particles,
                fire_finish: spec.solver.fire_finish,
                coarse_gain: spec.solver.fire_coarse_gain,
            },
        );
        let s = &spec.solver;
        let fire_finish = s.choice.fire_finish;
        // Damped dynamics stops at its energy rule, or hands over to FIRE
        // at the looser `fire_finish`.
        let damped = |energy_tolerance| DampedDynamics {
            time_step: numerics.time_step,
            energy_tolerance,
            window: s.energy_window,
            max_steps: s.max_steps,
        };
        let relaxer = match s.choice.method {
            Method::Damped if fire_finish > 0.0 => Relaxer::DampedThenFire {
                damped: damped(fire_finish),
                // From a near-equilibrium: one stage at the real stiffness.
                fire: Fire::with_defaults(
                    numerics.time_step,
                    s.fire_max_time_step,
                    s.force_tolerance,
                    s.max_steps,
                    1.0,
                ),
            },
            Method::Damped => Relaxer::Damped(damped(s.energy_tolerance)),
            Method::Fire => Relaxer::Fire(Fire {
                matched_stage: s.fire_matched_stage.unwrap_or_else(|| {
                    crate::solver::fire::matched_stage_by_default(
                        spec.tension == TensionKind::Strain,
                        spec.particles,
                    )
                }),
                coarse_gain: s.choice.coarse_gain,
                ..Fire::with_defaults(
                    numerics.time_step,
                    s.fire_max_time_step,
                    s.force_tolerance,
                    s.max_steps,
                    crate::solver::fire::soft_start_with(
                        numerics.soft_start(s.fire_soft_start),
                        spec.cohesion,
                    ),
                )
            }),
        };
        let list = VerletList::new(s.skin * mean_radius);
        let protocol = Protocol::settle_then_heights(&spec);
        Ok(Self {
            protocol,
            weights: [1.0; 2],
            history: PairHistory::default(),
            spec,
            numerics,
            particles,
            list,
            relaxer,
            settled: None,
            cohesion_reference: 0.0,
            radii_moments,
            progress: None,
            stop: None,
        })
    }

    /// The relaxer the stages run.
    pub fn relaxer(&self) -> &Relaxer {
        &self.relaxer
    }

    /// Total tension T (one side; the mean of the two sides) of the
    /// current stage's weights, N.
    pub fn total_tension(&self) -> Real {
        self.spec.weight * self.mean_weight() * G
    }

    /// The mean of the current stage's two weights (multiples of the case's).
    fn mean_weight(&self) -> Real {
        let [l, r] = self.weights;
        if l == r { l } else { 0.5 * (l + r) }
    }

    /// The force field at height `h` with virtual damping ratio `damping`
    /// under the current stage's weight.
    pub fn field(&self, h: Real, damping: Real) -> Result<ForceField, SimulationError> {
        let spec = &self.spec;
        let g = BarGeometry::new(spec.clamp_distance, spec.bar_radius, h)?;
        Ok(self.field_over(&g, damping))
    }

    /// The force field over the bar of geometry `g` (a line of bars'
    /// main bar as the thesis's rig) with virtual damping ratio `damping`.
    pub fn field_over(&self, g: &BarGeometry, damping: Real) -> ForceField {
        let (spec, h) = (&self.spec, g.height);
        let total = self.total_tension();
        let tension = match spec.tension {
            TensionKind::Constant => TensionModel::Constant { total },
            TensionKind::Strain => TensionModel::Strain(StrainTension {
                total,
                modulus: spec.material.modulus,
                extra_length: spec.extra_length,
                beta: g.beta,
                bar_radius: g.bar_radius,
                reference_length: 2.0 * (g.free_length + g.beta * g.bar_radius),
            }),
        };
        let mean_tension = total / self.particles.len() as Real;
        let mut contact = ContactLaw::spring_dashpot(self.numerics.contact);
        if spec.cohesion != 0.0 {
            contact.adhesion = Adhesion::Constant(Cohesion {
                factor: spec.cohesion,
                reference_force: self.cohesion_reference,
            });
        }
        let mut wall = ContactLaw::spring_dashpot(self.numerics.wall);
        let fr = &spec.friction;
        if fr.turns() {
            (contact.tangential, contact.rolling) = fr.slots(&self.numerics.contact, fr.filaments);
            (wall.tangential, wall.rolling) = fr.slots(&self.numerics.wall, fr.bar);
        }
        if spec.wall_friction > 0.0 {
            wall.tangential = Tangential::ThesisClip(WallFriction {
                coefficient: spec.wall_friction,
                time_step: self.numerics.time_step,
            });
        }
        let mut field = ForceField::new(
            contact,
            wall,
            tension,
            ClampPlacement {
                sides: self.weights.map(|w| w / self.mean_weight()),
                ..ClampPlacement::new(-h, g.z)
            },
            self.numerics
                .virtual_damping(damping, mean_tension, g.free_length),
        );
        field.symmetric_clamps = crate::force::tension::clamps_symmetric(&self.particles);
        field.time_step = self.numerics.time_step;
        // What the contacts remember now (the frictional stretches), for
        // the forces the outputs show.
        field.history = self.history.clone();
        field
    }

    /// What a relaxation of this run sees: the residual's reference load
    /// `reference_load` (N), the divergence guard over the clamp distance,
    /// the history spacing, the progress hook and the stop flag (the chain
    /// model's stages share it).
    pub(crate) fn relax_context(&self, reference_load: Real) -> RelaxContext {
        RelaxContext {
            reference_load,
            guard: Guard::standard(
                self.spec.clamp_distance,
                self.spec.solver.guard_every.max(1),
            ),
            history_every: self.spec.solver.history_every,
            progress: self.progress.clone(),
            stop: self.stop.clone(),
        }
    }

    /// Run one stage from the current state and measure its result.
    pub fn run_stage(&mut self, stage: &Stage) -> Result<HeightResult, SimulationError> {
        let (h, damping, slide_speed) = (stage.height, stage.damping, stage.slide_speed);
        stage.check().map_err(SimulationError::Protocol)?;
        self.weights = stage.weights;
        let relaxer = match stage.tolerance {
            Some(t) => self.relaxer.with_tolerance(t),
            None => self.relaxer.clone(),
        };
        let stage = stage.label.as_str();
        let started = Instant::now();
        let geometry = BarGeometry::new(self.spec.clamp_distance, self.spec.bar_radius, h)?;
        let mut field = self.field(h, damping)?;
        field.slide_speed = slide_speed;

        self.list.update(&mut self.particles);
        field.update_tension(&mut self.particles);
        let (before, _) = observables::balance(&field, &self.particles, &self.list);
        let ctx = self.relax_context(before.mean_load_n);
        let mut tow = TowModel::new(&mut field, &mut self.particles, &mut self.list);
        let outcome = if tow.field.turns() {
            relaxer.relax::<_, 3>(&mut tow, &ctx)
        } else {
            relaxer.relax::<_, 2>(&mut tow, &ctx)
        };
        let outcome = outcome.map_err(|source| SimulationError::Diverged {
            stage: stage.to_string(),
            source,
        })?;
        if outcome.interrupted {
            return Err(SimulationError::Interrupted {
                stage: stage.to_string(),
                iteration: outcome.iterations,
            });
        }
        self.cohesion_reference = field.contact.cohesion().map_or(0.0, |c| c.reference_force);
        let result = self.measure(&field, &geometry, outcome, started);
        // What the contacts remember now, for the next stage (the field
        // took a copy in `Simulation::field`).
        self.history = std::mem::take(&mut field.history);
        Ok(result)
    }

    /// The result of the current state at `geometry`'s height, under
    /// `field`, after a relaxation that ended with `outcome` and began at
    /// `started` (also used for a state the chain model puts in: its
    /// cross-section at the top of the bar).
    pub(crate) fn measure(
        &mut self,
        field: &ForceField,
        geometry: &BarGeometry,
        outcome: crate::solver::RelaxOutcome,
        started: Instant,
    ) -> HeightResult {
        let h = geometry.height;
        self.list.update(&mut self.particles);
        let (balance, _) = observables::balance(field, &self.particles, &self.list);
        let p = &self.particles;
        let tension = observables::tension_stats(p);
        let filaments_per_particle = self.spec.material.filaments as Real / p.len() as Real;
        let filament_area = std::f64::consts::PI * self.spec.material.filament_radius.powi(2);
        let mm = 1e3;
        HeightResult {
            h_mm: h * mm,
            beta_deg: geometry.beta_deg(),
            free_length_mm: geometry.free_length * mm,
            contact_length_mm: geometry.contact_length * mm,
            spread_mm: observables::spread(p) * mm,
            spread95_mm: observables::spread_holding(p, 0.95) * mm,
            spread99_mm: observables::spread_holding(p, 0.99) * mm,
            thickness_mm: observables::thickness(p) * mm,
            layers: observables::layers(p),
            contacts: balance.contacts,
            bar_contacts: balance.bar_contacts,
            iterations: outcome.iterations,
            converged: outcome.converged,
            stop_measure: outcome.stop_measure,
            max_residual: balance.max_residual,
            max_overlap: observables::max_overlap(p, &self.list),
            seconds: started.elapsed().as_secs_f64(),
            wilson_mm: wilson::spread_width(self.spec.material.cross_section, h) * mm,
            max_tension_over_strength: tension.max_n
                / filaments_per_particle
                / (self.spec.material.strength * filament_area),
            tension,
            balance,
            virtual_damping: field.virtual_damping,
            cohesion_reference_n: self.cohesion_reference,
            energy_peak: outcome.energy_peak,
            history: outcome.history,
            stages: Vec::new(),
            fields: None,
            chains: None,
        }
    }

    /// The state to continue from (see [`SimState`]).
    pub fn state(&self) -> SimState {
        let (start, nbr, x_ref, y_ref) = self.list.state();
        SimState {
            particles: self.particles.clone(),
            list_start: start.to_vec(),
            list_nbr: nbr.to_vec(),
            list_x_ref: x_ref.to_vec(),
            list_y_ref: y_ref.to_vec(),
            list_rebuilds: self.list.rebuilds,
            cohesion_reference: self.cohesion_reference,
            history: self.history.clone(),
        }
    }

    /// Continue from a state taken by [`Simulation::state`] of a simulation
    /// with the same spec (the same particles, radii and masses by id).
    pub fn restore(&mut self, s: SimState) -> Result<(), String> {
        let n = self.particles.len();
        let p = &s.particles;
        if p.id.len() != n || p.float_arrays().iter().any(|a| a.len() != n) {
            return Err(format!(
                "the saved state has {} particles, the case {n}",
                p.id.len()
            ));
        }
        let mut seen = vec![false; n];
        for &id in &p.id {
            match seen.get_mut(id as usize) {
                Some(s) if !*s => *s = true,
                _ => return Err(format!("the saved state has a bad particle id {id}")),
            }
        }
        self.list.restore(
            n,
            s.list_start,
            s.list_nbr,
            s.list_x_ref,
            s.list_y_ref,
            s.list_rebuilds,
        )?;
        self.particles = s.particles;
        self.cohesion_reference = s.cohesion_reference;
        self.history = s.history;
        Ok(())
    }

    /// The protocol's first unreported stage (settling, §4.2.5).
    pub fn settle(&mut self) -> Result<HeightResult, SimulationError> {
        let stage = self
            .protocol
            .stages
            .iter()
            .find(|s| !s.reported)
            .cloned()
            .expect("the protocol settles first");
        let r = self.run_stage(&stage)?;
        self.settled = Some(r.clone());
        Ok(r)
    }

    /// Run the `k`-th height from the current state: its stages (the
    /// relaxation, then any tension cycles, [`Protocol::height_stages`]) in
    /// order. The result is the last stage's, with the iterations and time
    /// of all and, with cycles, every stage's spread.
    pub fn run_height(&mut self, k: usize) -> Result<HeightResult, SimulationError> {
        let stages = self.protocol.height_stages(k).to_vec();
        let mut record = Vec::new();
        let (mut iterations, mut seconds) = (0, 0.0);
        let mut last = None;
        for stage in &stages {
            let r = self.run_stage(stage)?;
            iterations += r.iterations;
            seconds += r.seconds;
            record.push(StageSpread {
                label: stage.label.clone(),
                spread_mm: r.spread_mm,
                iterations: r.iterations,
                converged: r.converged,
            });
            last = Some(r);
        }
        let mut r = last.expect("a height has a stage");
        if stages.len() > 1 {
            (r.iterations, r.seconds, r.stages) = (iterations, seconds, record);
        }
        Ok(r)
    }

    /// Settle, then run every height in order.
    pub fn run(&mut self) -> Result<Vec<HeightResult>, SimulationError> {
        self.settle()?;
        (0..self.protocol.reported().count())
            .map(|k| self.run_height(k))
            .collect()
    }

    /// The current state per filament (id order) with the static forces at height `h`.
    pub fn records(&self, h: Real) -> Result<Vec<ParticleRecord>, SimulationError> {
        let field = self.field(h, 0.0)?.without_dissipation();
        let p = &self.particles;
        let b = field.breakdown(p, &self.list);
        Ok(p.order_by_id()
            .into_iter()
            .map(|i| {
                let (fx, fy) = b.total(i);
                ParticleRecord {
                    x: p.x[i],
                    y: p.y[i],
                    radius: p.radius[i],
                    fx,
                    fy,
                    tension: p.tension[i],
                    contacts: b.contacts[i],
                }
            })
            .collect())
    }
}
