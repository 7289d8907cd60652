//! The files a user looks at, written beside the CSVs: per height the
//! cross-section and history pictures and the ParaView files, per run the
//! spread-versus-h picture and the `.pvd` collection. The same functions
//! serve `run` (from the data in memory) and `report DIR` (from the files
//! of a finished run).

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::measurements::Measurement;
use super::table::{HistoryRow, NumTable, resolve_scalar, scalar_names};
use super::{height_dir, vtk, write_atomic};
use crate::plot::colour::ScalarDisplay;
use crate::plot::cross_section::CrossSection;
use crate::plot::history::HistoryPlot;
use crate::plot::spread::{MeasuredPoint, SpreadPlot};
use crate::plot::{Formats, Picture, PlotError, Rendered, render};
use rayon::prelude::*;

/// Names of the picture files (without extension).
pub const CROSS_SECTION: &str = "cross_section";
/// Principal-stress crosses over the pressure map (thesis fig. 4.42–4.45).
pub const PRINCIPAL: &str = "field_principal";
/// The relaxer's history (spread and stopping measure against iteration).
pub const HISTORY: &str = "history";
/// Spread against height, with Wilson's formula and any measurements.
pub const SPREAD: &str = "spread_vs_h";
/// ParaView files.
pub const PARTICLES_VTP: &str = "particles.vtp";
/// ParaView file of the spreader bar.
pub const BAR_VTP: &str = "bar.vtp";
/// ParaView collection of the heights' files.
pub const PVD: &str = "tow.pvd";

/// A file that could not be made or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct OutputError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

pub(crate) fn fail(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

pub(crate) fn write(
    path: &Path,
    bytes: &[u8],
    written: &mut Vec<PathBuf>,
) -> Result<(), OutputError> {
    write_atomic(path, bytes).map_err(|e| fail(path, format!("cannot write: {e}")))?;
    written.push(path.to_path_buf());
    Ok(())
}

/// What every picture of a run needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// The case's name.
    pub case_name: String,
    /// "fire" or "damped".
    pub solver: String,
    /// Number of particles N.
    pub particles: usize,
    /// The solver's stopping tolerance and what it bounds.
    pub tolerance: Option<(f64, &'static str)>,
    /// Tow cross-section A for Wilson, mm².
    pub area_mm2: f64,
    /// Which picture formats are written.
    pub formats: Formats,
    /// Whether pictures are drawn.
    pub plots: bool,
    /// Whether the ParaView files are written.
    pub vtk: bool,
    /// The scalar that colours the cross-section.
    pub colour_by: String,
    /// Draw a field map per Voronoi field when the fields are present.
    pub field_maps: bool,
}

/// The Voronoi fields drawn as maps (`field_<column>.svg/png` per height)
/// when the particle table has them, with their captions.
pub const FIELD_MAPS: [(&str, &str); 5] = [
    ("p_mpa", "pressure P (compression positive)"),
    ("nu", "volume fraction ν of the Voronoi cells"),
    ("sxx_mpa", "stress σ_xx (compression negative)"),
    ("syy_mpa", "stress σ_yy (compression negative)"),
    ("txy_mpa", "shear stress τ_xy"),
];

/// What the pictures of one height show besides the particles.
#[derive(Clone, Debug, PartialEq)]
pub struct HeightInfo {
    /// Height h, mm.
    pub h_mm: f64,
    /// Wrap angle β, degrees.
    pub beta_deg: f64,
    /// Contact length h_p, mm.
    pub contact_length_mm: f64,
    /// Spread w, mm.
    pub spread_mm: f64,
    /// Narrowest window holding 95 % of the disks, mm.
    pub spread95_mm: f64,
    /// Thickness t, mm.
    pub thickness_mm: f64,
    /// Equivalent number of hexagonal layers.
    pub layers: f64,
}

impl RunInfo {
    /// From a run's `summary.json` (its `case` and `protocol`).
    pub fn from_summary(s: &Value) -> Result<Self, String> {
        let case = &s["case"];
        let out = &case["output"];
        let solver = s["protocol"]["solver"]
            .as_str()
            .ok_or("summary.json has no protocol.solver")?
            .to_string();
        let params = &s["protocol"]["parameters"];
        let tolerance = match solver.as_str() {
            "fire" => params["force_tolerance"].as_f64().map(|t| (t, "residual")),
            "damped" => params["energy_tolerance"]
                .as_f64()
                .map(|t| (t, "energy ratio")),
            "damped_then_fire" => params["damped"]["energy_tolerance"]
                .as_f64()
                .map(|t| (t, "energy ratio (then FIRE)")),
            _ => None,
        };
        let formats = match out["plot_formats"].as_array() {
            Some(list) => Formats {
                svg: list.iter().any(|v| v == "svg"),
                png: list.iter().any(|v| v == "png"),
            },
            None => Formats {
                svg: true,
                png: true,
            },
        };
        Ok(Self {
            case_name: case["name"].as_str().unwrap_or("").to_string(),
            solver,
            particles: case["model"]["particles"].as_u64().unwrap_or(0) as usize,
            tolerance,
            area_mm2: case["tow"]["cross_section_mm2"]
                .as_f64()
                .ok_or("summary.json has no case.tow.cross_section_mm2")?,
            formats,
            plots: out["plots"].as_bool().unwrap_or(true),
            vtk: out["vtk"].as_bool().unwrap_or(true),
            colour_by: out["colour_by"].as_str().unwrap_or("tension").to_string(),
            field_maps: out["field_maps"].as_bool().unwrap_or(true),
        })
    }
}

impl HeightInfo {
    /// From one entry of `summary.json`'s `results` (a serialised HeightResult).
    pub fn from_json(r: &Value) -> Result<Self, String> {
        let f = |k: &str| {
            r[k].as_f64()
                .ok_or_else(|| format!("summary.json result lacks `{k}`"))
        };
        Ok(Self {
            h_mm: f("h_mm")?,
            beta_deg: f("beta_deg")?,
            contact_length_mm: f("contact_length_mm")?,
            spread_mm: f("spread_mm")?,
            spread95_mm: f("spread95_mm")?,
            thickness_mm: f("thickness_mm")?,
            layers: f("layers")?,
        })
    }
}

/// The cross-section picture's data from a particle table.
pub fn cross_section(
    t: &NumTable,
    run: &RunInfo,
    h: &HeightInfo,
    origin: &str,
) -> Result<CrossSection, String> {
    cross_section_by(t, &run.colour_by, run, h, origin)
}

/// The cross-section coloured by the scalar `wanted` (a column name, with
/// or without its unit suffix).
pub fn cross_section_by(
    t: &NumTable,
    wanted: &str,
    run: &RunInfo,
    h: &HeightInfo,
    origin: &str,
) -> Result<CrossSection, String> {
    let column = resolve_scalar(&t.names, wanted).ok_or_else(|| {
        format!(
            "{origin}: no per-particle scalar `{}` to colour by (available: {})",
            wanted,
            scalar_names(&t.names).join(", ")
        )
    })?;
    let col = |n: &str| {
        t.require(n, origin)
            .map(<[f64]>::to_vec)
            .map_err(|e| e.to_string())
    };
    Ok(CrossSection {
        x_mm: col("x_mm")?,
        y_mm: col("y_mm")?,
        radius_mm: col("radius_um")?.iter().map(|r| r * 1e-3).collect(),
        values: col(column)?,
        scalar: ScalarDisplay::of(column),
        h_mm: h.h_mm,
        subtitle: format!(
            "{} · solver {} · β = {:.2}° · w95 = {:.4} mm · thickness {:.4} mm ({:.1} layers)",
            run.case_name, run.solver, h.beta_deg, h.spread95_mm, h.thickness_mm, h.layers
        ),
        crosses: None,
    })
}

pub(crate) fn picture(
    dir: &Path,
    stem: &str,
    p: &impl Picture,
    formats: Formats,
    written: &mut Vec<PathBuf>,
) -> Result<(), OutputError> {
    write_picture(dir, stem, render(p, formats), written)
}

/// Write a rendered picture's files `dir/stem.svg` and `.png`.
fn write_picture(
    dir: &Path,
    stem: &str,
    rendered: Result<Rendered, PlotError>,
    written: &mut Vec<PathBuf>,
) -> Result<(), OutputError> {
    let r = rendered.map_err(|e| fail(&dir.join(stem), e))?;
    if let Some(svg) = r.svg {
        write(&dir.join(format!("{stem}.svg")), svg.as_bytes(), written)?;
    }
    if let Some(png) = r.png {
        write(&dir.join(format!("{stem}.png")), &png, written)?;
    }
    Ok(())
}

/// Pictures and ParaView files of one height, in its folder `dir`.
pub fn height_outputs(
    dir: &Path,
    particles: Option<&NumTable>,
    history: Option<&[HistoryRow]>,
    run: &RunInfo,
    h: &HeightInfo,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    let origin = dir.join("particles.csv").display().to_string();
    if let Some(t) = particles {
        if run.plots && run.formats.any() {
            // The cross-section and the field maps, drawn and encoded in
            // parallel (they are independent), written in order.
            let mut maps = vec![(
                CROSS_SECTION.to_string(),
                cross_section(t, run, h, &origin).map_err(|e| fail(dir, e))?,
            )];
            for (column, _) in FIELD_MAPS {
                if run.field_maps && t.get(column).is_some() {
                    let map =
                        cross_section_by(t, column, run, h, &origin).map_err(|e| fail(dir, e))?;
                    maps.push((format!("field_{column}"), map));
                }
            }
            if let (true, Some(s1), Some(s2), Some(angle), Some(p)) = (
                run.field_maps,
                t.get("s1_mpa"),
                t.get("s2_mpa"),
                t.get("angle_deg"),
                t.get("p_mpa"),
            ) {
                let mut map =
                    cross_section_by(t, "p_mpa", run, h, &origin).map_err(|e| fail(dir, e))?;
                map.crosses = Some(
                    (0..p.len())
                        .map(|i| (s1[i] / p[i], s2[i] / p[i], angle[i].to_radians()))
                        .collect(),
                );
                maps.push((PRINCIPAL.to_string(), map));
            }
            let rendered: Vec<_> = maps
                .par_iter()
                .map(|(_, map)| render(map, run.formats))
                .collect();
            for ((stem, _), r) in maps.iter().zip(rendered) {
                write_picture(dir, stem, r, &mut written)?;
            }
        }
        if run.vtk {
            let text = vtk::particles_vtp(t, &origin).map_err(|e| fail(dir, e))?;
            write(&dir.join(PARTICLES_VTP), text.as_bytes(), &mut written)?;
            let (x, r) = (t.get("x_mm"), t.get("radius_um"));
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            if let (Some(x), Some(r)) = (x, r) {
                for (x, r) in x.iter().zip(r) {
                    lo = lo.min(x - r * 1e-3);
                    hi = hi.max(x + r * 1e-3);
                }
            }
            if !lo.is_finite() {
                (lo, hi) = (-1.0, 1.0);
            }
            let margin = 0.25 * (hi - lo);
            let bar = vtk::bar_vtp(lo - margin, hi + margin, h.contact_length_mm);
            write(&dir.join(BAR_VTP), bar.as_bytes(), &mut written)?;
        }
    }
    if let Some(rows) = history
        && run.plots
        && run.formats.any()
        && !rows.is_empty()
    {
        let plot = HistoryPlot {
            rows: rows.to_vec(),
            h_mm: h.h_mm,
            solver: run.solver.clone(),
            tolerance: run.tolerance,
        };
        picture(dir, HISTORY, &plot, run.formats, &mut written)?;
    }
    Ok(written)
}

/// The run's pictures and collection: spread versus h (with measurements)
/// and the `.pvd` over the heights that have ParaView files.
pub fn run_outputs(
    out: &Path,
    heights: &[HeightInfo],
    run: &RunInfo,
    measured: Option<(&[Measurement], &str)>,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    if run.plots && run.formats.any() {
        let plot = SpreadPlot {
            model: heights
                .iter()
                .map(|h| (h.h_mm, h.spread_mm, h.spread95_mm))
                .collect(),
            model_sd: Vec::new(),
            members: Vec::new(),
            model_label: format!(
                "model: DEM, {} solver, {} particles",
                run.solver, run.particles
            ),
            area_mm2: run.area_mm2,
            measured: measured_points(measured),
            measured_label: measured_label(measured),
            title: format!("Spread versus height: {}", run.case_name),
        };
        picture(out, SPREAD, &plot, run.formats, &mut written)?;
    }
    if run.vtk {
        let mut entries = Vec::new();
        for h in heights {
            let d = height_dir(h.h_mm);
            for (part, file) in [PARTICLES_VTP, BAR_VTP].iter().enumerate() {
                if out.join(&d).join(file).exists() {
                    entries.push(vtk::PvdEntry {
                        timestep: h.h_mm,
                        part,
                        file: format!("{d}/{file}"),
                    });
                }
            }
        }
        if !entries.is_empty() {
            write(&out.join(PVD), vtk::pvd(&entries).as_bytes(), &mut written)?;
        }
    }
    Ok(written)
}

/// The measured points of a spread picture.
fn measured_points(measured: Option<(&[Measurement], &str)>) -> Vec<MeasuredPoint> {
    measured
        .map(|(m, _)| {
            m.iter()
                .map(|m| MeasuredPoint {
                    h_mm: m.h_mm,
                    spread_mm: m.spread_mm,
                    sd_mm: m.sd_mm.unwrap_or(f64::NAN),
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The legend of the measured points.
fn measured_label(measured: Option<(&[Measurement], &str)>) -> String {
    measured
        .map(|(_, src)| format!("measured ({src}), ± 1 sd"))
        .unwrap_or_default()
}

/// What an ensemble's picture says of its case (from the case being run,
/// or read back from a member's `summary.json`).
#[derive(Clone, Debug, PartialEq)]
pub struct EnsembleInfo {
    /// The case's name.
    pub case_name: String,
    /// The relaxer that ran.
    pub solver: String,
    /// Number of particles N.
    pub particles: usize,
    /// Tow cross-section A for Wilson, mm².
    pub area_mm2: f64,
    /// Which picture formats are written.
    pub formats: Formats,
    /// Whether pictures are drawn.
    pub plots: bool,
}

impl EnsembleInfo {
    /// From the case being run.
    pub fn from_case(case: &crate::case::Case) -> Self {
        Self {
            case_name: case.name.clone(),
            solver: toml::Value::try_from(case.solver_choice().method)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            particles: case.model.particles,
            area_mm2: case.tow.cross_section_mm2,
            formats: case.output.formats(),
            plots: case.output.plots,
        }
    }

    /// From a member's run information.
    pub fn of_member(run: &RunInfo) -> Self {
        Self {
            case_name: run.case_name.clone(),
            solver: run.solver.clone(),
            particles: run.particles,
            area_mm2: run.area_mm2,
            formats: run.formats,
            plots: run.plots,
        }
    }
}

/// An ensemble's spread-versus-h picture in its folder `out`: the
/// members' mean with ± 1 sd error bars, every member's spread
/// `(h_mm, spread_mm)` as a faint point, Wilson's curve and the
/// measurements given.
pub fn ensemble_outputs(
    out: &Path,
    info: &EnsembleInfo,
    heights: &[crate::ensemble::HeightStatistics],
    members: usize,
    member_points: &[(f64, f64)],
    measured: Option<(&[Measurement], &str)>,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    if !(info.plots && info.formats.any()) {
        return Ok(written);
    }
    let plot = SpreadPlot {
        model: heights
            .iter()
            .map(|h| (h.h_mm, h.spread_mm.mean, h.spread95_mm.mean))
            .collect(),
        model_sd: heights.iter().map(|h| h.spread_mm.sd).collect(),
        members: member_points.to_vec(),
        model_label: format!(
            "model: DEM, {} solver, {} particles, mean ± 1 sd of {members} seeds",
            info.solver, info.particles
        ),
        area_mm2: info.area_mm2,
        measured: measured_points(measured),
        measured_label: measured_label(measured),
        title: format!("Spread versus height: {} (ensemble)", info.case_name),
    };
    picture(out, SPREAD, &plot, info.formats, &mut written)?;
    Ok(written)
}

/// A fit's objective picture `objective.svg/png` in `out`.
pub fn objective_outputs(
    out: &Path,
    plot: &crate::plot::objective::ObjectivePlot,
    formats: Formats,
) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = Vec::new();
    if formats.any() {
        picture(out, "objective", plot, formats, &mut written)?;
    }
    Ok(written)
}

/// The source name of a measurements file for legends (its file name).
pub fn source_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

impl RunInfo {
    /// From the case being run.
    pub fn from_case(case: &crate::case::Case, relaxer: &crate::solver::Relaxer) -> Self {
        Self {
            case_name: case.name.clone(),
            solver: relaxer.name().into(),
            particles: case.model.particles,
            tolerance: Some(relaxer.stop_rule()),
            area_mm2: case.tow.cross_section_mm2,
            formats: case.output.formats(),
            plots: case.output.plots,
            vtk: case.output.vtk,
            colour_by: case.output.colour_by.clone(),
            field_maps: case.output.field_maps,
        }
    }
}

impl HeightInfo {
    /// From a height's result.
    pub fn of(r: &crate::simulation::HeightResult) -> Self {
        Self {
            h_mm: r.h_mm,
            beta_deg: r.beta_deg,
            contact_length_mm: r.contact_length_mm,
            spread_mm: r.spread_mm,
            spread95_mm: r.spread95_mm,
            thickness_mm: r.thickness_mm,
            layers: r.layers,
        }
    }
}

/// History rows from a relaxation's history points (spread in mm).
pub fn history_rows(points: &[crate::solver::HistoryPoint]) -> Vec<HistoryRow> {
    points
        .iter()
        .map(|p| HistoryRow {
            iteration: p.iteration as f64,
            spread_mm: p.spread * 1e3,
            energy_ratio: p.energy_ratio,
            residual: p.residual,
        })
        .collect()
}

/// The measured points recorded in a `summary.json` comparison.
pub fn measurements_from_summary(s: &Value) -> Option<(Vec<Measurement>, String)> {
    let m = &s["measurements"];
    let rows = m["rows"].as_array()?;
    let points = rows
        .iter()
        .filter_map(|r| {
            Some(Measurement {
                h_mm: r["h_mm"].as_f64()?,
                spread_mm: r["measured_mm"].as_f64()?,
                sd_mm: r["sd_mm"].as_f64(),
                label: r["label"].as_str().map(String::from),
            })
        })
        .collect();
    let source = m["source"].as_str().unwrap_or("measurements");
    Some((points, source_name(Path::new(source))))
}

#[cfg(test)]
mod tests {
    use super::RunInfo;
    use crate::case::Case;
    use crate::simulation::Simulation;

    /// `towspread report` reads the solver and its stopping rule back from
    /// `summary.json` as the run showed them, for every relaxer.
    #[test]
    fn the_stopping_rule_reads_back_from_the_summary_for_every_relaxer() {
        for (sets, name) in [
            (vec![], "fire"),
            (vec!["solver.method=\"damped\""], "damped"),
            (
                vec!["solver.method=\"damped\"", "model.particles=1000"],
                "damped_then_fire",
            ),
        ] {
            let sets: Vec<String> = sets.into_iter().map(String::from).collect();
            let case = Case::default_case(&sets).unwrap();
            let sim = Simulation::new(case.spec()).unwrap();
            let summary = serde_json::json!({
                "case": serde_json::to_value(&case).unwrap(),
                "protocol": crate::io::summary::Protocol::of(&sim),
            });
            let shown = RunInfo::from_case(&case, sim.relaxer());
            let read = RunInfo::from_summary(&summary).unwrap();
            assert_eq!(shown.solver, name);
            assert_eq!(read.solver, name);
            assert_eq!(read.tolerance, shown.tolerance, "{name}");
        }
    }
}
