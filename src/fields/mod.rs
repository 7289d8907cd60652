//! Continuum fields inside the tow (docs/model.md §7, thesis §4.4–§4.5): volume
//! fraction and stress per particle from Voronoi cells, and coarse-grained
//! on a grid. Physics only, no files.
//!
//! Laid out like MercuryDPM's coarse graining: the contacts
//! ([`contacts`], forces per unit length `f = F/h_p`), the spatial
//! averaging (Voronoi cells, [`voronoi`]; the kernel, [`kernel`], on a grid,
//! [`coarse`]) and the fields derived from the tensors ([`stress`]) are
//! separate.
//!
//! **Sign convention** (thesis §4.5, everywhere in this program, see
//! [`stress`]): stress is negative in compression, pressure
//! `P = −(σ_1 + σ_2)/2` is positive in compression, deviatoric stress
//! `s = σ + P I`.
//!
//! The forces are the static ones of the simulation: the contacts are
//! enumerated by [`ForceField::contacts`] on
//! [`ForceField::without_dissipation`], with the same normal laws as the
//! relaxation.

pub mod coarse;
pub mod contacts;
pub mod kernel;
pub mod stress;
pub mod voronoi;

use std::time::Instant;

use crate::force::ForceField;
use crate::geometry::{BarGeometry, GeometryError};
use crate::math::{Real, Vec2};
use crate::neighbor::VerletList;
use crate::particles::Particles;
use crate::simulation::{Simulation, SimulationError};
use coarse::{Branch, CgFields, Disk};
use contacts::{ForceHistogram, LineContact};
use kernel::Gaussian;
use stress::Tensor2;
use voronoi::CellStatus;

/// How the fields are computed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FieldSettings {
    /// Coarse-graining kernel width w in mean radii (default 1).
    pub cg_width_radii: Real,
    /// Grid spacing in mean radii (default 0.5).
    pub cg_spacing_radii: Real,
    /// Kernel cut-off in widths (3, Weinhart et al.).
    pub cg_cutoff: Real,
    /// A Voronoi cell reaching farther than this many radii from its centre
    /// is left out (default 2, see [`voronoi`]).
    pub voronoi_reach: Real,
}

impl Default for FieldSettings {
    fn default() -> Self {
        Self {
            cg_width_radii: 1.0,
            cg_spacing_radii: 0.5,
            cg_cutoff: 3.0,
            voronoi_reach: 2.0,
        }
    }
}

/// The Voronoi fields of one particle. Missing values (`None`) belong to
/// particles whose cell is not [`CellStatus::Ok`].
#[derive(Clone, Debug, PartialEq)]
pub struct ParticleField {
    /// Filament identity.
    pub id: u32,
    /// Centre x, m.
    pub x: Real,
    /// Centre y, m.
    pub y: Real,
    /// Radius a_i, m.
    pub radius: Real,
    /// Filament tension T_i, N.
    pub tension: Real,
    /// Particle and bar contacts.
    pub contacts: u32,
    /// Touches the bar (y_i < a_i).
    pub on_bar: bool,
    /// Whether the particle's Voronoi cell is used.
    pub cell: CellStatus,
    /// A_cell, m².
    pub cell_area: Option<Real>,
    /// ν = A_p / A_cell.
    pub volume_fraction: Option<Real>,
    /// σ_i = (1/A_cell) Σ_c f_c ⊗ l_c, Pa.
    pub stress: Option<Tensor2>,
    /// Σ_c f_c ⊗ l_c, N (for every particle, with or without a cell).
    pub moment: Tensor2,
}

/// Statistics of the fields at one height (for `summary.json`).
/// Pressures and stresses in MPa; statistics over particles with
/// [`CellStatus::Ok`] cells ("interior" particles).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FieldSummary {
    /// Particles with a [`CellStatus::Ok`] cell.
    pub cells_ok: usize,
    /// Particles whose cell is unbounded.
    pub cells_unbounded: usize,
    /// Particles whose cell is open (reaches too far).
    pub cells_open: usize,
    /// Mean volume fraction ν of the interior particles.
    pub volume_fraction_mean: Option<Real>,
    /// Mean pressure P = −σ_m, MPa.
    pub pressure_mean_mpa: Option<Real>,
    /// Largest pressure P, MPa.
    pub pressure_max_mpa: Option<Real>,
    /// Coefficient of variation (population standard deviation / mean) of P.
    pub pressure_cv: Option<Real>,
    /// Where the largest pressure is.
    pub max_pressure_at: Option<Hotspot>,
    /// Mean and largest |τ_xy|.
    pub shear_mean_abs_mpa: Option<Real>,
    /// Largest
    /// τ_xy
    /// , MPa.
    pub shear_max_abs_mpa: Option<Real>,
    /// The thesis's check (§4.5): bar force / (contact width × h_p) against
    /// the Voronoi-averaged σ_yy of the bottom layer.
    pub bar_check: BarCheck,
    /// P(f/⟨f⟩) of particle–particle contacts.
    pub force_distribution: Option<ForceHistogram>,
    /// The coarse-graining grid.
    pub cg: CgSummary,
    /// Time to compute the fields, s.
    pub seconds: Real,
}

/// The particle with the largest pressure.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hotspot {
    /// Filament identity.
    pub id: u32,
    /// Centre x, mm.
    pub x_mm: Real,
    /// Centre y, mm.
    pub y_mm: Real,
    /// Pressure P there, MPa.
    pub pressure_mpa: Real,
}

/// Bar pressure against the bottom layer's stress.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BarCheck {
    /// Σ bar normal force, N.
    pub normal_force_n: Real,
    /// Width of the bar contact (max − min of x ± a over particles on the bar), mm.
    pub contact_width_mm: Real,
    /// h_p, mm.
    pub contact_length_mm: Real,
    /// normal force / (contact width × h_p), MPa (positive).
    pub bar_pressure_mpa: Real,
    /// Σ σ_yy A / Σ A over the bottom layer's (on-bar) particles with Ok cells, MPa (negative).
    pub bottom_syy_mpa: Option<Real>,
    /// Bottom-layer particles with Ok cells.
    pub bottom_cells: usize,
    /// −bottom σ_yy / bar pressure (1 when they agree).
    pub ratio: Option<Real>,
}

/// The coarse-graining grid.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CgSummary {
    /// Kernel width w, µm.
    pub width_um: Real,
    /// Kernel cut-off in widths.
    pub cutoff_widths: Real,
    /// Grid spacing Δ, µm.
    pub spacing_um: Real,
    /// Grid points along x.
    pub nx: usize,
    /// Grid points along y.
    pub ny: usize,
    /// Largest correction of the kernel's grid normalisation (see [`coarse`]).
    pub quadrature_error: Real,
    /// Largest ν on the grid.
    pub volume_fraction_max: Real,
}

/// Everything computed for one equilibrium.
#[derive(Clone, Debug, PartialEq)]
pub struct Fields {
    /// h_p, m.
    pub contact_length: Real,
    /// Per particle in filament (id) order.
    pub particles: Vec<ParticleField>,
    /// Every contact; `i`, `j` are filament ids (rows of `particles`).
    pub contacts: Vec<LineContact>,
    /// Coarse-grained fields on the grid.
    pub cg: CgFields,
    /// Statistics for `summary.json`.
    pub summary: FieldSummary,
}

/// Why the fields could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum FieldsError {
    /// The bar geometry cannot be built.
    #[error("geometry: {0}")]
    Geometry(#[from] GeometryError),
    /// The force field could not be built at this height.
    #[error("{0}")]
    Simulation(#[from] SimulationError),
    /// The Voronoi tessellation failed.
    #[error("Voronoi tessellation: {0}")]
    Voronoi(#[from] voronoi::VoronoiError),
}

/// The fields of a simulation's current state at height `h` (m): static
/// forces of [`Simulation::field`] without dissipation, `h_p` of the bar
/// geometry at `h`.
pub fn of_simulation(
    sim: &Simulation,
    h: Real,
    settings: &FieldSettings,
) -> Result<Fields, FieldsError> {
    let g = BarGeometry::new(sim.spec.clamp_distance, sim.spec.bar_radius, h)?;
    let field = sim.field(h, 0.0)?.without_dissipation();
    if sim.list.needs_rebuild(&sim.particles) {
        let mut p = sim.particles.clone();
        let mut list = VerletList::new(sim.list.skin);
        list.rebuild(&mut p);
        Ok(compute(&field, &p, &list, g.contact_length, settings)?)
    } else {
        Ok(compute(
            &field,
            &sim.particles,
            &sim.list,
            g.contact_length,
            settings,
        )?)
    }
}

/// The fields of configuration `p` under `field` (use the static part,
/// [`ForceField::without_dissipation`]) with contact length `h_p` (m).
pub fn compute(
    field: &ForceField,
    p: &Particles,
    list: &VerletList,
    contact_length: Real,
    settings: &FieldSettings,
) -> Result<Fields, voronoi::VoronoiError> {
    let started = Instant::now();
    let n = p.len();
    let order = p.order_by_id();
    assert!(
        order
            .iter()
            .enumerate()
            .all(|(k, &s)| p.id[s] as usize == k),
        "particle ids must be 0..N"
    );
    // Contacts per unit length, indices as filament ids.
    let mut lines = contacts::per_unit_length(&field.contacts(p, list), contact_length);
    for c in &mut lines {
        c.i = p.id[c.i] as usize;
        c.j = c.j.map(|j| p.id[j] as usize);
    }
    let x: Vec<Real> = order.iter().map(|&k| p.x[k]).collect();
    let y: Vec<Real> = order.iter().map(|&k| p.y[k]).collect();
    let radius: Vec<Real> = order.iter().map(|&k| p.radius[k]).collect();
    let cells = voronoi::cells(&x, &y, &radius, settings.voronoi_reach)?;

    // Σ_c f ⊗ l per particle (eq. 4.23's numerator).
    let mut moment = vec![Tensor2::default(); n];
    let mut count = vec![0u32; n];
    for c in &lines {
        moment[c.i] += Tensor2::dyad(c.f, c.branch_i);
        count[c.i] += 1;
        if let (Some(j), Some(bj)) = (c.j, c.branch_j) {
            moment[j] += Tensor2::dyad(c.f * -1.0, bj);
            count[j] += 1;
        }
    }
    let particles: Vec<ParticleField> = (0..n)
        .map(|k| {
            let s = order[k];
            let cell = &cells[k];
            let area = cell.area;
            ParticleField {
                id: p.id[s],
                x: x[k],
                y: y[k],
                radius: radius[k],
                tension: p.tension[s],
                contacts: count[k],
                on_bar: y[k] < radius[k],
                cell: cell.status,
                cell_area: area,
                volume_fraction: area.map(|a| std::f64::consts::PI * radius[k] * radius[k] / a),
                stress: area.map(|a| moment[k].scaled(1.0 / a)),
                moment: moment[k],
            }
        })
        .collect();

    // Coarse graining.
    let mean_radius = radius.iter().sum::<Real>() / n.max(1) as Real;
    let kernel = Gaussian::new(settings.cg_width_radii * mean_radius, settings.cg_cutoff);
    let disks: Vec<Disk> = (0..n)
        .map(|k| Disk {
            centre: Vec2::new(x[k], y[k]),
            area: std::f64::consts::PI * radius[k] * radius[k],
        })
        .collect();
    let branches: Vec<Branch> = lines
        .iter()
        .map(|c| {
            let from = Vec2::new(x[c.i], y[c.i]);
            let to = match c.j {
                Some(j) => Vec2::new(x[j], y[j]),
                None => c.point,
            };
            Branch {
                from,
                to,
                dyad: Tensor2::dyad(c.f, to - from),
            }
        })
        .collect();
    let cg = coarse::coarse_grain(
        &disks,
        &branches,
        kernel,
        settings.cg_spacing_radii * mean_radius,
    );
    let mut summary = summarise(&particles, &lines, &cg, contact_length);
    summary.seconds = started.elapsed().as_secs_f64();
    Ok(Fields {
        contact_length,
        particles,
        contacts: lines,
        cg,
        summary,
    })
}

fn summarise(
    particles: &[ParticleField],
    lines: &[LineContact],
    cg: &CgFields,
    contact_length: Real,
) -> FieldSummary {
    const MPA: Real = 1e-6;
    let ok: Vec<&ParticleField> = particles
        .iter()
        .filter(|q| q.cell == CellStatus::Ok)
        .collect();
    let count = |s: CellStatus| particles.iter().filter(|q| q.cell == s).count();
    let mean_of = |v: &[Real]| {
        if v.is_empty() {
            None
        } else {
            Some(v.iter().sum::<Real>() / v.len() as Real)
        }
    };
    let nu: Vec<Real> = ok.iter().filter_map(|q| q.volume_fraction).collect();
    let pressure: Vec<Real> = ok
        .iter()
        .filter_map(|q| q.stress.map(|s| s.pressure()))
        .collect();
    let shear: Vec<Real> = ok
        .iter()
        .filter_map(|q| q.stress.map(|s| s.shear().abs()))
        .collect();
    let p_mean = mean_of(&pressure);
    let p_cv = p_mean.and_then(|m| {
        let var = pressure.iter().map(|v| (v - m) * (v - m)).sum::<Real>() / pressure.len() as Real;
        (m != 0.0).then(|| var.sqrt() / m.abs())
    });
    let hot = ok
        .iter()
        .filter_map(|q| q.stress.map(|s| (q, s.pressure())))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let max_of = |v: &[Real]| v.iter().cloned().reduce(Real::max);

    // Bar check.
    let (mut force, mut lo, mut hi) = (0.0, Real::INFINITY, Real::NEG_INFINITY);
    for c in lines.iter().filter(|c| c.j.is_none()) {
        force += c.f.y * contact_length;
    }
    for q in particles.iter().filter(|q| q.on_bar) {
        lo = lo.min(q.x - q.radius);
        hi = hi.max(q.x + q.radius);
    }
    let width = if hi > lo { hi - lo } else { 0.0 };
    let bar_pressure = if width > 0.0 {
        force / (width * contact_length)
    } else {
        0.0
    };
    let bottom: Vec<&&ParticleField> = ok.iter().filter(|q| q.on_bar).collect();
    let bottom_area: Real = bottom.iter().filter_map(|q| q.cell_area).sum();
    let bottom_syy = (!bottom.is_empty() && bottom_area > 0.0)
        .then(|| bottom.iter().map(|q| q.moment.yy).sum::<Real>() / bottom_area);
    let grid = cg.grid;
    FieldSummary {
        cells_ok: ok.len(),
        cells_unbounded: count(CellStatus::Unbounded),
        cells_open: count(CellStatus::Open),
        volume_fraction_mean: mean_of(&nu),
        pressure_mean_mpa: p_mean.map(|v| v * MPA),
        pressure_max_mpa: max_of(&pressure).map(|v| v * MPA),
        pressure_cv: p_cv,
        max_pressure_at: hot.map(|(q, pr)| Hotspot {
            id: q.id,
            x_mm: q.x * 1e3,
            y_mm: q.y * 1e3,
            pressure_mpa: pr * MPA,
        }),
        shear_mean_abs_mpa: mean_of(&shear).map(|v| v * MPA),
        shear_max_abs_mpa: max_of(&shear).map(|v| v * MPA),
        bar_check: BarCheck {
            normal_force_n: force,
            contact_width_mm: width * 1e3,
            contact_length_mm: contact_length * 1e3,
            bar_pressure_mpa: bar_pressure * MPA,
            bottom_syy_mpa: bottom_syy.map(|v| v * MPA),
            bottom_cells: bottom.len(),
            ratio: bottom_syy
                .filter(|_| bar_pressure > 0.0)
                .map(|s| -s / bar_pressure),
        },
        force_distribution: contacts::force_histogram(lines, 0.1, 40),
        cg: CgSummary {
            width_um: cg.kernel.width * 1e6,
            cutoff_widths: cg.kernel.cutoff,
            spacing_um: grid.spacing * 1e6,
            nx: grid.nx,
            ny: grid.ny,
            quadrature_error: cg.quadrature_error,
            volume_fraction_max: cg.volume_fraction.iter().cloned().fold(0.0, Real::max),
        },
        seconds: 0.0,
    }
}
