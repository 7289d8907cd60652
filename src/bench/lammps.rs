//! Export of the benchmark pile ([`super::synthetic_pile`]) for LAMMPS, so
//! that `bench/lammps/in.tow2d` runs the same model, state, time step and
//! number of steps as `towspread bench` (`towspread bench --export-lammps`).
//!
//! Units are the code's own, SI (LAMMPS `units si`): m, kg, s, N. For each
//! size N the export writes
//! - `tow_N.data`: the pile at the start of the benchmark (LAMMPS data file,
//!   `atom_style sphere`, 2D: z = 0), atom ID = filament id + 1;
//! - `tow_N.params`: the parameters as LAMMPS string variables (included
//!   by `in.tow2d`), every number printed so that it reads back bit for bit;
//! - `check_N.data`, `check_N_positions.csv`, `check_N.toml`: the pile after
//!   a short damped run (so that it has particle and bar contacts), at rest,
//!   for the static-force cross-check with `towspread forces`.
//!
//! The model mapping (documented again in `in.tow2d`):
//! - contact `F = k δ + γ (−v_ij·n)`; LAMMPS `gran/hooke` uses
//!   `F = Kn δ − m_eff γ_n v_n` with `m_eff = m_i m_j / (m_i + m_j)`, so
//!   `Kn = k`, `γ_n = γ / m_eff`. That is exact only when every mass is the
//!   same (LAMMPS's damping scales with each pair's m_eff, ours is one γ),
//!   so the export refuses unequal masses.
//! - bar `F = k δ + γ_w (−v_y)`; `fix wall/gran hooke` uses `m_eff = m_i`:
//!   `γ_n,wall = γ_w / m`.
//! - virtual damping `−b v`: `fix viscous b`.
//! - tension (constant model, point clamps at (0, −h) on both sides):
//!   `F = −2 T_i (x, y + h) / √(x² + (y + h)² + z²)`: `fix addforce` with
//!   atom-style variables.
//! - masses: LAMMPS sets `m = ρ · 4/3 π r³` from the data file's density
//!   even in 2D, so the file carries `ρ = m / (4/3 π r³)`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::force::ForceField;
use crate::force::tension::TensionModel;
use crate::math::Real;
use crate::models::tow2d::TowModel;
use crate::particles::Particles;
use crate::simulation::Simulation;
use crate::solver::DampedDynamics;

/// Why the state cannot be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The state or its model is outside what the LAMMPS input models.
    #[error("the LAMMPS input models only the simplified case: {0}")]
    Unsupported(String),
    /// A file cannot be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
}

/// The model's parameters in the form `in.tow2d` needs, SI units.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModelParameters {
    /// Number of particles N.
    pub particles: usize,
    /// Particle mass m (all equal), kg.
    pub mass: Real,
    /// Contact stiffness k = Kn, pairs and bar, N/m.
    pub stiffness: Real,
    /// Pair dashpot γ, kg/s.
    pub pair_damping: Real,
    /// LAMMPS gran/hooke γ_n = γ / m_eff with m_eff = m/2, 1/s.
    pub pair_gamma_n: Real,
    /// Bar dashpot γ_w, kg/s.
    pub wall_damping: Real,
    /// LAMMPS wall/gran γ_n = γ_w / m, 1/s.
    pub wall_gamma_n: Real,
    /// Virtual damping b, kg/s.
    pub virtual_damping: Real,
    /// Time step Δt, s.
    pub time_step: Real,
    /// Tension per particle and side T_i = T/N, N.
    pub tension: Real,
    /// Height h (clamp points at (0, −h)), m.
    pub height: Real,
    /// Horizontal free length z, m.
    pub free_length_z: Real,
    /// Verlet skin, m.
    pub skin: Real,
    /// Simulation box: x_lo, x_hi, y_lo, y_hi, m.
    pub bounds: [Real; 4],
}

/// Everything one export wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportedFiles {
    /// `tow_N.data`: the pile at the start of the benchmark.
    pub data: PathBuf,
    /// `tow_N.params`: the parameters as LAMMPS string variables.
    pub params: PathBuf,
    /// `check_N.data`: the pile after a short damped run, at rest.
    pub check_data: PathBuf,
    /// `check_N_positions.csv`: the same state as positions for `towspread forces`.
    pub check_positions: PathBuf,
    /// `check_N.toml`: the case behind the pile.
    pub check_case: PathBuf,
    /// Particle–particle and particle–bar contacts in the check state.
    pub check_contacts: (usize, usize),
}

fn relative_spread(v: &[Real]) -> Real {
    let max = v.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
    let min = v.iter().cloned().fold(Real::INFINITY, Real::min);
    (max - min) / max.abs()
}

/// The parameters of `field` and `stepper` for the particles of `sim`;
/// refuses what `in.tow2d` does not model.
pub fn parameters(
    sim: &Simulation,
    field: &ForceField,
    stepper: &DampedDynamics,
) -> Result<ModelParameters, ExportError> {
    let p = &sim.particles;
    let unsupported = |s: &str| Err(ExportError::Unsupported(s.into()));
    if !matches!(field.tension, TensionModel::Constant { .. }) {
        return unsupported("constant tension only");
    }
    let clamps = [
        &p.clamp_left_x,
        &p.clamp_left_y,
        &p.clamp_right_x,
        &p.clamp_right_y,
    ];
    if clamps.iter().any(|c| c.iter().any(|&o| o != 0.0)) {
        return unsupported("point clamps only");
    }
    if field.contact.cohesion().is_some() || field.wall.wall_friction().is_some() {
        return unsupported("no cohesion, no bar friction");
    }
    if relative_spread(&p.mass) > 1e-12 {
        return unsupported(
            "equal masses only (gran/hooke scales its damping with each pair's m_eff)",
        );
    }
    if relative_spread(&p.tension) > 1e-12 {
        return unsupported("equal tensions only");
    }
    let (contact, wall) = (field.contact.normal_law(), field.wall.normal_law());
    if contact.stiffness != wall.stiffness {
        return unsupported("the same stiffness for pairs and bar");
    }
    let mass = p.mass[0];
    let a_max = p.radius.iter().cloned().fold(0.0, Real::max);
    let x_min = p.x.iter().cloned().fold(Real::INFINITY, Real::min);
    let x_max = p.x.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
    let y_max = p.y.iter().cloned().fold(Real::NEG_INFINITY, Real::max);
    // Room to spread and to bounce, but few empty bins.
    let margin_x = (0.25 * (x_max - x_min)).max(20.0 * a_max);
    let margin_y = (0.5 * y_max).max(20.0 * a_max);
    Ok(ModelParameters {
        particles: p.len(),
        mass,
        stiffness: contact.stiffness,
        pair_damping: contact.damping,
        pair_gamma_n: contact.damping / (0.5 * mass),
        wall_damping: wall.damping,
        wall_gamma_n: wall.damping / mass,
        virtual_damping: field.virtual_damping,
        time_step: stepper.time_step,
        tension: p.tension[0],
        height: -field.clamp.centroid_y,
        free_length_z: field.clamp.z,
        skin: sim.list.skin,
        bounds: [
            x_min - margin_x,
            x_max + margin_x,
            -20.0 * a_max,
            y_max + margin_y,
        ],
    })
}

/// The LAMMPS include file: one string variable per parameter (string
/// variables substitute their text verbatim, so nothing is rounded).
pub fn params_file(m: &ModelParameters) -> String {
    let mut s = String::from(
        "# towspread bench --export-lammps: parameters of the synthetic pile, SI units\n\
         # (LAMMPS units si). Numbers are exact: shortest round-trip decimals.\n",
    );
    let mut var = |name: &str, value: String, what: &str| {
        let _ = writeln!(s, "variable {name:<12} string {value:<24} # {what}");
    };
    var("natoms", m.particles.to_string(), "N");
    var("mass", format!("{:e}", m.mass), "particle mass m, kg");
    var(
        "kn",
        format!("{:e}", m.stiffness),
        "k = Kn, pairs and bar, N/m",
    );
    var(
        "gamma_pair",
        format!("{:e}", m.pair_damping),
        "pair dashpot gamma, kg/s (documentation)",
    );
    var(
        "gamman_pair",
        format!("{:e}", m.pair_gamma_n),
        "gran/hooke gamma_n = gamma / m_eff, m_eff = m/2, 1/s",
    );
    var(
        "gamma_wall",
        format!("{:e}", m.wall_damping),
        "bar dashpot gamma_w, kg/s (documentation)",
    );
    var(
        "gamman_wall",
        format!("{:e}", m.wall_gamma_n),
        "wall/gran gamma_n = gamma_w / m, 1/s",
    );
    var(
        "b",
        format!("{:e}", m.virtual_damping),
        "virtual damping b (fix viscous), kg/s",
    );
    var("dt", format!("{:e}", m.time_step), "time step, s");
    var(
        "T",
        format!("{:e}", m.tension),
        "tension per particle and side T_i = T/N, N",
    );
    var("h", format!("{:e}", m.height), "height h, m");
    var("h_mm", format!("{}", m.height * 1e3), "height h, mm");
    var(
        "zfree",
        format!("{:e}", m.free_length_z),
        "horizontal free length z, m",
    );
    var(
        "z2",
        format!("{:e}", m.free_length_z * m.free_length_z),
        "z*z, m^2",
    );
    var("skin", format!("{:e}", m.skin), "Verlet skin, m");
    s
}

/// One atom of a data file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DataAtom {
    /// Atom ID (filament id + 1).
    pub id: u64,
    /// Diameter 2a, m.
    pub diameter: Real,
    /// Density ρ = m / (4/3 π a³), kg/m³ (LAMMPS sets the mass from it).
    pub density: Real,
    /// Centre x, m.
    pub x: Real,
    /// Centre y, m.
    pub y: Real,
}

impl DataAtom {
    /// The mass LAMMPS gives it: ρ · 4/3 π r³.
    pub fn mass(&self) -> Real {
        let r = 0.5 * self.diameter;
        self.density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
    }
}

/// A LAMMPS data file (atom_style sphere, 2D) of `atoms`, with `bounds`
/// [x_lo, x_hi, y_lo, y_hi].
pub fn data_file(title: &str, atoms: &[DataAtom], bounds: [Real; 4]) -> String {
    // A thin z slab (2D: every atom at z = 0, one bin deep).
    let z = 0.05 * (bounds[3] - bounds[2]);
    let mut s = format!(
        "LAMMPS data file: {title} (towspread, SI units, atom_style sphere, 2d)\n\n\
         {} atoms\n1 atom types\n\n\
         {:e} {:e} xlo xhi\n{:e} {:e} ylo yhi\n{:e} {:e} zlo zhi\n\n\
         Atoms # sphere\n\n",
        atoms.len(),
        bounds[0],
        bounds[1],
        bounds[2],
        bounds[3],
        -z,
        z
    );
    for a in atoms {
        let _ = writeln!(
            s,
            "{} 1 {:e} {:e} {:e} {:e} 0",
            a.id, a.diameter, a.density, a.x, a.y
        );
    }
    s
}

/// Parse the Atoms section of a data file written by [`data_file`].
pub fn read_data_atoms(text: &str) -> Result<Vec<DataAtom>, String> {
    let mut lines = text.lines();
    let declared: usize = lines
        .by_ref()
        .find_map(|l| l.trim().strip_suffix(" atoms").map(str::to_owned))
        .ok_or("no `N atoms` line")?
        .trim()
        .parse()
        .map_err(|e| format!("atom count: {e}"))?;
    lines
        .by_ref()
        .find(|l| l.trim_start().starts_with("Atoms"))
        .ok_or("no Atoms section")?;
    let mut atoms = Vec::new();
    for l in lines {
        let l = l.trim();
        if l.is_empty() {
            if atoms.is_empty() {
                continue;
            }
            break;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        if f.len() != 7 {
            return Err(format!("atom line `{l}`: expected 7 columns"));
        }
        let num = |i: usize| {
            f[i].parse::<Real>()
                .map_err(|e| format!("atom line `{l}`: {e}"))
        };
        atoms.push(DataAtom {
            id: f[0].parse().map_err(|e| format!("atom line `{l}`: {e}"))?,
            diameter: num(2)?,
            density: num(3)?,
            x: num(4)?,
            y: num(5)?,
        });
    }
    if atoms.len() != declared {
        return Err(format!("{declared} atoms declared, {} listed", atoms.len()));
    }
    Ok(atoms)
}

/// The atoms of `p` in filament order, with LAMMPS densities for their
/// masses. `to_input` maps each coordinate and radius as a round trip
/// through `towspread forces`'s input units would.
fn atoms(p: &Particles, to_input: bool) -> Vec<DataAtom> {
    let through = |v: Real, unit: Real| {
        if to_input { (v / unit) * unit } else { v }
    };
    p.order_by_id()
        .into_iter()
        .map(|i| {
            let r = through(p.radius[i], 1e-6);
            DataAtom {
                id: p.id[i] as u64 + 1,
                diameter: 2.0 * r,
                density: p.mass[i] / (4.0 / 3.0 * std::f64::consts::PI * r * r * r),
                x: through(p.x[i], 1e-3),
                y: through(p.y[i], 1e-3),
            }
        })
        .collect()
}

/// `x_mm, y_mm, radius_um` in filament order (`towspread forces --positions`).
fn positions_csv(p: &Particles) -> String {
    let mut s = String::from("x_mm,y_mm,radius_um\n");
    for i in p.order_by_id() {
        let _ = writeln!(
            s,
            "{:e},{:e},{:e}",
            p.x[i] / 1e-3,
            p.y[i] / 1e-3,
            p.radius[i] / 1e-6
        );
    }
    s
}

/// Contacts (particle–particle, particle–bar) of the current state.
fn contacts(p: &Particles, list: &crate::neighbor::VerletList) -> (usize, usize) {
    let (mut pairs, mut bar) = (0, 0);
    crate::observables::for_each_overlap(p, list, |_, j, _| match j {
        Some(_) => pairs += 1,
        None => bar += 1,
    });
    (pairs, bar)
}

fn write(path: PathBuf, text: &str) -> Result<PathBuf, ExportError> {
    std::fs::write(&path, text).map_err(|source| ExportError::Io {
        path: path.display().to_string(),
        source,
    })?;
    Ok(path)
}

/// Write the LAMMPS files for the benchmark pile of `n` particles into
/// `dir`; the check state is the pile after `check_steps` damped steps.
pub fn export(dir: &Path, n: usize, check_steps: u64) -> Result<ExportedFiles, ExportError> {
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let (mut sim, mut field, stepper) = super::synthetic_pile(n);
    let params = parameters(&sim, &field, &stepper)?;
    let title = format!("synthetic pile, N = {n}, h = {} mm", params.height * 1e3);
    let data = write(
        dir.join(format!("tow_{n}.data")),
        &data_file(&title, &atoms(&sim.particles, false), params.bounds),
    )?;
    let params_path = write(dir.join(format!("tow_{n}.params")), &params_file(&params))?;

    // The check state: the same steps `throughput` takes, then at rest.
    sim.list.rebuild(&mut sim.particles);
    field.compute(&mut sim.particles, &sim.list);
    for _ in 0..check_steps {
        stepper.step::<_, 2>(&mut TowModel::new(
            &mut field,
            &mut sim.particles,
            &mut sim.list,
        ));
    }
    sim.list.rebuild(&mut sim.particles);
    let check_contacts = contacts(&sim.particles, &sim.list);
    let check_title = format!("{title}, after {check_steps} damped steps, at rest");
    let check_data = write(
        dir.join(format!("check_{n}.data")),
        &data_file(&check_title, &atoms(&sim.particles, true), params.bounds),
    )?;
    let check_positions = write(
        dir.join(format!("check_{n}_positions.csv")),
        &positions_csv(&sim.particles),
    )?;
    let case = toml::to_string(&super::synthetic_case(n)).map_err(|e| ExportError::Io {
        path: format!("check_{n}.toml"),
        source: std::io::Error::other(e.to_string()),
    })?;
    let check_case = write(
        dir.join(format!("check_{n}.toml")),
        &format!(
            "# The case behind `towspread bench`'s synthetic pile of {n} particles\n\
             # (for `towspread forces check_{n}.toml --positions check_{n}_positions.csv \
             --height-mm {}`).\n{case}",
            params.height * 1e3
        ),
    )?;
    Ok(ExportedFiles {
        data,
        params: params_path,
        check_data,
        check_positions,
        check_case,
        check_contacts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;
    use crate::io::csvfiles::read_positions;
    use crate::math::MM;

    #[test]
    fn exported_files_hold_the_pile_and_read_back_exactly() {
        let n = 200;
        let tmp = tempfile::tempdir().unwrap();
        let files = export(tmp.path(), n, 400).unwrap();
        let (sim, field, stepper) = super::super::synthetic_pile(n);
        let p = &sim.particles;

        // The benchmark state: N atoms, ids 1..N, exact positions and
        // diameters, LAMMPS masses equal to ours to round-off.
        let atoms = read_data_atoms(&std::fs::read_to_string(&files.data).unwrap()).unwrap();
        assert_eq!(atoms.len(), n);
        for (a, i) in atoms.iter().zip(p.order_by_id()) {
            assert_eq!(a.id, p.id[i] as u64 + 1);
            assert_eq!(a.x, p.x[i]);
            assert_eq!(a.y, p.y[i]);
            assert_eq!(a.diameter, 2.0 * p.radius[i]);
            assert!((a.mass() - p.mass[i]).abs() <= 4.0 * Real::EPSILON * p.mass[i]);
        }

        // The parameters read back bit for bit.
        let text = std::fs::read_to_string(&files.params).unwrap();
        let get = |name: &str| -> Real {
            let line = text
                .lines()
                .find(|l| l.split_whitespace().nth(1) == Some(name))
                .unwrap_or_else(|| panic!("{name} in {text}"));
            line.split_whitespace().nth(3).unwrap().parse().unwrap()
        };
        let m = parameters(&sim, &field, &stepper).unwrap();
        assert_eq!(get("natoms"), n as Real);
        assert_eq!(get("kn"), sim.numerics.contact.stiffness);
        assert_eq!(get("gamman_pair"), m.pair_damping / (0.5 * p.mass[0]));
        assert_eq!(get("gamman_wall"), m.wall_damping / p.mass[0]);
        assert_eq!(get("dt"), stepper.time_step);
        assert_eq!(get("b"), field.virtual_damping);
        assert_eq!(get("T"), p.tension[0]);
        assert_eq!(get("h"), 10.0 * MM);
        assert_eq!(get("zfree"), field.clamp.z);
        assert_eq!(get("skin"), sim.list.skin);
        assert!(get("b") > 0.0 && get("gamman_pair") > 0.0);

        // The check state has contacts, and its three descriptions agree:
        // the data file holds exactly what `towspread forces` reads from
        // the CSV, and the case file rebuilds the same numerics.
        let (pairs, bar) = files.check_contacts;
        assert!(pairs > n / 2 && bar > 5, "contacts {pairs}, bar {bar}");
        let check = read_data_atoms(&std::fs::read_to_string(&files.check_data).unwrap()).unwrap();
        let (x, y, r) = read_positions(&files.check_positions).unwrap();
        assert_eq!(check.len(), n);
        for (k, a) in check.iter().enumerate() {
            assert_eq!(a.id, k as u64 + 1);
            assert_eq!((a.x, a.y, a.diameter), (x[k], y[k], 2.0 * r[k]));
        }
        let case = Case::from_file(&files.check_case, &[]).unwrap();
        let again = Simulation::with_state(case.spec(), Some((x, y, r))).unwrap();
        assert_eq!(again.numerics.contact, sim.numerics.contact);
        assert_eq!(again.numerics.wall, sim.numerics.wall);
        assert_eq!(again.particles.tension, vec![p.tension[0]; n]);
    }

    #[test]
    fn unequal_masses_are_refused() {
        let (mut sim, field, stepper) = super::super::synthetic_pile(20);
        sim.particles.mass[3] *= 1.1;
        let e = parameters(&sim, &field, &stepper).unwrap_err();
        assert!(e.to_string().contains("equal masses"), "{e}");
    }
}
