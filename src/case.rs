//! The case file (TOML): schema, defaults, `--set` overrides, validation in
//! one place, and the conversion to a [`SimulationSpec`] in SI units.
//! Every key is documented in `docs/case-file.md`.

use serde::{Deserialize, Serialize};

use crate::force::tension::ClampModel;
use crate::geometry::BarGeometry;
use crate::math::{MM, Real, UM};
use crate::numerics::NumericsInput;
use crate::simulation::{Method, SimulationSpec, SolverSpec, TensionKind};
use crate::solver::{Choice, Features, MethodRequest};
use crate::tow::{RadiusMoments, SizeDistribution, TowMaterial};

/// The built-in default case: the simplified model at z_c = 96.2 mm.
pub const DEFAULT_CASE: &str = include_str!("../cases/default.toml");

/// A case file (docs/case-file.md): the machine, the tow, the physics, the
/// solver and the outputs, with an optional sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// A label, copied to `summary.json`.
    #[serde(default = "default_name")]
    pub name: String,
    /// `[setup]`: the machine.
    pub setup: Setup,
    /// `[tow]`: the filament material.
    #[serde(default)]
    pub tow: Tow,
    /// `[model]`: which physics.
    #[serde(default)]
    pub model: Model,
    /// `[solver]`: how equilibrium is found.
    #[serde(default)]
    pub solver: Solver,
    /// `[output]`: which files are written.
    #[serde(default)]
    pub output: Output,
    /// `[ensemble]`: the case run with several seeds.
    #[serde(default, skip_serializing_if = "Ensemble::is_single")]
    pub ensemble: Ensemble,
    /// `[protocol]`: tension cycles at every height.
    #[serde(default, skip_serializing_if = "ProtocolKeys::is_plain")]
    pub protocol: ProtocolKeys,
    /// `[chains]`: the 3D chain model's own keys (with `model.kind = "chains"`).
    #[serde(default, skip_serializing_if = "ChainKeys::is_default")]
    pub chains: ChainKeys,
    /// `[[bars]]`: a line of bars between the notches in place of the
    /// one spreader bar (docs/case-file.md, "A line of bars"; the chain
    /// model only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bars: Vec<BarKeys>,
    /// `[sweep]`: one key (dotted path) with a list of values; each value
    /// runs the whole case (settling and every height) on its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<toml::Table>,
}

/// One `[[bars]]` entry: a bar of the line, placed in the (z, y) plane.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarKeys {
    /// Its axis along the tow from the middle between the notches, mm.
    pub z_mm: Real,
    /// The height of its side facing the tow (its top for a bar below the
    /// tow, its bottom above) over the notches, mm; unset: the run's
    /// height h (each of `setup.heights_mm` in turn).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_mm: Option<Real>,
    /// R, mm; unset: `setup.bar_radius_mm`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_mm: Option<Real>,
    /// Which side of the tow it touches.
    #[serde(default)]
    pub side: BarSideKey,
    /// Its Cundall–Strack friction coefficient μ; unset: `model.bar_friction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<Real>,
}

/// `bars.side`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BarSideKey {
    /// Under the tow, which wraps over its top.
    #[default]
    Below,
    /// Over the tow, which wraps under its bottom.
    Above,
}

impl BarSideKey {
    /// The geometry's side.
    pub fn side(self) -> crate::geometry::line::BarSide {
        match self {
            BarSideKey::Below => crate::geometry::line::BarSide::Below,
            BarSideKey::Above => crate::geometry::line::BarSide::Above,
        }
    }
}

fn default_name() -> String {
    "unnamed case".into()
}

/// `[setup]`: the machine (all keys required).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setup {
    /// z_c, mm.
    pub clamp_distance_mm: Real,
    /// R, mm.
    pub bar_radius_mm: Real,
    /// h, mm, strictly increasing, run in order.
    pub heights_mm: Vec<Real>,
    /// Dead weight per side, g.
    pub weight_g: Real,
}

/// `[tow]`: filament material; defaults are Toray T300 3k (docs/model.md §1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tow {
    /// n: filaments in the tow.
    pub filaments: u64,
    /// Mean filament diameter, µm.
    pub diameter_um: Real,
    /// Young's modulus E, GPa.
    pub modulus_gpa: Real,
    /// Tensile strength σ_T, MPa.
    pub strength_mpa: Real,
    /// Tow cross-section A of Wilson's formula, mm².
    pub cross_section_mm2: Real,
    /// Fibre density, g/cm³ (sets the fictitious masses only).
    pub density_g_cm3: Real,
    /// Filament size distribution (§4.3.4).
    pub distribution: DistributionKind,
    /// Standard deviation of the diameter (normal and its equivalent bidisperse), µm.
    pub diameter_sd_um: Real,
    /// Bidisperse R_s = a_1/a_2 (small over large), in (0, 1].
    pub size_ratio: Real,
    /// Bidisperse number fraction n_1 of the small filaments, in [0, 1].
    pub small_fraction: Real,
}

/// `tow.distribution`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistributionKind {
    /// All filaments of the mean diameter.
    Monodisperse,
    /// Diameters drawn from N(`diameter_um`, `diameter_sd_um`).
    Normal,
    /// Two sizes with `size_ratio` and `small_fraction`, mean radius kept.
    Bidisperse,
    /// The bidisperse system with the moments of the normal distribution
    /// (`diameter_um`, `diameter_sd_um`), Ogarko & Luding.
    EquivalentBidisperse,
}

/// `model.clamp`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClampKind {
    /// All filaments held at the clamp centroid (0, −h).
    Point,
    /// Each filament held at its place in the initial circular bundle.
    Bundle,
    /// The bundle with the correspondence shuffled independently at each clamp (seeded).
    Randomized,
    /// The bundle rotated by −φ at the left clamp and +φ at the right.
    Twisted,
}

impl Default for Tow {
    fn default() -> Self {
        Self {
            filaments: 3000,
            diameter_um: 6.99,
            modulus_gpa: 230.0,
            strength_mpa: 4210.0,
            cross_section_mm2: 0.11,
            density_g_cm3: 1.76,
            distribution: DistributionKind::Monodisperse,
            diameter_sd_um: 0.0956,
            size_ratio: 0.9,
            small_fraction: 0.5,
        }
    }
}

/// `model.kind`: which model of the tow runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The cross-section at the top of the bar (docs/model.md).
    #[default]
    Tow2d,
    /// Every filament bundle a chain of capsules from side bar to side
    /// bar over the bar (docs/chains.md).
    Chains,
}

impl ModelKind {
    fn is_tow2d(&self) -> bool {
        *self == Self::Tow2d
    }
}

/// `chains.start`: where the chains start from at each height.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainStart {
    /// Over the 2D model's equilibrium at the same height (run first).
    #[default]
    Tow2d,
    /// Over the round bundle the 2D run starts from.
    Bundle,
}

impl ChainStart {
    /// The key's value as written.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Tow2d => "tow2d",
            Self::Bundle => "bundle",
        }
    }
}

/// `chains.bending`: the chains' bending stiffness.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainBending {
    /// None (the 2D model has none).
    #[default]
    None,
    /// That of the n/N filaments a chain stands for, bending independently.
    Filaments,
}

/// `chains.contacts`: where capsules of different chains touch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainContacts {
    /// Over the wrap and `chains.contact_margin_mm` beyond it (the 2D
    /// model's free spans touch nothing either).
    #[default]
    Wrap,
    /// Everywhere from notch to notch.
    Everywhere,
}

/// `chains.fire_mixing`: how FIRE mixes the chains' velocities with their
/// forces (docs/chains.md §2.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainMixing {
    /// In the mass metric: FIRE in the coordinates √m x.
    #[default]
    Mass,
    /// With the plain norms |v| and |F|, as for the 2D tow.
    Plain,
}

/// `chains.tension`: how the strain model's tension runs along a chain
/// (docs/chains.md §2.1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChainTension {
    /// One tension per chain, from its whole length.
    #[default]
    Uniform,
    /// Elastic segments: the tension may change along a chain (bar
    /// friction along the tow, the sliding protocol).
    Elastic,
}

/// `[chains]`: the 3D chain model's keys (docs/chains.md §8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainKeys {
    /// Where the chains start at each height.
    pub start: ChainStart,
    /// Segment length over the wrap and its margin, mm.
    pub fine_segment_mm: Real,
    /// Longest segment on the free spans, mm.
    pub coarse_segment_mm: Real,
    /// Ratio of neighbouring segments' lengths from fine to coarse.
    pub growth: Real,
    /// The fine segments reach this far beyond the wrap, mm.
    pub fine_margin_mm: Real,
    /// Quadrature points per segment of the line contacts.
    pub quadrature: usize,
    /// The chains' bending stiffness.
    pub bending: ChainBending,
    /// Where chains touch each other.
    pub contacts: ChainContacts,
    /// With `contacts = "wrap"`: how far beyond the wrap, mm.
    pub contact_margin_mm: Real,
    /// How FIRE mixes velocities with forces.
    pub fire_mixing: ChainMixing,
    /// How the strain model's tension runs along a chain.
    pub tension: ChainTension,
    /// The node spacing's stiffness κ in units of (T/N)/L_0.
    pub spacing: Real,
    /// Planes z (mm, 0 at the top of the bar) whose cross-sections are
    /// written as particle files besides z = 0.
    pub sections_mm: Vec<Real>,
}

impl Default for ChainKeys {
    fn default() -> Self {
        Self {
            start: ChainStart::Tow2d,
            fine_segment_mm: 0.05,
            coarse_segment_mm: 2.0,
            growth: 1.2,
            fine_margin_mm: 1.0,
            quadrature: 2,
            bending: ChainBending::None,
            contacts: ChainContacts::Wrap,
            contact_margin_mm: 2.0,
            fire_mixing: ChainMixing::Mass,
            tension: ChainTension::Uniform,
            spacing: 1.0,
            sections_mm: Vec::new(),
        }
    }
}

impl ChainKeys {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Most quadrature points per segment.
pub const MAX_QUADRATURE: usize = 8;

/// `[model]`: which physics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    /// Which model of the tow: "tow2d" (the cross-section) or "chains" (3D).
    #[serde(skip_serializing_if = "ModelKind::is_tow2d")]
    pub kind: ModelKind,
    /// N: particles (2 … `tow.filaments`).
    pub particles: usize,
    /// How the tension is shared (docs/model.md §4.6, §4.7).
    pub tension: TensionKind,
    /// L_e of the strain model: 0 "high stiffness", 300 "low stiffness", mm.
    pub extra_length_mm: Real,
    /// How filaments are held at the side bars (docs/model.md §4.8).
    pub clamp: ClampKind,
    /// Twist rate t of the twisted clamp, turns per metre (φ = 360° t z_c).
    pub twist_per_m: Option<Real>,
    /// Twist angle φ of the twisted clamp, degrees (instead of `twist_per_m`).
    pub twist_deg: Option<Real>,
    /// Cohesion factor s (§4.3.5).
    pub cohesion: Real,
    /// Coulomb friction coefficient μ of the bar (§4.3.6).
    pub wall_friction: Real,
    /// Cundall–Strack friction coefficient μ between filaments
    /// (docs/friction.md).
    pub friction: Real,
    /// Cundall–Strack friction coefficient μ between filaments and the bar.
    pub bar_friction: Real,
    /// Rolling resistance coefficient μ_r of every contact.
    pub rolling_friction: Real,
    /// k_t/k_n of the tangential (and rolling) springs.
    pub tangential_stiffness_ratio: Real,
    /// γ_t/γ_n of the tangential (and rolling) dashpots.
    pub tangential_damping_ratio: Real,
    /// Seed of every random draw.
    pub seed: u64,
    /// Random displacement of the initial bundle's disks, as a fraction
    /// of the largest radius (docs/model.md §3.3); none: 0, or
    /// [`ENSEMBLE_JITTER`] for the members of an ensemble.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bundle_jitter: Option<Real>,
}

/// `[protocol]`: the experiment's tension cycles (docs/model.md §6.8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtocolKeys {
    /// Tension cycles after the relaxation at every height (0: none).
    pub cycles: u32,
    /// The extra weight on the pulled side, a fraction of the case's weight.
    pub amplitude: Real,
    /// Which side is pulled first in every cycle.
    pub first: Side,
    /// The bar's speed along the tow's axis under the tow in every stage
    /// after settling, mm/s (the sliding protocol, docs/friction.md; 0:
    /// the static one).
    pub slide_speed_mm_per_s: Real,
}

/// A side of the tow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The left clamp's side.
    Left,
    /// The right clamp's side.
    Right,
}

impl Default for ProtocolKeys {
    fn default() -> Self {
        Self {
            cycles: 0,
            amplitude: 0.5,
            first: Side::Left,
            slide_speed_mm_per_s: 0.0,
        }
    }
}

impl ProtocolKeys {
    /// No cycles, the default amplitude and order (nothing to write).
    pub fn is_plain(&self) -> bool {
        *self == Self::default()
    }
}

/// Most tension cycles per height.
pub const MAX_CYCLES: u32 = 100;

/// The largest friction coefficient a case may set (μ, μ_r).
pub const MAX_FRICTION: Real = 10.0;

/// The fastest the bar may slide under the tow, mm/s.
pub const MAX_SLIDE_SPEED_MM_PER_S: Real = 1e4;

/// The initial bundle's jitter of an ensemble's members unless
/// `model.bundle_jitter` says otherwise: enough that even a monodisperse
/// tow with point clamps (no other random draw) has an ensemble.
pub const ENSEMBLE_JITTER: Real = 0.05;

/// Most members an ensemble may have.
pub const MAX_SEEDS: u32 = 10_000;

/// `[ensemble]`: the case run with several seeds, `model.seed` and the
/// ones after it, each member into `seed=<s>/`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ensemble {
    /// Members (1: no ensemble, the case alone).
    pub seeds: u32,
}

impl Default for Ensemble {
    fn default() -> Self {
        Self { seeds: 1 }
    }
}

impl Ensemble {
    /// One seed: the case alone.
    pub fn is_single(&self) -> bool {
        self.seeds == 1
    }
}

impl Default for Model {
    fn default() -> Self {
        Self {
            kind: ModelKind::Tow2d,
            particles: 500,
            tension: TensionKind::Constant,
            extra_length_mm: 0.0,
            clamp: ClampKind::Point,
            twist_per_m: None,
            twist_deg: None,
            cohesion: 0.0,
            wall_friction: 0.0,
            friction: 0.0,
            bar_friction: 0.0,
            rolling_friction: 0.0,
            tangential_stiffness_ratio: crate::force::tangential::STIFFNESS_RATIO,
            tangential_damping_ratio: crate::force::tangential::DAMPING_RATIO,
            seed: 1,
            bundle_jitter: None,
        }
    }
}

/// `[solver]`: how equilibrium is found (docs/model.md §5–§6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Solver {
    /// The relaxer: "auto" picks it from the model (docs/model.md §6).
    pub method: MethodRequest,
    /// Largest expected overlap as a fraction of the mean radius; sets the
    /// stiffness k (docs/model.md §5.3).
    pub max_overlap: Real,
    /// Contact stiffness k set explicitly instead, N/m.
    pub stiffness_n_per_m: Option<Real>,
    /// Restitution ε of a pair collision; sets the contact dashpot (docs/model.md §5.4).
    pub restitution: Real,
    /// Time step Δt over the contact time t_c.
    pub time_step_fraction: Real,
    /// Virtual damping b as a fraction of the critical damping of the lateral
    /// tension mode (damped dynamics only).
    pub virtual_damping: Real,
    /// Height of the initial settling stage, mm.
    pub settle_height_mm: Real,
    /// Virtual damping ratio while settling.
    pub settle_virtual_damping: Real,
    /// Damped: stop when E_kin/E_pot averaged over the window is below this.
    pub energy_tolerance: Real,
    /// Damped: averaging window, steps.
    pub energy_window: u64,
    /// FIRE: stop when the largest residual force is below this × the mean
    /// external load per particle.
    pub force_tolerance: Real,
    /// FIRE: Δt_max as a multiple of the MD time step.
    pub fire_max_time_step: Real,
    /// FIRE: a first stage with the contacts this many times softer (1: one
    /// stage; docs/model.md §6.3).
    pub fire_soft_start: Real,
    /// None: on for strain tension with at least
    /// [`crate::solver::fire::MATCHED_STAGE_AUTO_PARTICLES`] particles.
    pub fire_matched_stage: Option<bool>,
    /// None: [`crate::models::tow2d::coarse::gain_by_default`] (0.1 without
    /// cohesion or bar friction for a polydisperse tow or from 1000
    /// particles, else off); 0: off.
    pub fire_coarse_gain: Option<Real>,
    /// With damped dynamics: hand over to FIRE once the energy ratio is
    /// below this ([`crate::solver::Relaxer::DampedThenFire`]); 0: off;
    /// None: [`crate::solver::damped::fire_finish_by_default`].
    pub fire_finish: Option<Real>,
    /// Iterations per height before giving up.
    pub max_steps: u64,
    /// Verlet-list skin as a fraction of the mean radius.
    pub skin: Real,
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            method: MethodRequest::Auto,
            max_overlap: 0.005,
            stiffness_n_per_m: None,
            restitution: 0.5,
            time_step_fraction: 0.02,
            virtual_damping: 1.0,
            settle_height_mm: 1.0,
            settle_virtual_damping: 5.0,
            energy_tolerance: 1e-5,
            energy_window: 5000,
            force_tolerance: 1e-3,
            fire_max_time_step: 10.0,
            fire_soft_start: 8.0,
            fire_matched_stage: None,
            fire_coarse_gain: None,
            fire_finish: None,
            max_steps: 2_000_000,
            skin: 0.3,
        }
    }
}

/// `[output]`: what is written besides `summary.json` and `spread.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Write `h_<h>mm/particles.csv` per height.
    pub particles: bool,
    /// Write `h_<h>mm/history.csv` (the relaxation's history) per height.
    pub history: bool,
    /// Iterations between history points.
    pub history_every: u64,
    /// Compute the continuum fields (docs/model.md §7) per height: write
    /// `h_<h>mm/fields.csv`, `h_<h>mm/cg.csv` and their statistics in `summary.json`.
    pub fields: bool,
    /// Coarse-graining kernel width w, in mean particle radii.
    pub cg_width_radii: Real,
    /// Coarse-graining grid spacing, in mean particle radii (at most the width).
    pub cg_spacing_radii: Real,
    /// Voronoi cells reaching farther than this many radii from their centre are left out.
    pub voronoi_reach_radii: Real,
    /// Draw the pictures: per height the cross-section and the solver
    /// history, per run the spread versus h.
    pub plots: bool,
    /// Picture formats, any of "svg" and "png".
    pub plot_formats: Vec<PlotFormat>,
    /// The per-particle scalar that colours the cross-section: a column of
    /// `particles.csv`, with or without its unit suffix ("tension",
    /// "tension_n", "contacts", "radius", "fx", "fy").
    #[serde(alias = "color_by")]
    pub colour_by: String,
    /// Write ParaView files: `h_<h>mm/particles.vtp`, `h_<h>mm/bar.vtp`, `tow.pvd`.
    pub vtk: bool,
    /// Write `report.html` at the end of the run (as `run --report` does).
    pub report: bool,
    /// With the fields on, draw per height a map of each Voronoi field
    /// (pressure, ν, σ_xx, σ_yy, τ_xy): `field_<column>.svg/png`.
    pub field_maps: bool,
}

/// A picture format of `output.plot_formats`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlotFormat {
    /// SVG.
    Svg,
    /// PNG.
    Png,
}

impl Default for Output {
    fn default() -> Self {
        let f = crate::fields::FieldSettings::default();
        Self {
            particles: true,
            history: true,
            history_every: 200,
            fields: true,
            cg_width_radii: f.cg_width_radii,
            cg_spacing_radii: f.cg_spacing_radii,
            voronoi_reach_radii: f.voronoi_reach,
            plots: true,
            plot_formats: vec![PlotFormat::Svg, PlotFormat::Png],
            colour_by: "tension".into(),
            vtk: true,
            report: false,
            field_maps: true,
        }
    }
}

impl Output {
    /// The field settings of these keys (the cut-off stays at 3 widths).
    pub fn field_settings(&self) -> crate::fields::FieldSettings {
        crate::fields::FieldSettings {
            cg_width_radii: self.cg_width_radii,
            cg_spacing_radii: self.cg_spacing_radii,
            voronoi_reach: self.voronoi_reach_radii,
            ..Default::default()
        }
    }

    /// The picture formats as flags.
    pub fn formats(&self) -> crate::plot::Formats {
        crate::plot::Formats {
            svg: self.plot_formats.contains(&PlotFormat::Svg),
            png: self.plot_formats.contains(&PlotFormat::Png),
        }
    }
}

/// A case file that cannot be used, with the key, the value and what is allowed.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// The case file cannot be read.
    #[error("cannot read case file {path}: {source}")]
    Read {
        /// Path of the file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    /// The text is not a valid case.
    Parse {
        /// Where the text came from (a file, a sweep member).
        origin: String,
        /// The parser's message.
        message: String,
    },
    #[error("bad --set `{arg}`: {why}")]
    /// A `--set` argument cannot be applied.
    Set {
        /// The argument as given.
        arg: String,
        /// Why it cannot be applied.
        why: String,
    },
    /// A key's value is out of range.
    #[error("invalid `{key}` = {value}: {allowed}")]
    Invalid {
        /// Dotted key.
        key: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A quantity derived from several keys (stiffness, time step, masses,
    /// loads) is out of range: the keys it comes from, with their values.
    #[error("invalid {quantity} = {value} (from {from}): {allowed}")]
    Derived {
        /// The derived quantity.
        quantity: String,
        /// Its value.
        value: String,
        /// The keys it comes from, with their values.
        from: String,
        /// The range allowed.
        allowed: String,
    },
}

fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> CaseError {
    CaseError::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// Parse TOML text into a table (no schema yet).
pub fn parse_table(text: &str, origin: &str) -> Result<toml::Table, CaseError> {
    text.parse::<toml::Table>().map_err(|e| CaseError::Parse {
        origin: origin.into(),
        message: e.to_string().trim_end().into(),
    })
}

/// Apply a `--set key.path=value` override; the value is TOML (`5`,
/// `[5, 10]`, `"fire"`) or, if it does not parse as TOML, a bare string.
pub fn apply_set(table: &mut toml::Table, arg: &str) -> Result<(), CaseError> {
    let err = |why: &str| CaseError::Set {
        arg: arg.into(),
        why: why.into(),
    };
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| err("expected key=value, e.g. model.particles=1000"))?;
    let key = key.trim();
    let value = value.trim();
    if key.is_empty() || key.split('.').any(|k| k.is_empty()) {
        return Err(err("empty key"));
    }
    let parsed = match format!("v = {value}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(value.to_string()),
    };
    set_path(table, key, parsed).map_err(|why| err(&why))
}

/// Set the value at a dotted path, creating tables on the way.
/// A part that is a number indexes a list of tables (`bars.1.radius_mm`).
fn set_path(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut here = table;
    let mut k = 0;
    while k + 1 < parts.len() {
        let part = parts[k];
        let entry = here
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let entry = match entry {
            toml::Value::Array(list) => {
                k += 1;
                let index = parts[k];
                let n = list.len();
                let i: usize = index.parse().ok().filter(|&i| i < n).ok_or_else(|| {
                    format!(
                        "`{part}.{index}`: `{part}` has {n} entries (0 … {})",
                        n.saturating_sub(1)
                    )
                })?;
                if k + 1 == parts.len() {
                    list[i] = value;
                    return Ok(());
                }
                &mut list[i]
            }
            other => other,
        };
        here = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{part}` is not a table"))?;
        k += 1;
    }
    here.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// The case a table holds, validated; `origin` names it in errors.
fn case_from_table(table: toml::Table, origin: &str) -> Result<Case, CaseError> {
    let case = Case::deserialize(toml::Value::Table(table)).map_err(|e| CaseError::Parse {
        origin: origin.into(),
        message: e.to_string().trim_end().into(),
    })?;
    case.validate().map_err(|e| CaseError::Parse {
        origin: origin.into(),
        message: e.to_string(),
    })?;
    Ok(case)
}

/// Every (dotted path, value) leaf of a table.
fn leaves(table: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => leaves(t, &path, out),
            other => out.push((path, other.clone())),
        }
    }
}

/// A TOML value as a short label (strings without quotes).
fn value_label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// One run of a case: the case itself, or one value of its sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// `key=value` for a sweep member, empty for a plain case.
    pub label: String,
    /// The swept value as text (empty for a plain case).
    pub value: String,
    /// The case of this run.
    pub case: Case,
}

/// The sweep of a case: one key and one variant per value.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// Dotted key swept.
    pub key: String,
    /// One variant per value, in order.
    pub variants: Vec<Variant>,
    /// Set where `solver.method = "auto"` would pick different relaxers
    /// for different values and the whole sweep runs with damped dynamics
    /// instead: why.
    pub relaxer: Option<String>,
}

/// One relaxer for a whole sweep: where "auto" picks damped dynamics for
/// some values and FIRE for others, every value gets damped dynamics, so
/// that the swept key, not a change of relaxer, moves the spread
/// (docs/model.md §6). Returns why, if it changed anything.
fn one_relaxer(requested: MethodRequest, variants: &mut [Variant]) -> Option<String> {
    if requested != MethodRequest::Auto {
        return None;
    }
    let choices: Vec<Choice> = variants.iter().map(|v| v.case.solver_choice()).collect();
    let damped = choices.iter().position(|c| c.method == Method::Damped)?;
    if choices.iter().all(|c| c.method == Method::Damped) {
        return None;
    }
    for v in variants.iter_mut() {
        v.case.solver.method = MethodRequest::Damped;
    }
    Some(format!(
        "solver.method = \"auto\" runs the whole sweep with damped dynamics: {} needs it ({})",
        variants[damped].label, choices[damped].reason
    ))
}

impl Case {
    /// Load a case from TOML text with overrides, then validate it.
    pub fn from_toml(text: &str, origin: &str, sets: &[String]) -> Result<Self, CaseError> {
        let mut table = parse_table(text, origin)?;
        for s in sets {
            apply_set(&mut table, s)?;
        }
        let case: Case =
            Case::deserialize(toml::Value::Table(table)).map_err(|e| CaseError::Parse {
                origin: origin.into(),
                message: e.to_string().trim_end().into(),
            })?;
        case.validate()?;
        case.sweep()?;
        Ok(case)
    }

    /// The sweep, if the case has one: each value set into the case (which
    /// then has no sweep) and validated, so a bad value is refused before
    /// anything runs.
    pub fn sweep(&self) -> Result<Option<Sweep>, CaseError> {
        let Some(table) = &self.sweep else {
            return Ok(None);
        };
        let mut found = Vec::new();
        leaves(table, "", &mut found);
        let bad = |value: String, allowed: &str| invalid("sweep", value, allowed);
        if found.len() != 1 {
            let keys: Vec<&str> = found.iter().map(|(k, _)| k.as_str()).collect();
            return Err(bad(
                format!("{keys:?}"),
                "exactly one swept key, e.g. [sweep] \"model.cohesion\" = [0, 1, 2]",
            ));
        }
        let (key, values) = found.pop().expect("one leaf");
        let values = match values {
            toml::Value::Array(v) if !v.is_empty() => v,
            other => {
                return Err(bad(
                    format!("{key} = {other}"),
                    "a non-empty list of values for the swept key",
                ));
            }
        };
        if key == "model.seed" && !self.ensemble.is_single() {
            return Err(bad(
                key,
                "a key other than model.seed: the ensemble sets the seeds (model.seed and the ones after it)",
            ));
        }
        if key.starts_with("sweep") || key == "name" {
            return Err(bad(
                key,
                "a key of [setup], [tow], [model], [solver] or [output]",
            ));
        }
        let mut base = self.clone();
        base.sweep = None;
        let table = toml::Table::try_from(&base)
            .map_err(|e| bad(key.clone(), &format!("cannot apply: {e}")))?;
        let mut variants = Vec::new();
        for v in values {
            let mut t = table.clone();
            let label = format!("{key}={}", value_label(&v));
            set_path(&mut t, &key, v.clone()).map_err(|why| bad(label.clone(), &why))?;
            let case = case_from_table(t, &format!("sweep {label}"))?;
            variants.push(Variant {
                label,
                value: value_label(&v),
                case,
            });
        }
        let relaxer = one_relaxer(self.solver.method, &mut variants);
        Ok(Some(Sweep {
            key,
            variants,
            relaxer,
        }))
    }

    /// The case with the dotted key `key` set to `value` (as a sweep sets
    /// its values), validated; `origin` names it in errors.
    pub fn with_value(
        &self,
        key: &str,
        value: toml::Value,
        origin: &str,
    ) -> Result<Case, CaseError> {
        let mut table = toml::Table::try_from(self)
            .map_err(|e| invalid(key, &value, &format!("cannot apply: {e}")))?;
        set_path(&mut table, key, value.clone()).map_err(|why| invalid(key, &value, &why))?;
        case_from_table(table, origin)
    }

    /// The seeds of the case's ensemble: `model.seed` and the ones after it.
    pub fn ensemble_seeds(&self) -> Vec<u64> {
        (0..u64::from(self.ensemble.seeds))
            .map(|k| self.model.seed + k)
            .collect()
    }

    /// The initial bundle's jitter of the ensemble's members.
    pub fn member_jitter(&self) -> Real {
        self.model.bundle_jitter.unwrap_or(ENSEMBLE_JITTER)
    }

    /// The runs of the case's ensemble (label `seed=<s>`, value the seed,
    /// each member a case of one seed with the members' jitter), or the
    /// case alone (empty label) without one. Call it on a case without a
    /// sweep (a sweep's values each have their ensemble).
    pub fn members(&self) -> Vec<Variant> {
        if self.ensemble.is_single() {
            return vec![Variant {
                label: String::new(),
                value: String::new(),
                case: self.clone(),
            }];
        }
        self.ensemble_seeds()
            .into_iter()
            .map(|seed| {
                let mut case = self.clone();
                case.model.seed = seed;
                case.model.bundle_jitter = Some(self.member_jitter());
                case.ensemble = Ensemble::default();
                Variant {
                    label: format!("seed={seed}"),
                    value: seed.to_string(),
                    case,
                }
            })
            .collect()
    }

    /// What to run: the sweep's variants, or the case alone.
    pub fn variants(&self) -> Result<Vec<Variant>, CaseError> {
        Ok(match self.sweep()? {
            Some(s) => s.variants,
            None => vec![Variant {
                label: String::new(),
                value: String::new(),
                case: self.clone(),
            }],
        })
    }

    /// Read and load a case file.
    pub fn from_file(path: &std::path::Path, sets: &[String]) -> Result<Self, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|source| CaseError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string(), sets)
    }

    /// The built-in default case with overrides.
    pub fn default_case(sets: &[String]) -> Result<Self, CaseError> {
        Self::from_toml(DEFAULT_CASE, "built-in default case", sets)
    }

    /// Every check on values, in one place (docs/case-file.md lists them).
    pub fn validate(&self) -> Result<(), CaseError> {
        let s = &self.setup;
        positive("setup.clamp_distance_mm", s.clamp_distance_mm)?;
        positive("setup.bar_radius_mm", s.bar_radius_mm)?;
        positive("setup.weight_g", s.weight_g)?;
        if s.bar_radius_mm >= s.clamp_distance_mm {
            return Err(invalid(
                "setup.bar_radius_mm",
                s.bar_radius_mm,
                &format!(
                    "must be smaller than setup.clamp_distance_mm = {}",
                    s.clamp_distance_mm
                ),
            ));
        }
        if s.heights_mm.is_empty() {
            return Err(invalid("setup.heights_mm", "[]", "at least one height, mm"));
        }
        for (k, &h) in s.heights_mm.iter().enumerate() {
            positive(&format!("setup.heights_mm[{k}]"), h)?;
            if k > 0 && h <= s.heights_mm[k - 1] {
                return Err(invalid(
                    "setup.heights_mm",
                    format!("{:?}", s.heights_mm),
                    "heights must be strictly increasing (each runs from the previous equilibrium)",
                ));
            }
        }
        let t = &self.tow;
        if t.filaments == 0 {
            return Err(invalid(
                "tow.filaments",
                0,
                "a positive number of filaments",
            ));
        }
        positive("tow.diameter_um", t.diameter_um)?;
        positive("tow.modulus_gpa", t.modulus_gpa)?;
        positive("tow.strength_mpa", t.strength_mpa)?;
        positive("tow.cross_section_mm2", t.cross_section_mm2)?;
        positive("tow.density_g_cm3", t.density_g_cm3)?;
        if matches!(
            t.distribution,
            DistributionKind::Normal | DistributionKind::EquivalentBidisperse
        ) && !(t.diameter_sd_um.is_finite()
            && t.diameter_sd_um > 0.0
            && t.diameter_sd_um < t.diameter_um)
        {
            return Err(invalid(
                "tow.diameter_sd_um",
                t.diameter_sd_um,
                &format!(
                    "a positive standard deviation below tow.diameter_um = {}",
                    t.diameter_um
                ),
            ));
        }
        // Below this the variance vanishes in f64 and the equivalent
        // bidisperse system does not exist (found by tests/fuzz_case.rs).
        if t.distribution == DistributionKind::EquivalentBidisperse
            && t.diameter_sd_um < 1e-6 * t.diameter_um
        {
            return Err(invalid(
                "tow.diameter_sd_um",
                format!("{:e}", t.diameter_sd_um),
                &format!(
                    "for distribution = \"equivalent_bidisperse\", at least 1e-6 × tow.diameter_um = {:e} µm",
                    1e-6 * t.diameter_um
                ),
            ));
        }
        if !(t.size_ratio.is_finite() && t.size_ratio > 0.0 && t.size_ratio <= 1.0) {
            return Err(invalid(
                "tow.size_ratio",
                t.size_ratio,
                "R_s = a_small/a_large in (0, 1]",
            ));
        }
        if !(t.small_fraction.is_finite() && (0.0..=1.0).contains(&t.small_fraction)) {
            return Err(invalid(
                "tow.small_fraction",
                t.small_fraction,
                "a number fraction in [0, 1]",
            ));
        }
        let m = &self.model;
        non_negative("model.extra_length_mm", m.extra_length_mm)?;
        non_negative("model.cohesion", m.cohesion)?;
        non_negative("model.wall_friction", m.wall_friction)?;
        for (key, mu) in [
            ("model.friction", m.friction),
            ("model.bar_friction", m.bar_friction),
            ("model.rolling_friction", m.rolling_friction),
        ] {
            if !(mu.is_finite() && (0.0..=MAX_FRICTION).contains(&mu)) {
                return Err(invalid(
                    key,
                    mu,
                    &format!("a friction coefficient in [0, {MAX_FRICTION}]"),
                ));
            }
        }
        if m.bar_friction > 0.0 && m.wall_friction > 0.0 {
            return Err(invalid(
                "model.bar_friction",
                m.bar_friction,
                &format!(
                    "0 with the thesis's bar friction (model.wall_friction = {}): the bar has one friction law, set one of the two",
                    m.wall_friction
                ),
            ));
        }
        fraction_open(
            "model.tangential_stiffness_ratio",
            m.tangential_stiffness_ratio,
            0.0,
            1.0,
            "k_t/k_n in (0, 1]",
        )?;
        if !(m.tangential_damping_ratio.is_finite()
            && (0.0..=1.0).contains(&m.tangential_damping_ratio))
        {
            return Err(invalid(
                "model.tangential_damping_ratio",
                m.tangential_damping_ratio,
                "γ_t/γ_n in [0, 1]",
            ));
        }
        if let Some(j) = m.bundle_jitter
            && !(j.is_finite() && (0.0..=0.5).contains(&j))
        {
            return Err(invalid(
                "model.bundle_jitter",
                j,
                "a fraction of the largest radius in [0, 0.5]",
            ));
        }
        let p = &self.protocol;
        if !(p.slide_speed_mm_per_s.is_finite()
            && (0.0..=MAX_SLIDE_SPEED_MM_PER_S).contains(&p.slide_speed_mm_per_s))
        {
            return Err(invalid(
                "protocol.slide_speed_mm_per_s",
                p.slide_speed_mm_per_s,
                &format!(
                    "a speed of the bar under the tow in [0, {MAX_SLIDE_SPEED_MM_PER_S}] mm/s (0: static)"
                ),
            ));
        }
        if p.slide_speed_mm_per_s > 0.0 && m.wall_friction > 0.0 {
            return Err(invalid(
                "protocol.slide_speed_mm_per_s",
                p.slide_speed_mm_per_s,
                "0 with the thesis's bar friction (model.wall_friction): the sliding bar needs model.bar_friction (Cundall–Strack)",
            ));
        }
        if p.cycles > MAX_CYCLES {
            return Err(invalid(
                "protocol.cycles",
                p.cycles,
                &format!("tension cycles per height, 0 … {MAX_CYCLES}"),
            ));
        }
        if !(p.amplitude.is_finite() && p.amplitude > 0.0 && p.amplitude <= 4.0) {
            return Err(invalid(
                "protocol.amplitude",
                p.amplitude,
                "the extra weight on the pulled side as a fraction of setup.weight_g, in (0, 4]",
            ));
        }
        let e = &self.ensemble;
        if !(1..=MAX_SEEDS).contains(&e.seeds) {
            return Err(invalid(
                "ensemble.seeds",
                e.seeds,
                &format!("a member count from 1 to {MAX_SEEDS}"),
            ));
        }
        if m.seed.checked_add(u64::from(e.seeds) - 1).is_none() {
            return Err(invalid(
                "model.seed",
                m.seed,
                &format!(
                    "a seed whose ensemble of {} (model.seed and the ones after it) fits in 64 bits",
                    e.seeds
                ),
            ));
        }
        match (m.clamp, m.twist_per_m, m.twist_deg) {
            (ClampKind::Twisted, Some(_), Some(_)) => {
                return Err(invalid(
                    "model.twist_deg",
                    m.twist_deg.unwrap_or_default(),
                    "give either model.twist_per_m or model.twist_deg, not both",
                ));
            }
            (ClampKind::Twisted, None, None) => {
                return Err(invalid(
                    "model.clamp",
                    "\"twisted\"",
                    "a twisted clamp needs model.twist_per_m or model.twist_deg",
                ));
            }
            (ClampKind::Twisted, Some(t), None) if !t.is_finite() => {
                return Err(invalid(
                    "model.twist_per_m",
                    t,
                    "a finite twist rate, turns per metre",
                ));
            }
            (ClampKind::Twisted, None, Some(t)) if !t.is_finite() => {
                return Err(invalid("model.twist_deg", t, "a finite angle, degrees"));
            }
            (ClampKind::Twisted, _, _) => {}
            (other, Some(_), _) | (other, _, Some(_)) => {
                return Err(invalid(
                    "model.clamp",
                    format!("{other:?}").to_lowercase(),
                    "twist_per_m / twist_deg apply only to clamp = \"twisted\"",
                ));
            }
            _ => {}
        }
        if m.particles < 2 {
            return Err(invalid(
                "model.particles",
                m.particles,
                "at least 2 particles",
            ));
        }
        if m.particles > MAX_PARTICLES {
            return Err(invalid(
                "model.particles",
                m.particles,
                &format!("at most {MAX_PARTICLES} particles (a larger run does not fit in memory)"),
            ));
        }
        if m.particles as u64 > t.filaments {
            return Err(invalid(
                "model.particles",
                m.particles,
                &format!(
                    "at most tow.filaments = {} (a particle stands for n/N ≥ 1 filaments)",
                    t.filaments
                ),
            ));
        }
        let v = &self.solver;
        fraction_open(
            "solver.max_overlap",
            v.max_overlap,
            0.0,
            0.2,
            "a fraction of the radius in (0, 0.2]",
        )?;
        if let Some(k) = v.stiffness_n_per_m {
            positive("solver.stiffness_n_per_m", k)?;
        }
        fraction_open(
            "solver.restitution",
            v.restitution,
            0.0,
            1.0,
            "a restitution coefficient in (0, 1]",
        )?;
        fraction_open(
            "solver.time_step_fraction",
            v.time_step_fraction,
            0.0,
            0.2,
            "Δt/t_c in (0, 0.2] (the thesis uses 0.02)",
        )?;
        non_negative("solver.virtual_damping", v.virtual_damping)?;
        positive("solver.settle_height_mm", v.settle_height_mm)?;
        non_negative("solver.settle_virtual_damping", v.settle_virtual_damping)?;
        positive("solver.energy_tolerance", v.energy_tolerance)?;
        if v.energy_window == 0 {
            return Err(invalid(
                "solver.energy_window",
                0,
                "a positive number of steps",
            ));
        }
        positive("solver.force_tolerance", v.force_tolerance)?;
        if !(v.fire_max_time_step.is_finite()
            && v.fire_max_time_step >= 1.0
            && v.fire_max_time_step <= 30.0)
        {
            return Err(invalid(
                "solver.fire_max_time_step",
                v.fire_max_time_step,
                "a multiple of the MD time step in [1, 30]",
            ));
        }
        if !(v.fire_soft_start.is_finite() && v.fire_soft_start >= 1.0 && v.fire_soft_start <= 64.0)
        {
            return Err(invalid(
                "solver.fire_soft_start",
                v.fire_soft_start,
                "a softening factor of the contacts in [1, 64] (1: no soft stage)",
            ));
        }
        if let Some(g) = v.fire_coarse_gain
            && !(g.is_finite() && (0.0..=1.0).contains(&g))
        {
            return Err(invalid(
                "solver.fire_coarse_gain",
                g,
                "a gain of FIRE's coarse lateral preconditioner in [0, 1] (0: off)",
            ));
        }
        if let Some(f) = v.fire_finish
            && !(f.is_finite() && (0.0..1.0).contains(&f))
        {
            return Err(invalid(
                "solver.fire_finish",
                f,
                "an energy ratio in [0, 1) at which damped dynamics hands over to FIRE (0: off)",
            ));
        }
        if let Some(f) = v.fire_finish
            && f > 0.0
            && self.solver_choice().method == Method::Damped
            && self.model.wall_friction > 0.0
        {
            return Err(invalid(
                "solver.fire_finish",
                f,
                &format!(
                    "0 with bar friction (model.wall_friction = {}): FIRE stops on its uphill limit with friction",
                    self.model.wall_friction
                ),
            ));
        }
        if v.max_steps == 0 {
            return Err(invalid("solver.max_steps", 0, "a positive number of steps"));
        }
        fraction_open(
            "solver.skin",
            v.skin,
            0.0,
            2.0,
            "a fraction of the mean radius in (0, 2]",
        )?;
        if self.output.history && self.output.history_every == 0 {
            return Err(invalid(
                "output.history_every",
                0,
                "a positive number of iterations (or output.history = false)",
            ));
        }
        let o = &self.output;
        positive("output.cg_width_radii", o.cg_width_radii)?;
        if !(o.cg_spacing_radii.is_finite()
            && o.cg_spacing_radii > 0.0
            && o.cg_spacing_radii <= o.cg_width_radii)
        {
            return Err(invalid(
                "output.cg_spacing_radii",
                o.cg_spacing_radii,
                &format!(
                    "a positive spacing at most output.cg_width_radii = {} (the grid must resolve the kernel)",
                    o.cg_width_radii
                ),
            ));
        }
        if !(o.voronoi_reach_radii.is_finite() && o.voronoi_reach_radii > 1.0) {
            return Err(invalid(
                "output.voronoi_reach_radii",
                o.voronoi_reach_radii,
                "a number of radii > 1",
            ));
        }
        if self.output.plots && self.output.plot_formats.is_empty() {
            return Err(invalid(
                "output.plot_formats",
                "[]",
                "at least one of \"svg\", \"png\" (or output.plots = false)",
            ));
        }
        let columns = crate::io::picture_columns(self.output.fields);
        if crate::io::table::resolve_scalar(&columns, &self.output.colour_by).is_none() {
            return Err(invalid(
                "output.colour_by",
                format!("{:?}", self.output.colour_by),
                &format!(
                    "a per-particle scalar: one of {}",
                    crate::io::table::scalar_names(&columns).join(", ")
                ),
            ));
        }
        // Geometry: β must exist and stay below 90° at every height.
        for &h in s
            .heights_mm
            .iter()
            .chain(std::iter::once(&v.settle_height_mm))
        {
            let g = BarGeometry::new(s.clamp_distance_mm * MM, s.bar_radius_mm * MM, h * MM)
                .map_err(|e| {
                    invalid("setup.heights_mm", h, &format!("no tangent geometry: {e}"))
                })?;
            if g.beta_deg() >= 89.0 {
                return Err(invalid(
                    "setup.heights_mm",
                    h,
                    "too high for this clamp distance (β ≥ 89°)",
                ));
            }
        }
        self.validate_chains()?;
        self.validate_bars()?;
        self.validate_derived()
    }

    /// The chain model's keys, and the keys of other models it cannot
    /// take (docs/chains.md §8).
    /// The line of bars at height `h_mm` in the chain model's frame
    /// (docs/lines.md: the notches at (∓z_c, 0), every bar's apex
    /// at its height), or None for the thesis's one spreader bar.
    pub fn line(&self, h_mm: Real) -> Option<crate::geometry::line::Line> {
        use crate::geometry::line::{Line, LineBar};
        if self.bars.is_empty() {
            return None;
        }
        let zc = self.setup.clamp_distance_mm * MM;
        Some(Line {
            notches: [[-zc, 0.0], [zc, 0.0]],
            bars: self
                .bars
                .iter()
                .map(|b| {
                    let side = b.side.side();
                    let radius = b.radius_mm.unwrap_or(self.setup.bar_radius_mm) * MM;
                    let apex = b.height_mm.unwrap_or(h_mm) * MM;
                    LineBar {
                        axis: [b.z_mm * MM, apex - side.sign() * radius],
                        radius,
                        side,
                    }
                })
                .collect(),
        })
    }

    /// The friction coefficient μ of every bar of the line (the one
    /// spreader bar's: `model.bar_friction`).
    pub fn bar_frictions(&self) -> Vec<Real> {
        if self.bars.is_empty() {
            return vec![self.model.bar_friction];
        }
        self.bars
            .iter()
            .map(|b| b.friction.unwrap_or(self.model.bar_friction))
            .collect()
    }

    /// `[[bars]]`: the chain model from the bundle with contacts along the
    /// whole tow, every bar's keys in range, and a line that carries the
    /// tow at every height.
    fn validate_bars(&self) -> Result<(), CaseError> {
        if self.bars.is_empty() {
            return Ok(());
        }
        let n = self.bars.len();
        let value = format!("{n} bar{}", if n == 1 { "" } else { "s" });
        let rule = |key: &str, v: &str, allowed: &str| {
            Err(invalid(
                key,
                v,
                &format!("{allowed} with [[bars]] ({value})"),
            ))
        };
        if self.model.kind != ModelKind::Chains {
            return rule(
                "model.kind",
                "\"tow2d\"",
                "\"chains\" (the 2D model is the cross-section over one bar)",
            );
        }
        if self.chains.start != ChainStart::Bundle {
            return rule(
                "chains.start",
                "\"tow2d\"",
                "\"bundle\" (the 2D start is an equilibrium over one bar)",
            );
        }
        if self.chains.contacts != ChainContacts::Everywhere {
            return rule(
                "chains.contacts",
                "\"wrap\"",
                "\"everywhere\" (the contact window is the one bar's wrap)",
            );
        }
        for (k, b) in self.bars.iter().enumerate() {
            let key = |name: &str| format!("bars[{k}].{name}");
            if !b.z_mm.is_finite() {
                return Err(invalid(&key("z_mm"), b.z_mm, "a finite position, mm"));
            }
            if let Some(h) = b.height_mm
                && !h.is_finite()
            {
                return Err(invalid(&key("height_mm"), h, "a finite height, mm"));
            }
            if let Some(r) = b.radius_mm {
                positive(&key("radius_mm"), r)?;
            }
            if let Some(mu) = b.friction {
                closed(&key("friction"), mu, 0.0, 2.0, "a friction coefficient")?;
            }
        }
        for &h in &self.setup.heights_mm {
            let line = self.line(h).expect("bars");
            line.check().map_err(|e| {
                let bar = match &e {
                    crate::geometry::line::LineError::Overlap { b, .. } => Some(*b),
                    crate::geometry::line::LineError::Radius { bar, .. }
                    | crate::geometry::line::LineError::Outside { bar, .. }
                    | crate::geometry::line::LineError::Order { bar, .. }
                    | crate::geometry::line::LineError::Misses { bar, .. } => Some(*bar),
                    crate::geometry::line::LineError::Empty => None,
                };
                let key = bar.map_or("bars".to_string(), |k| format!("bars[{k}]"));
                let keys = bar.map_or(String::new(), |k| {
                    let b = &self.bars[k];
                    format!(
                        "z_mm = {}, height_mm = {}, radius_mm = {}, side = \"{}\"",
                        b.z_mm,
                        b.height_mm.unwrap_or(h),
                        b.radius_mm.unwrap_or(self.setup.bar_radius_mm),
                        b.side.side().name()
                    )
                });
                invalid(&key, format!("{{{keys}}}"), &format!("at h = {h} mm: {e}"))
            })?;
            let wraps = line.bare().wraps();
            if wraps.iter().all(|&w| w < 1e-6) {
                return Err(invalid(
                    "bars",
                    &value,
                    &format!(
                        "at h = {h} mm the taut tow runs straight past every bar (wraps {:?}°): a line must wrap the tow round at least one bar",
                        wraps.iter().map(|w| w.to_degrees()).collect::<Vec<_>>()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_chains(&self) -> Result<(), CaseError> {
        let (m, c) = (&self.model, &self.chains);
        if m.kind != ModelKind::Chains {
            if !c.is_default() {
                return Err(invalid(
                    "model.kind",
                    "\"tow2d\"",
                    "\"chains\" for a case with a [chains] table (or drop the table)",
                ));
            }
            return Ok(());
        }
        for (key, value) in [
            ("model.rolling_friction", m.rolling_friction),
            ("model.wall_friction", m.wall_friction),
        ] {
            if value != 0.0 {
                return Err(invalid(
                    key,
                    value,
                    "0 with model.kind = \"chains\" (the chain model's capsules do not turn, so they have no rolling resistance; it has no thesis wall friction: model.friction and model.bar_friction are its Cundall–Strack friction between capsules and on the bar)",
                ));
            }
        }
        let p = &self.protocol;
        if p.cycles > 0 && !(m.bar_friction > 0.0 && p.slide_speed_mm_per_s > 0.0) {
            return Err(invalid(
                "protocol.cycles",
                p.cycles,
                "0 with model.kind = \"chains\" unless model.bar_friction > 0 and protocol.slide_speed_mm_per_s > 0 (a pull slides the tow over the bar at that speed against the bar's friction)",
            ));
        }
        if p.amplitude != ProtocolKeys::default().amplitude {
            return Err(invalid(
                "protocol.amplitude",
                p.amplitude,
                "unset with model.kind = \"chains\" (a pull slides the tow at protocol.slide_speed_mm_per_s; the pulled side carries the bar friction's capstan tension, not a set weight)",
            ));
        }
        if p.slide_speed_mm_per_s > 0.0 && self.bar_frictions().iter().all(|&mu| mu == 0.0) {
            return Err(invalid(
                "protocol.slide_speed_mm_per_s",
                p.slide_speed_mm_per_s,
                "0 with model.kind = \"chains\" unless model.bar_friction > 0 (the sliding bar acts through its friction)",
            ));
        }
        if c.tension == ChainTension::Elastic && m.tension != TensionKind::Strain {
            return Err(invalid(
                "chains.tension",
                "\"elastic\"",
                "\"uniform\" with model.tension = \"constant\" (elastic segments are the strain model's)",
            ));
        }
        if self.solver.method == MethodRequest::Damped {
            return Err(invalid(
                "solver.method",
                "\"damped\"",
                "\"fire\" or \"auto\" with model.kind = \"chains\" (the chains relax by FIRE)",
            ));
        }
        if m.clamp == ClampKind::Twisted {
            if c.start != ChainStart::Bundle {
                return Err(invalid(
                    "chains.start",
                    "\"tow2d\"",
                    "\"bundle\" with model.kind = \"chains\" and model.clamp = \"twisted\" (the chains lay the twist into the round bundle as helices; the 2D start's twist is a clamp rotation, not a helix)",
                ));
            }
            if c.contacts != ChainContacts::Everywhere {
                return Err(invalid(
                    "chains.contacts",
                    "\"wrap\"",
                    "\"everywhere\" with model.kind = \"chains\" and model.clamp = \"twisted\" (only contacts along the whole free length keep the helices from passing through each other)",
                ));
            }
        }
        let zc = self.setup.clamp_distance_mm;
        closed(
            "chains.fine_segment_mm",
            c.fine_segment_mm,
            0.001,
            10.0,
            "a segment length, mm,",
        )?;
        closed(
            "chains.coarse_segment_mm",
            c.coarse_segment_mm,
            c.fine_segment_mm,
            0.25 * zc,
            "a segment length from chains.fine_segment_mm to a quarter of setup.clamp_distance_mm, mm,",
        )?;
        closed("chains.growth", c.growth, 1.0, 2.0, "a length ratio")?;
        closed(
            "chains.fine_margin_mm",
            c.fine_margin_mm,
            0.0,
            zc,
            "a length, mm,",
        )?;
        closed(
            "chains.contact_margin_mm",
            c.contact_margin_mm,
            0.0,
            zc,
            "a length, mm,",
        )?;
        closed("chains.spacing", c.spacing, 1e-3, 1e4, "a stiffness factor")?;
        if !(1..=MAX_QUADRATURE).contains(&c.quadrature) {
            return Err(invalid(
                "chains.quadrature",
                c.quadrature,
                &format!("points per segment, 1 … {MAX_QUADRATURE}"),
            ));
        }
        for (k, &z) in c.sections_mm.iter().enumerate() {
            if !(z.is_finite() && z.abs() < self.setup.clamp_distance_mm) {
                return Err(invalid(
                    &format!("chains.sections_mm[{k}]"),
                    z,
                    &format!(
                        "a plane between the side bars, |z| < setup.clamp_distance_mm = {} mm",
                        self.setup.clamp_distance_mm
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The checks on what follows from the keys together: the particle
    /// radius and masses, the tension and the largest expected contact
    /// force, the stiffness and time step derived from them
    /// ([`crate::numerics::Numerics`], as [`crate::simulation::Simulation`]
    /// derives them), the steps one period of the slow lateral tension mode
    /// takes, the virtual damping's stability and the strain model's
    /// strain. Each must be finite and inside a range far wider than any
    /// physical tow but narrow enough that the solver's products and
    /// squares stay finite; else the case is refused before anything runs.
    fn validate_derived(&self) -> Result<(), CaseError> {
        use rand::SeedableRng;
        let spec = self.spec();
        let s = &self.setup;
        let t = &self.tow;
        let v = &self.solver;
        let n = spec.particles;
        let keys = |pairs: &[(&str, String)]| -> String {
            pairs
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let in_range = |x: Real| x.is_finite() && (SCALE_MIN..=SCALE_MAX).contains(&x);
        let out_of_range =
            |quantity: &str, value: Real, unit: &str, from: String| CaseError::Derived {
                quantity: quantity.into(),
                value: format!("{} {unit}", approx(value)),
                from,
                allowed: format!(
                    "it must be finite and between {} and {} {unit}; change these keys",
                    num(SCALE_MIN),
                    num(SCALE_MAX)
                ),
            };
        let size_keys = || {
            keys(&[
                ("tow.diameter_um", num(t.diameter_um)),
                ("tow.filaments", t.filaments.to_string()),
                ("model.particles", n.to_string()),
            ])
        };
        let radius = spec.material.particle_radius(n);
        if !in_range(radius) {
            return Err(out_of_range("particle radius a", radius, "m", size_keys()));
        }
        // The radii and masses exactly as the simulation draws them.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
        let radii = spec.distribution.draw(n, radius, &mut rng);
        let masses: Vec<Real> = radii
            .iter()
            .map(|a| spec.material.density * std::f64::consts::PI * a * a * spec.solver.mass_scale)
            .collect();
        let min_mass = masses.iter().cloned().fold(Real::INFINITY, Real::min);
        let max_mass = masses.iter().cloned().fold(0.0, Real::max);
        let mass_keys = || {
            keys(&[
                ("tow.density_g_cm3", num(t.density_g_cm3)),
                ("tow.diameter_um", num(t.diameter_um)),
                ("tow.filaments", t.filaments.to_string()),
                ("model.particles", n.to_string()),
            ])
        };
        for m in [min_mass, max_mass] {
            if !in_range(m) {
                return Err(out_of_range("particle mass m", m, "kg/m", mass_keys()));
            }
        }
        // The bundle must fit between the clamps.
        let bundle = (radii.iter().map(|a| a * a).sum::<Real>() / 0.9069).sqrt();
        if bundle.is_nan() || bundle >= spec.clamp_distance {
            return Err(CaseError::Derived {
                quantity: "radius of the tow's bundle".into(),
                value: format!("{} mm", approx(bundle / MM)),
                from: format!(
                    "{}, {}",
                    size_keys(),
                    keys(&[("setup.clamp_distance_mm", num(s.clamp_distance_mm))])
                ),
                allowed: "it must be smaller than the clamp distance".into(),
            });
        }
        let total_tension = spec.weight * crate::math::G;
        if !in_range(total_tension) {
            return Err(out_of_range(
                "total tension T",
                total_tension,
                "N",
                keys(&[("setup.weight_g", num(s.weight_g))]),
            ));
        }
        // The largest expected contact force, as the simulation takes it.
        let mean_radius = radii.iter().sum::<Real>() / n as Real;
        let tow_area = radii
            .iter()
            .map(|a| std::f64::consts::PI * a * a)
            .sum::<Real>()
            / 0.9069;
        let mut heights = spec.heights.clone();
        heights.push(spec.solver.settle_height);
        let mut load: Real = 0.0;
        let mut free_lengths = Vec::with_capacity(heights.len());
        for &h in &heights {
            let g = BarGeometry::new(spec.clamp_distance, spec.bar_radius, h)
                .map_err(|e| invalid("setup.heights_mm", h / MM, &format!("{e}")))?;
            let normal_load = 2.0 * total_tension * h / g.free_length;
            let width = crate::wilson::spread_width(tow_area, h);
            load = load.max(crate::numerics::expected_contact_force(
                normal_load,
                width,
                mean_radius,
            ));
            free_lengths.push((h, g.free_length));
        }
        let load_keys = || {
            keys(&[
                ("setup.weight_g", num(s.weight_g)),
                ("setup.clamp_distance_mm", num(s.clamp_distance_mm)),
                ("setup.heights_mm", format!("{:?}", s.heights_mm)),
            ])
        };
        if !in_range(load) {
            return Err(out_of_range(
                "largest expected contact force",
                load,
                "N",
                load_keys(),
            ));
        }
        let numerics =
            crate::numerics::Numerics::new(&spec.solver.numerics, mean_radius, &masses, load);
        let stiffness_keys = || match v.stiffness_n_per_m {
            Some(k) => keys(&[("solver.stiffness_n_per_m", num(k))]),
            None => keys(&[
                ("setup.weight_g", num(s.weight_g)),
                ("solver.max_overlap", num(v.max_overlap)),
                ("tow.diameter_um", num(t.diameter_um)),
            ]),
        };
        if !in_range(numerics.stiffness) {
            return Err(out_of_range(
                "contact stiffness k",
                numerics.stiffness,
                "N/m",
                stiffness_keys(),
            ));
        }
        let step_keys = || {
            format!(
                "{}, {}",
                stiffness_keys(),
                keys(&[
                    ("tow.density_g_cm3", num(t.density_g_cm3)),
                    ("solver.time_step_fraction", num(v.time_step_fraction)),
                ])
            )
        };
        if numerics.contact_time.is_nan() {
            // The dashpot is set for the mean pair: a pair much lighter is
            // overdamped and has no contact time to take the step from.
            return Err(CaseError::Derived {
                quantity: "contact time of the lightest pair".into(),
                value: format!(
                    "NaN s (overdamped: its mass is {} of the mean)",
                    approx(min_mass / numerics.mean_mass)
                ),
                from: keys(&[
                    (
                        "tow.distribution",
                        format!("{:?}", t.distribution).to_lowercase(),
                    ),
                    if t.distribution == DistributionKind::Bidisperse {
                        ("tow.size_ratio", num(t.size_ratio))
                    } else {
                        ("tow.diameter_sd_um", num(t.diameter_sd_um))
                    },
                    ("solver.restitution", num(v.restitution)),
                ]),
                allowed: format!(
                    "the lightest particle must weigh more than ζ² = {} of the mean (ζ the damping ratio of solver.restitution): narrow the size distribution or raise solver.restitution",
                    approx(
                        crate::force::contact::damping_ratio_for_restitution(v.restitution).powi(2)
                    )
                ),
            });
        }
        if !(in_range(numerics.contact_time) && in_range(numerics.time_step)) {
            return Err(out_of_range(
                "time step Δt",
                numerics.time_step,
                "s",
                step_keys(),
            ));
        }
        // The slow mode: a particle's lateral motion in the tension field,
        // stiffness k_t = 2 T_i / d; its period in time steps.
        let mean_tension = total_tension / n as Real;
        let steps = |d: Real| {
            let k_t = 2.0 * mean_tension / d;
            2.0 * std::f64::consts::PI * (numerics.mean_mass / k_t).sqrt() / numerics.time_step
        };
        for &(_, d) in &free_lengths {
            let period = steps(d);
            let allowed = if !period.is_finite() || period > MAX_STEPS_PER_PERIOD {
                Some(format!(
                    "at most {} steps (the run could never settle); soften the contacts or raise the time step",
                    num(MAX_STEPS_PER_PERIOD)
                ))
            } else if period < MIN_STEPS_PER_PERIOD {
                Some(format!(
                    "at least {} steps (the time step must resolve it); stiffen the contacts",
                    num(MIN_STEPS_PER_PERIOD)
                ))
            } else {
                None
            };
            if let Some(allowed) = allowed {
                return Err(CaseError::Derived {
                    quantity: "period of the lateral tension mode".into(),
                    value: format!("{} time steps", approx(period)),
                    from: format!(
                        "{}, {}",
                        step_keys(),
                        keys(&[
                            ("setup.weight_g", num(s.weight_g)),
                            ("setup.clamp_distance_mm", num(s.clamp_distance_mm)),
                        ])
                    ),
                    allowed,
                });
            }
        }
        // Explicit virtual damping is stable while b Δt / m stays below 1.
        for (key, ratio, at) in [
            (
                "solver.virtual_damping",
                v.virtual_damping,
                &free_lengths[..free_lengths.len() - 1],
            ),
            (
                "solver.settle_virtual_damping",
                v.settle_virtual_damping,
                &free_lengths[free_lengths.len() - 1..],
            ),
        ] {
            for &(h, d) in at {
                let b = numerics.virtual_damping(ratio, mean_tension, d);
                let per_step = b * numerics.time_step / min_mass;
                if !(per_step.is_finite() && per_step <= 1.0) {
                    return Err(CaseError::Derived {
                        quantity: "virtual damping per time step b Δt / m".into(),
                        value: approx(per_step),
                        from: format!("{key} = {} at h = {} mm", num(ratio), num(h / MM)),
                        allowed: format!(
                            "at most 1 (explicit damping beyond that is unstable): {key} at most {}",
                            approx(ratio / per_step)
                        ),
                    });
                }
            }
        }
        // The strain model: the mean filament strain T / (E Σ A_i) stays
        // below 100 % (the model is linear elastic about the straight tow).
        if spec.tension == TensionKind::Strain {
            let strain = total_tension
                / (spec.material.modulus
                    * radii
                        .iter()
                        .map(|a| std::f64::consts::PI * a * a)
                        .sum::<Real>());
            if !(strain.is_finite() && strain < 1.0) {
                return Err(CaseError::Derived {
                    quantity: "mean filament strain T / (E A)".into(),
                    value: approx(strain),
                    from: keys(&[
                        ("setup.weight_g", num(s.weight_g)),
                        ("tow.modulus_gpa", num(t.modulus_gpa)),
                    ]),
                    allowed:
                        "below 1 (a filament stretched to twice its length is no carbon fibre)"
                            .into(),
                });
            }
            // The lateral stiffness of the stretched filaments, 4 β² E A_i /
            // (L_0 + L_e) at the highest height, must not exceed the contact
            // stiffness that the time step resolves.
            let h = spec
                .heights
                .iter()
                .cloned()
                .fold(spec.solver.settle_height, Real::max);
            let g = BarGeometry::new(spec.clamp_distance, spec.bar_radius, h)
                .map_err(|e| invalid("setup.heights_mm", h / MM, &format!("{e}")))?;
            let largest = radii.iter().cloned().fold(0.0, Real::max);
            let reference = 2.0 * (g.free_length + g.beta * spec.bar_radius);
            let k_strain = 4.0
                * g.beta
                * g.beta
                * spec.material.modulus
                * std::f64::consts::PI
                * largest
                * largest
                / (reference + spec.extra_length);
            if !(k_strain.is_finite() && k_strain <= numerics.stiffness) {
                return Err(CaseError::Derived {
                    quantity: "lateral stiffness of the stretched filaments".into(),
                    value: format!("{} N/m", approx(k_strain)),
                    from: format!(
                        "{}, {}",
                        keys(&[
                            ("tow.modulus_gpa", num(t.modulus_gpa)),
                            ("model.extra_length_mm", num(self.model.extra_length_mm)),
                            ("setup.heights_mm", format!("{:?}", s.heights_mm)),
                        ]),
                        stiffness_keys()
                    ),
                    allowed: format!(
                        "at most the contact stiffness k = {} N/m, which the time step resolves",
                        approx(numerics.stiffness)
                    ),
                });
            }
        }
        Ok(())
    }

    /// The twist angle φ of a twisted clamp, degrees: `twist_deg`, or
    /// 360° · t · z_c from `twist_per_m` (thesis table 4.3).
    pub fn twist_angle_deg(&self) -> Real {
        match (self.model.twist_deg, self.model.twist_per_m) {
            (Some(phi), _) => phi,
            (None, Some(t)) => 360.0 * t * self.setup.clamp_distance_mm * MM,
            (None, None) => 0.0,
        }
    }

    /// The twist rate t of a twisted clamp, turns per metre: `twist_per_m`,
    /// or φ / (360° z_c) from `twist_deg`; 0 for the other clamps.
    pub fn twist_rate_per_m(&self) -> Real {
        match (
            self.model.clamp,
            self.model.twist_per_m,
            self.model.twist_deg,
        ) {
            (ClampKind::Twisted, Some(t), _) => t,
            (ClampKind::Twisted, None, Some(phi)) => {
                phi / (360.0 * self.setup.clamp_distance_mm * MM)
            }
            _ => 0.0,
        }
    }

    /// The clamp model with its parameters.
    pub fn clamp_model(&self) -> ClampModel {
        match self.model.clamp {
            ClampKind::Point => ClampModel::Point,
            ClampKind::Bundle => ClampModel::Bundle,
            ClampKind::Randomized => ClampModel::Randomized,
            ClampKind::Twisted => ClampModel::Twisted {
                angle: self.twist_angle_deg().to_radians(),
            },
        }
    }

    /// The relaxer this case runs with and why (`solver.method`, docs/model.md §6).
    pub fn solver_choice(&self) -> Choice {
        crate::solver::choice::choose(
            self.solver.method,
            &Features {
                cohesion: self.model.cohesion,
                wall_friction: self.model.wall_friction,
                friction: self.model.friction.max(self.model.bar_friction),
                rolling_friction: self.model.rolling_friction,
                polydisperse: self.distribution() != SizeDistribution::Monodisperse,
                particles: self.model.particles,
                fire_finish: self.solver.fire_finish,
                coarse_gain: self.solver.fire_coarse_gain,
            },
        )
    }

    /// The size distribution, relative to the mean radius.
    pub fn distribution(&self) -> SizeDistribution {
        let t = &self.tow;
        match t.distribution {
            DistributionKind::Monodisperse => SizeDistribution::Monodisperse,
            DistributionKind::Normal => SizeDistribution::Normal {
                sd: t.diameter_sd_um / t.diameter_um,
            },
            DistributionKind::Bidisperse => SizeDistribution::Bidisperse {
                size_ratio: t.size_ratio,
                small_fraction: t.small_fraction,
            },
            DistributionKind::EquivalentBidisperse => {
                let (size_ratio, small_fraction) =
                    RadiusMoments::of_normal(1.0, t.diameter_sd_um / t.diameter_um)
                        .equivalent_bidisperse();
                SizeDistribution::Bidisperse {
                    size_ratio,
                    small_fraction,
                }
            }
        }
    }

    /// The run in SI units.
    pub fn spec(&self) -> SimulationSpec {
        let t = &self.tow;
        let v = &self.solver;
        SimulationSpec {
            material: TowMaterial {
                filaments: t.filaments,
                filament_radius: 0.5 * t.diameter_um * UM,
                modulus: t.modulus_gpa * 1e9,
                strength: t.strength_mpa * 1e6,
                cross_section: t.cross_section_mm2 * MM * MM,
                density: t.density_g_cm3 * 1e3,
            },
            clamp_distance: self.setup.clamp_distance_mm * MM,
            bar_radius: self.setup.bar_radius_mm * MM,
            heights: self.setup.heights_mm.iter().map(|h| h * MM).collect(),
            weight: self.setup.weight_g * 1e-3,
            particles: self.model.particles,
            seed: self.model.seed,
            bundle_jitter: self.model.bundle_jitter.unwrap_or(0.0),
            cycles: crate::simulation::Cycles {
                count: self.protocol.cycles,
                amplitude: self.protocol.amplitude,
                left_first: self.protocol.first == Side::Left,
            },
            tension: self.model.tension,
            extra_length: self.model.extra_length_mm * MM,
            clamp: self.clamp_model(),
            distribution: self.distribution(),
            cohesion: self.model.cohesion,
            wall_friction: self.model.wall_friction,
            friction: crate::simulation::FrictionSpec {
                filaments: self.model.friction,
                bar: self.model.bar_friction,
                rolling: self.model.rolling_friction,
                stiffness_ratio: self.model.tangential_stiffness_ratio,
                damping_ratio: self.model.tangential_damping_ratio,
                slide_speed: self.protocol.slide_speed_mm_per_s * MM,
            },
            solver: SolverSpec {
                choice: self.solver_choice(),
                numerics: NumericsInput {
                    max_overlap: v.max_overlap,
                    stiffness: v.stiffness_n_per_m,
                    restitution: v.restitution,
                    time_step_fraction: v.time_step_fraction,
                },
                virtual_damping: v.virtual_damping,
                settle_height: v.settle_height_mm * MM,
                settle_virtual_damping: v.settle_virtual_damping,
                energy_tolerance: v.energy_tolerance,
                energy_window: v.energy_window,
                force_tolerance: v.force_tolerance,
                fire_max_time_step: v.fire_max_time_step,
                fire_soft_start: v.fire_soft_start,
                fire_matched_stage: v.fire_matched_stage,
                fire_coarse_gain: v.fire_coarse_gain,
                fire_finish: v.fire_finish,
                max_steps: v.max_steps,
                skin: v.skin,
                mass_scale: 1.0,
                history_every: if self.output.history {
                    self.output.history_every
                } else {
                    0
                },
                guard_every: 256,
            },
        }
    }
}

/// The most particles a case may have (the derived checks draw every
/// radius, and a run holds some 20 arrays per particle).
const MAX_PARTICLES: usize = 10_000_000;

/// The range of every derived scale in SI units (radius, mass, tension,
/// contact force, stiffness, time step): 10^±50, far beyond any tow, yet
/// their squares and products stay well inside f64.
const SCALE_MIN: Real = 1e-50;
const SCALE_MAX: Real = 1e50;

/// One period of the lateral tension mode takes at most this many time
/// steps (the default case takes about 3e5; the default `max_steps` is 2e6).
const MAX_STEPS_PER_PERIOD: Real = 1e9;

/// ... and at least this many (the explicit integration must resolve it).
const MIN_STEPS_PER_PERIOD: Real = 10.0;

/// A derived number for a message: four significant digits.
fn approx(v: Real) -> String {
    if v.is_finite() && v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:.3e}")
    } else if v.is_finite() {
        let decimals = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        let t = format!("{v:.decimals$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    } else {
        format!("{v}")
    }
}

/// A number for a message: plain when moderate, else in exponent form.
fn num(v: Real) -> String {
    if v == 0.0 || (v.is_finite() && (1e-4..1e6).contains(&v.abs())) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

fn positive(key: &str, v: Real) -> Result<(), CaseError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "a positive finite number"))
    }
}

fn non_negative(key: &str, v: Real) -> Result<(), CaseError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(key, v, "a finite number ≥ 0"))
    }
}

/// `v` in the closed range [lo, hi], else an error naming `what` and the range.
fn closed(key: &str, v: Real, lo: Real, hi: Real, what: &str) -> Result<(), CaseError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(key, v, &format!("{what} in [{lo}, {hi}]")))
    }
}

fn fraction_open(key: &str, v: Real, lo: Real, hi: Real, allowed: &str) -> Result<(), CaseError> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(key, v, allowed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_case_parses_and_validates() {
        let c = Case::default_case(&[]).unwrap();
        assert_eq!(c.setup.heights_mm, vec![5.0, 10.0, 20.0, 30.0]);
        assert_eq!(c.model.particles, 500);
    }

    #[test]
    fn auto_picks_the_relaxer_from_the_model_and_one_for_a_whole_sweep() {
        let choice = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Case::default_case(&sets).unwrap().spec().solver.choice
        };
        let plain = choice(&[]);
        assert_eq!(plain.requested, MethodRequest::Auto);
        assert_eq!(plain.method, Method::Fire);
        assert_eq!(choice(&["model.cohesion=4"]).method, Method::Damped);
        assert_eq!(choice(&["model.wall_friction=0.1"]).method, Method::Damped);
        let forced = choice(&["model.cohesion=4", "solver.method=fire"]);
        assert_eq!(forced.method, Method::Fire);
        assert!(forced.warning.unwrap().contains("model.cohesion = 4"));

        // A cohesion sweep from 0 runs every value with damped dynamics.
        let c = Case::default_case(&["sweep={\"model.cohesion\"=[0,1]}".into()]).unwrap();
        let sweep = c.sweep().unwrap().unwrap();
        assert!(sweep.relaxer.unwrap().contains("model.cohesion=1"));
        for v in &sweep.variants {
            assert_eq!(
                v.case.spec().solver.choice.method,
                Method::Damped,
                "{}",
                v.label
            );
        }
        // Nothing to unify: FIRE throughout, or an explicit method.
        let c = Case::default_case(&["sweep={\"model.particles\"=[60,80]}".into()]).unwrap();
        assert_eq!(c.sweep().unwrap().unwrap().relaxer, None);
        let c = Case::default_case(&[
            "sweep={\"model.cohesion\"=[0,1]}".into(),
            "solver.method=fire".into(),
        ])
        .unwrap();
        let sweep = c.sweep().unwrap().unwrap();
        assert_eq!(sweep.relaxer, None);
        assert_eq!(sweep.variants[0].case.solver_choice().method, Method::Fire);
    }

    #[test]
    fn set_overrides_any_key() {
        let c = Case::default_case(&[
            "model.particles=1000".into(),
            "setup.heights_mm=[5,10]".into(),
            "solver.method=damped".into(),
            "solver.method=\"fire\"".into(),
            "name=my run".into(),
        ])
        .unwrap();
        assert_eq!(c.model.particles, 1000);
        assert_eq!(c.setup.heights_mm, vec![5.0, 10.0]);
        assert_eq!(c.solver.method, MethodRequest::Fire);
        assert_eq!(c.name, "my run");
    }

    #[test]
    fn a_sweep_makes_one_validated_case_per_value() {
        let text = format!("{DEFAULT_CASE}\n[sweep]\n\"model.cohesion\" = [0, 1.5, 3]\n");
        let case = Case::from_toml(&text, "t", &[]).unwrap();
        let sweep = case.sweep().unwrap().unwrap();
        assert_eq!(sweep.key, "model.cohesion");
        let s: Vec<Real> = sweep
            .variants
            .iter()
            .map(|v| v.case.model.cohesion)
            .collect();
        assert_eq!(s, vec![0.0, 1.5, 3.0]);
        assert_eq!(sweep.variants[1].label, "model.cohesion=1.5");
        assert!(
            sweep
                .variants
                .iter()
                .all(|v| v.case.sweep.is_none() && v.case.setup == case.setup)
        );
        // Nested-table spelling works too, and strings lose their quotes in labels.
        let text =
            format!("{DEFAULT_CASE}\n[sweep.tow]\ndistribution = [\"monodisperse\", \"normal\"]\n");
        let v = Case::from_toml(&text, "t", &[])
            .unwrap()
            .variants()
            .unwrap();
        assert_eq!(v[1].label, "tow.distribution=normal");
        assert_eq!(v[1].case.tow.distribution, DistributionKind::Normal);
        // A bad value is refused up front, naming it.
        let text = format!("{DEFAULT_CASE}\n[sweep]\n\"model.cohesion\" = [0, -1]\n");
        let e = Case::from_toml(&text, "t", &[]).unwrap_err().to_string();
        assert!(
            e.contains("model.cohesion=-1") && e.contains("model.cohesion"),
            "{e}"
        );
        let text =
            format!("{DEFAULT_CASE}\n[sweep]\n\"model.cohesion\" = [0]\n\"model.seed\" = [1]\n");
        assert!(
            Case::from_toml(&text, "t", &[])
                .unwrap_err()
                .to_string()
                .contains("exactly one")
        );
        let text = format!("{DEFAULT_CASE}\n[sweep]\n\"model.nope\" = [0]\n");
        assert!(
            Case::from_toml(&text, "t", &[])
                .unwrap_err()
                .to_string()
                .contains("nope")
        );
    }

    #[test]
    fn field_keys_default_and_validate() {
        let c = Case::default_case(&[]).unwrap();
        assert!(c.output.fields);
        assert_eq!(
            c.output.field_settings(),
            crate::fields::FieldSettings::default()
        );
        let c = Case::default_case(&[
            "output.cg_width_radii=2".into(),
            "output.cg_spacing_radii=0.25".into(),
        ])
        .unwrap();
        assert_eq!(c.output.field_settings().cg_width_radii, 2.0);
        assert_eq!(c.output.field_settings().cg_spacing_radii, 0.25);
        for bad in [
            "output.cg_width_radii=0",
            "output.cg_spacing_radii=1.5",
            "output.voronoi_reach_radii=0.5",
        ] {
            let e = Case::default_case(&[bad.into()]).unwrap_err().to_string();
            let key = bad.split('=').next().unwrap();
            assert!(e.contains(key), "{bad}: {e}");
        }
    }

    /// The friction keys: each bad value is refused by its key with what
    /// is allowed; the two bar laws and the sliding bar with the thesis's
    /// law are refused together.
    #[test]
    fn friction_keys_are_checked() {
        let c = Case::default_case(&[
            "model.friction=0.2".into(),
            "model.bar_friction=0.3".into(),
            "protocol.slide_speed_mm_per_s=100".into(),
        ])
        .unwrap();
        let f = c.spec().friction;
        assert_eq!((f.filaments, f.bar, f.rolling), (0.2, 0.3, 0.0));
        assert!((f.slide_speed - 0.1).abs() < 1e-15 && f.turns());
        assert!((f.stiffness_ratio - 2.0 / 7.0).abs() < 1e-15 && f.damping_ratio == 0.5);
        for (bad, allowed) in [
            (
                vec!["model.friction=-0.1"],
                "a friction coefficient in [0, 10]",
            ),
            (
                vec!["model.rolling_friction=nan"],
                "a friction coefficient in [0, 10]",
            ),
            (
                vec!["model.tangential_stiffness_ratio=0"],
                "k_t/k_n in (0, 1]",
            ),
            (
                vec!["model.tangential_damping_ratio=2"],
                "γ_t/γ_n in [0, 1]",
            ),
            (
                vec!["model.bar_friction=0.2", "model.wall_friction=0.1"],
                "the bar has one friction law",
            ),
            (vec!["protocol.slide_speed_mm_per_s=-1"], "(0: static)"),
            (
                vec![
                    "protocol.slide_speed_mm_per_s=10",
                    "model.wall_friction=0.1",
                ],
                "needs model.bar_friction",
            ),
        ] {
            let sets: Vec<String> = bad.iter().map(|s| s.to_string()).collect();
            let e = Case::default_case(&sets).unwrap_err().to_string();
            let key = bad[0].split('=').next().unwrap();
            assert!(e.contains(key) && e.contains(allowed), "{bad:?}: {e}");
        }
    }

    #[test]
    fn output_keys_are_checked() {
        let c = Case::default_case(&["output.color_by=contacts".into()]).unwrap();
        assert_eq!(c.output.colour_by, "contacts");
        assert!(c.output.formats().svg && c.output.formats().png);
        let c = Case::default_case(&["output.colour_by=tension_n".into()]).unwrap();
        assert_eq!(c.output.colour_by, "tension_n");
        let e = Case::default_case(&["output.colour_by=stress".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("output.colour_by") && e.contains("contacts"),
            "{e}"
        );
        let e = Case::default_case(&["output.plot_formats=[]".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("output.plot_formats"), "{e}");
        // No pictures: an empty format list is fine.
        Case::default_case(&["output.plots=false".into(), "output.plot_formats=[]".into()])
            .unwrap();
    }

    /// The chain model's keys: the defaults, each bad value refused by its
    /// key with what is allowed, a [chains] table without the chain model,
    /// and the keys of physics the chains do not have.
    #[test]
    fn chain_keys_are_checked() {
        let c = Case::default_case(&["model.kind=chains".into()]).unwrap();
        assert_eq!(c.model.kind, ModelKind::Chains);
        assert_eq!(c.chains, ChainKeys::default());
        // Friction between capsules and on the bar is theirs, and the
        // sizing's cohesion.
        let sets = [
            "model.kind=chains",
            "model.friction=0.2",
            "model.bar_friction=0.2",
            "model.cohesion=4",
        ];
        Case::default_case(&sets.map(String::from)).unwrap();
        // So is the sliding bar, over elastic segments.
        let sets = [
            "model.kind=chains",
            "model.tension=strain",
            "chains.tension=elastic",
            "chains.spacing=30",
            "model.bar_friction=0.2",
            "protocol.slide_speed_mm_per_s=100",
            "protocol.cycles=2",
            "protocol.first=right",
        ];
        let c = Case::default_case(&sets.map(String::from)).unwrap();
        assert_eq!(c.protocol.cycles, 2);
        assert_eq!(c.chains.tension, ChainTension::Elastic);
        assert_eq!(c.chains.spacing, 30.0);
        // The copy of a plain case names neither.
        let plain = toml::to_string(&Case::default_case(&[]).unwrap()).unwrap();
        assert!(!plain.contains("kind") && !plain.contains("[chains]"));
        let copy = toml::to_string(
            &Case::default_case(&[
                "model.kind=chains".into(),
                "chains.sections_mm=[5.0]".into(),
            ])
            .unwrap(),
        )
        .unwrap();
        assert!(
            copy.contains("kind = \"chains\"") && copy.contains("[chains]"),
            "{copy}"
        );
        for (bad, allowed) in [
            ("chains.fine_segment_mm=0", "[0.001, 10]"),
            (
                "chains.coarse_segment_mm=0.01",
                "from chains.fine_segment_mm",
            ),
            ("chains.growth=3", "a length ratio in [1, 2]"),
            ("chains.fine_margin_mm=-1", "a length"),
            ("chains.contact_margin_mm=nan", "a length"),
            ("chains.quadrature=0", "1 … 8"),
            (
                "chains.sections_mm=[1, 100]",
                "|z| < setup.clamp_distance_mm",
            ),
            ("model.rolling_friction=0.1", "no rolling resistance"),
            (
                "chains.tension=elastic",
                "with model.tension = \"constant\"",
            ),
            (
                "protocol.cycles=1",
                "model.bar_friction > 0 and protocol.slide_speed_mm_per_s > 0",
            ),
            ("protocol.amplitude=0.3", "capstan tension"),
            (
                "protocol.slide_speed_mm_per_s=100",
                "model.bar_friction > 0",
            ),
            ("chains.spacing=0", "a stiffness factor"),
            ("solver.method=damped", "relax by FIRE"),
        ] {
            let sets = vec!["model.kind=chains".to_string(), bad.to_string()];
            let e = Case::default_case(&sets).unwrap_err().to_string();
            let key = bad.split('=').next().unwrap();
            let key = key.strip_suffix("_mm").unwrap_or(key);
            assert!(e.contains(key) && e.contains(allowed), "{bad}: {e}");
        }
        for bad in [
            "chains.start=middle",
            "chains.bending=rod",
            "chains.fire_mixing=fast",
            "chains.tension=stretchy",
            "chains.segments=5",
        ] {
            let sets = vec!["model.kind=chains".to_string(), bad.to_string()];
            let e = Case::default_case(&sets).unwrap_err().to_string();
            let value = bad
                .split(['=', '.'])
                .nth(if bad.ends_with("=5") { 1 } else { 2 });
            assert!(e.contains(value.unwrap()), "{bad}: {e}");
        }
        let e = Case::default_case(&["chains.quadrature=3".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("model.kind") && e.contains("[chains]"), "{e}");
        // A twisted tow of chains: helices laid into the bundle, kept by
        // contacts everywhere; its rate from either key.
        let twisted = |extra: &[&str]| {
            let sets: Vec<String> = [
                "model.kind=chains",
                "model.clamp=twisted",
                "chains.start=bundle",
                "chains.contacts=everywhere",
            ]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
            Case::default_case(&sets)
        };
        let c = twisted(&["model.twist_per_m=30.4"]).unwrap();
        assert_eq!(c.twist_rate_per_m(), 30.4);
        let c = twisted(&["model.twist_deg=360"]).unwrap();
        assert!((c.twist_rate_per_m() * c.setup.clamp_distance_mm * MM - 1.0).abs() < 1e-12);
        assert_eq!(Case::default_case(&[]).unwrap().twist_rate_per_m(), 0.0);
        for (bad, key, allowed) in [
            ("chains.start=tow2d", "chains.start", "not a helix"),
            (
                "chains.contacts=wrap",
                "chains.contacts",
                "whole free length",
            ),
        ] {
            let mut sets: Vec<String> = [
                "model.kind=chains",
                "model.clamp=twisted",
                "model.twist_per_m=10.1",
                "chains.start=bundle",
                "chains.contacts=everywhere",
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            sets.push(bad.to_string());
            let e = Case::default_case(&sets).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains(allowed), "{bad}: {e}");
        }
    }

    /// A line of bars: its bars from the keys (radius and height from the
    /// setup where unset), and every bad line refused naming the bar.
    #[test]
    fn a_line_of_bars_is_read_and_every_bad_one_is_refused_naming_its_bar() {
        let line_case = |bars: &str, extra: &[&str]| {
            let mut sets: Vec<String> = [
                "model.kind=chains",
                "chains.start=bundle",
                "chains.contacts=everywhere",
                "setup.heights_mm=[5, 10]",
            ]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
            sets.push(format!("bars={bars}"));
            Case::default_case(&sets)
        };
        let c = line_case(
            "[{z_mm=-30}, {z_mm=0, side=\"above\", height_mm=2, radius_mm=1.5, friction=0.3}, {z_mm=30}]",
            &["model.bar_friction=0.1"],
        )
        .unwrap();
        let line = c.line(10.0).unwrap();
        assert_eq!(line.notches, [[-96.2 * MM, 0.0], [96.2 * MM, 0.0]]);
        let b = &line.bars;
        assert!((b[0].apex() - 10.0 * MM).abs() < 1e-15 && b[0].radius == 3.0 * MM);
        assert!((b[1].apex() - 2.0 * MM).abs() < 1e-15 && (b[1].axis[1] - 3.5 * MM).abs() < 1e-15);
        assert_eq!(c.bar_frictions(), [0.1, 0.3, 0.1]);
        // One bar's key by its index, as --set and a sweep give it.
        let moved = c.with_value("bars.2.z_mm", 40.into(), "test").unwrap();
        assert_eq!((moved.bars[2].z_mm, moved.bars[0].z_mm), (40.0, -30.0));
        let e = c.with_value("bars.3.z_mm", 40.into(), "test").unwrap_err();
        assert!(e.to_string().contains("`bars` has 3 entries"), "{e}");
        assert!(Case::default_case(&[]).unwrap().line(10.0).is_none());
        for (bars, extra, key, allowed) in [
            (
                "[{z_mm=0}]",
                &["model.kind=tow2d", "chains.start=tow2d"][..],
                "model.kind",
                "\"chains\"",
            ),
            (
                "[{z_mm=0}]",
                &["chains.start=tow2d"][..],
                "chains.start",
                "\"bundle\"",
            ),
            (
                "[{z_mm=0}]",
                &["chains.contacts=wrap"][..],
                "chains.contacts",
                "\"everywhere\"",
            ),
            (
                "[{z_mm=0, radius_mm=-1}]",
                &[][..],
                "bars[0].radius_mm",
                "positive",
            ),
            (
                "[{z_mm=0, friction=3}]",
                &[][..],
                "bars[0].friction",
                "friction",
            ),
            (
                "[{z_mm=95}]",
                &[][..],
                "bars[0]",
                "wholly between the notches",
            ),
            ("[{z_mm=10}, {z_mm=-10}]", &[][..], "bars[1]", "order"),
            ("[{z_mm=0}, {z_mm=4}]", &[][..], "bars[1]", "overlap"),
            (
                "[{z_mm=0, side=\"above\"}]",
                &[][..],
                "bars[0]",
                "misses the tow",
            ),
            (
                "[{z_mm=-30}, {z_mm=0, height_mm=1}, {z_mm=30}]",
                &[][..],
                "bars[1]",
                "at h = 5 mm",
            ),
            (
                "[{z_mm=0, height_mm=0}]",
                &[][..],
                "bars",
                "straight past every bar",
            ),
            (
                "[{z_mm=0, hieght_mm=4}]",
                &[][..],
                "hieght_mm",
                "unknown field",
            ),
            ("[{z_mm=0, side=\"left\"}]", &[][..], "side", "below"),
        ] {
            let e = line_case(bars, extra).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains(allowed), "{bars}: {e}");
        }
    }

    #[test]
    fn unknown_keys_are_errors() {
        let e = Case::default_case(&["model.partcles=10".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("partcles"), "{e}");
        let e = Case::default_case(&["bogus.key=1".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
