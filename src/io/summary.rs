//! `summary.json`: the case as run, the protocol, and one result per height.

use serde::Serialize;

use crate::case::Case;
use crate::force::tension::ClampModel;
use crate::numerics::Numerics;
use crate::simulation::{HeightResult, Simulation};
use crate::solver::Relaxer;
use crate::tow::{RadiusMoments, SizeDistribution};

/// The `protocol` section of `summary.json`: how the run was made.
#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    /// "damped", "fire" or "damped_then_fire".
    pub solver: &'static str,
    /// What `solver.method` asked for, what was used and why
    /// (docs/model.md §6).
    pub choice: crate::solver::Choice,
    /// The relaxer's parameters (time steps, tolerances).
    pub parameters: Relaxer,
    /// Stiffness, damping, time step, restitution.
    pub numerics: Numerics,
    /// Particle radius a = a_f √(n/N), µm.
    pub particle_radius_um: f64,
    /// Filaments per particle n/N.
    pub filaments_per_particle: f64,
    /// Height of the settling stage, mm.
    pub settle_height_mm: f64,
    /// Worker threads.
    pub threads: usize,
    /// Moments of the particle radii actually drawn, µm (⟨a⟩, ⟨a²⟩, ⟨a³⟩)
    /// and the dimensionless A, O_1, O_2 (thesis table 4.2).
    pub radii_um: RadiusMoments,
    /// The clamp model with its twist angle (rad), if any.
    pub clamp: ClampModel,
    /// The size distribution the radii were drawn from.
    pub distribution: SizeDistribution,
}

/// The contents of `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary<'a> {
    /// Program name.
    pub program: &'static str,
    /// Program version.
    pub version: &'static str,
    /// The case as run.
    pub case: &'a Case,
    /// How the run was made.
    pub protocol: Protocol,
    /// The settling stage's result (not one of the requested heights).
    pub settled: Option<&'a HeightResult>,
    /// One result per finished height, in order.
    pub results: &'a [HeightResult],
    /// True once every height has finished.
    pub complete: bool,
    /// The comparison with measured spreads (`--measurements`), when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measurements: Option<&'a crate::io::measurements::Comparison>,
    /// Wall times of the whole run, once complete.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
}

/// Wall times of a run, s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Timing {
    /// From the start of settling to the last file written.
    pub total_seconds: f64,
    /// Of which drawing the pictures and writing the ParaView files.
    pub output_seconds: f64,
}

impl Protocol {
    /// The protocol of a simulation.
    pub fn of(sim: &Simulation) -> Self {
        let spec = &sim.spec;
        Self {
            solver: sim.relaxer().name(),
            choice: spec.solver.choice.clone(),
            parameters: sim.relaxer().clone(),
            numerics: sim.numerics.clone(),
            particle_radius_um: spec.material.particle_radius(spec.particles) * 1e6,
            filaments_per_particle: spec.material.filaments as f64 / spec.particles as f64,
            settle_height_mm: spec.solver.settle_height * 1e3,
            threads: rayon::current_num_threads(),
            radii_um: sim.radii_moments.scaled(1e6),
            clamp: spec.clamp,
            distribution: spec.distribution,
        }
    }
}

/// The summary as pretty JSON with a final newline.
pub fn to_json(s: &Summary) -> String {
    let mut text = serde_json::to_string_pretty(s).expect("summary serialises");
    text.push('\n');
    text
}
