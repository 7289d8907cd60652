//! `summary.json`: the case as run, the protocol, and one result per height.

use serde::Serialize;

use crate::case::Case;
use crate::force::tension::ClampModel;
use crate::numerics::Numerics;
use crate::simulation::{HeightResult, Simulation};
use crate::solver::Relaxer;
use crate::tow::{RadiusMoments, SizeDistribution};

#[derive(Clone, Debug, Serialize)]
pub struct Protocol {
    /// "damped" or "fire".
    pub solver: &'static str,
    /// The relaxer's parameters (time steps, tolerances).
    pub parameters: Relaxer,
    /// Stiffness, damping, time step, restitution.
    pub numerics: Numerics,
    pub particle_radius_um: f64,
    pub filaments_per_particle: f64,
    pub settle_height_mm: f64,
    pub threads: usize,
    /// Moments of the particle radii actually drawn, µm (⟨a⟩, ⟨a²⟩, ⟨a³⟩)
    /// and the dimensionless A, O_1, O_2 (thesis table 4.2).
    pub radii_um: RadiusMoments,
    /// The clamp model with its twist angle (rad), if any.
    pub clamp: ClampModel,
    /// The size distribution the radii were drawn from.
    pub distribution: SizeDistribution,
}

#[derive(Clone, Debug, Serialize)]
pub struct Summary<'a> {
    pub program: &'static str,
    pub version: &'static str,
    pub case: &'a Case,
    pub protocol: Protocol,
    /// The settling stage's result (not one of the requested heights).
    pub settled: Option<&'a HeightResult>,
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
    pub fn of(sim: &Simulation) -> Self {
        let spec = &sim.spec;
        Self {
            solver: sim.relaxer().name(),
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

pub fn to_json(s: &Summary) -> String {
    let mut text = serde_json::to_string_pretty(s).expect("summary serialises");
    text.push('\n');
    text
}
