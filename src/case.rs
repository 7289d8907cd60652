//! The case file (TOML): schema, defaults, `--set` overrides, validation in
//! one place, and the conversion to a [`SimulationSpec`] in SI units.
//! Every key is documented in `docs/case-file.md`.

use serde::{Deserialize, Serialize};

use crate::force::tension::ClampModel;
use crate::geometry::BarGeometry;
use crate::math::{MM, Real, UM};
use crate::numerics::NumericsInput;
use crate::simulation::{Method, SimulationSpec, SolverSpec, TensionKind};
use crate::tow::TowMaterial;

/// The built-in default case: the simplified model at z_c = 96.2 mm.
pub const DEFAULT_CASE: &str = include_str!("../cases/default.toml");

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    #[serde(default = "default_name")]
    pub name: String,
    pub setup: Setup,
    #[serde(default)]
    pub tow: Tow,
    #[serde(default)]
    pub model: Model,
    #[serde(default)]
    pub solver: Solver,
    #[serde(default)]
    pub output: Output,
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

/// `[tow]`: filament material; defaults are Toray T300 3k (MODEL.md §1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tow {
    pub filaments: u64,
    pub diameter_um: Real,
    pub modulus_gpa: Real,
    pub strength_mpa: Real,
    pub cross_section_mm2: Real,
    pub density_g_cm3: Real,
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
        }
    }
}

/// `[model]`: which physics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Model {
    pub particles: usize,
    pub tension: TensionKind,
    pub clamp: ClampModel,
    pub seed: u64,
}

impl Default for Model {
    fn default() -> Self {
        Self {
            particles: 500,
            tension: TensionKind::Constant,
            clamp: ClampModel::Point,
            seed: 1,
        }
    }
}

/// `[solver]`: how equilibrium is found (MODEL.md §5–§6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Solver {
    pub method: Method,
    pub max_overlap: Real,
    pub stiffness_n_per_m: Option<Real>,
    pub restitution: Real,
    pub time_step_fraction: Real,
    pub virtual_damping: Real,
    pub settle_height_mm: Real,
    pub settle_virtual_damping: Real,
    pub energy_tolerance: Real,
    pub energy_window: u64,
    pub force_tolerance: Real,
    pub fire_max_time_step: Real,
    pub max_steps: u64,
    pub skin: Real,
}

impl Default for Solver {
    fn default() -> Self {
        Self {
            method: Method::Fire,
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
}

/// A picture format of `output.plot_formats`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlotFormat {
    Svg,
    Png,
}

impl Default for Output {
    fn default() -> Self {
        Self {
            particles: true,
            history: true,
            history_every: 200,
            plots: true,
            plot_formats: vec![PlotFormat::Svg, PlotFormat::Png],
            colour_by: "tension".into(),
            vtk: true,
            report: false,
        }
    }
}

impl Output {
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
    #[error("cannot read case file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("bad --set `{arg}`: {why}")]
    Set { arg: String, why: String },
    #[error("invalid `{key}` = {value}: {allowed}")]
    Invalid {
        key: String,
        value: String,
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
    let parts: Vec<&str> = key.split('.').collect();
    let mut here = table;
    for part in &parts[..parts.len() - 1] {
        let entry = here
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        here = entry
            .as_table_mut()
            .ok_or_else(|| err(&format!("`{part}` is not a table")))?;
    }
    here.insert(parts[parts.len() - 1].to_string(), parsed);
    Ok(())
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
        Ok(case)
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
        let m = &self.model;
        if m.particles < 2 {
            return Err(invalid(
                "model.particles",
                m.particles,
                "at least 2 particles",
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
        if self.output.plots && self.output.plot_formats.is_empty() {
            return Err(invalid(
                "output.plot_formats",
                "[]",
                "at least one of \"svg\", \"png\" (or output.plots = false)",
            ));
        }
        let columns = crate::io::particle_columns();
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
        Ok(())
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
            tension: self.model.tension,
            clamp: self.model.clamp,
            solver: SolverSpec {
                method: v.method,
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
                max_steps: v.max_steps,
                skin: v.skin,
                mass_scale: 1.0,
                history_every: if self.output.history {
                    self.output.history_every
                } else {
                    0
                },
            },
        }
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
        assert_eq!(c.solver.method, Method::Fire);
        assert_eq!(c.name, "my run");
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
