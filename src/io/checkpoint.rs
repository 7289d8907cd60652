//! `checkpoint.bin`: everything a run needs to continue after its last
//! finished stage (`run --resume`), written atomically after settling and
//! after each height.
//!
//! Layout (little endian): the magic `TOWSPREAD-CHECKPOINT-1\n`, a u64
//! length and that many bytes of TOML (the stages done: the settling
//! result and the results so far; TOML keeps NaN and infinity, and floats
//! round-trip exactly), then the state: u64 N, the ids (u32 × N), the 14
//! float arrays of [`Particles`] (f64 × N each, in the order of
//! [`FLOAT_ARRAYS`]), the neighbour list (u64 length + u32s for `start`
//! and `nbr`, f64 × N reference x and y, u64 rebuilds) and the bits of the
//! cohesion reference F_a (u64).

use std::path::Path;

use crate::math::Real;
use crate::particles::Particles;
use crate::simulation::{HeightResult, SimState};

pub const FILE_NAME: &str = "checkpoint.bin";
const MAGIC: &[u8] = b"TOWSPREAD-CHECKPOINT-1\n";

/// The names of the float arrays, in file order.
pub const FLOAT_ARRAYS: [&str; 14] = [
    "x",
    "y",
    "vx",
    "vy",
    "fx",
    "fy",
    "radius",
    "mass",
    "inv_mass",
    "tension",
    "clamp_left_x",
    "clamp_left_y",
    "clamp_right_x",
    "clamp_right_y",
];

/// A run's progress: the stages done and the state after the last one.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    pub settled: HeightResult,
    /// One per finished height, in order.
    pub results: Vec<HeightResult>,
    pub state: SimState,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    settled: HeightResult,
    results: Vec<HeightResult>,
}

fn float_arrays(p: &Particles) -> [&Vec<Real>; 14] {
    [
        &p.x,
        &p.y,
        &p.vx,
        &p.vy,
        &p.fx,
        &p.fy,
        &p.radius,
        &p.mass,
        &p.inv_mass,
        &p.tension,
        &p.clamp_left_x,
        &p.clamp_left_y,
        &p.clamp_right_x,
        &p.clamp_right_y,
    ]
}

fn float_arrays_mut(p: &mut Particles) -> [&mut Vec<Real>; 14] {
    [
        &mut p.x,
        &mut p.y,
        &mut p.vx,
        &mut p.vy,
        &mut p.fx,
        &mut p.fy,
        &mut p.radius,
        &mut p.mass,
        &mut p.inv_mass,
        &mut p.tension,
        &mut p.clamp_left_x,
        &mut p.clamp_left_y,
        &mut p.clamp_right_x,
        &mut p.clamp_right_y,
    ]
}

impl Checkpoint {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let header = toml::to_string(&Header {
            settled: self.settled.clone(),
            results: self.results.clone(),
        })
        .expect("results serialise as TOML");
        let s = &self.state;
        let n = s.particles.len();
        let mut b = Vec::with_capacity(header.len() + 64 + n * (4 + 8 * 16) + 4 * s.list_nbr.len());
        b.extend_from_slice(MAGIC);
        put_u64(&mut b, header.len() as u64);
        b.extend_from_slice(header.as_bytes());
        put_u64(&mut b, n as u64);
        for &id in &s.particles.id {
            b.extend_from_slice(&id.to_le_bytes());
        }
        for a in float_arrays(&s.particles) {
            put_f64s(&mut b, a);
        }
        put_u64(&mut b, s.list_start.len() as u64);
        put_u32s(&mut b, &s.list_start);
        put_u64(&mut b, s.list_nbr.len() as u64);
        put_u32s(&mut b, &s.list_nbr);
        put_f64s(&mut b, &s.list_x_ref);
        put_f64s(&mut b, &s.list_y_ref);
        put_u64(&mut b, s.list_rebuilds);
        put_u64(&mut b, s.cohesion_reference.to_bits());
        b
    }

    /// Parse a file's bytes (`origin` names it in errors).
    pub fn decode(bytes: &[u8], origin: &str) -> Result<Self, String> {
        let bad = |what: &str| format!("{origin}: not a towspread checkpoint ({what})");
        let mut r = Reader { b: bytes, at: 0 };
        if r.take(MAGIC.len()).ok() != Some(MAGIC) {
            return Err(bad("wrong magic bytes"));
        }
        let len = r.u64().map_err(|e| bad(&e))? as usize;
        let text = std::str::from_utf8(r.take(len).map_err(|e| bad(&e))?)
            .map_err(|_| bad("header is not UTF-8"))?;
        let header: Header = toml::from_str(text).map_err(|e| bad(&e.to_string()))?;
        let n = r.u64().map_err(|e| bad(&e))? as usize;
        if n > bytes.len() {
            return Err(bad("particle count beyond the file's size"));
        }
        let mut p = Particles {
            id: r.u32s(n).map_err(|e| bad(&e))?,
            ..Default::default()
        };
        for a in float_arrays_mut(&mut p) {
            *a = r.f64s(n).map_err(|e| bad(&e))?;
        }
        let ns = r.u64().map_err(|e| bad(&e))? as usize;
        let list_start = r.u32s(ns).map_err(|e| bad(&e))?;
        let nn = r.u64().map_err(|e| bad(&e))? as usize;
        let list_nbr = r.u32s(nn).map_err(|e| bad(&e))?;
        let list_x_ref = r.f64s(n).map_err(|e| bad(&e))?;
        let list_y_ref = r.f64s(n).map_err(|e| bad(&e))?;
        let list_rebuilds = r.u64().map_err(|e| bad(&e))?;
        let cohesion_reference = Real::from_bits(r.u64().map_err(|e| bad(&e))?);
        if r.at != bytes.len() {
            return Err(bad("trailing bytes"));
        }
        Ok(Self {
            settled: header.settled,
            results: header.results,
            state: SimState {
                particles: p,
                list_start,
                list_nbr,
                list_x_ref,
                list_y_ref,
                list_rebuilds,
                cohesion_reference,
            },
        })
    }

    /// Read `dir/checkpoint.bin`; `Ok(None)` when there is none.
    pub fn read(dir: &Path) -> Result<Option<Self>, String> {
        let path = dir.join(FILE_NAME);
        match std::fs::read(&path) {
            Ok(bytes) => Self::decode(&bytes, &path.display().to_string()).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("cannot read {}: {e}", path.display())),
        }
    }

    /// Write `dir/checkpoint.bin` atomically.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        super::write_atomic(&dir.join(FILE_NAME), &self.encode())
    }
}

fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}

fn put_u32s(b: &mut Vec<u8>, v: &[u32]) {
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_f64s(b: &mut Vec<u8>, v: &[Real]) {
    for x in v {
        b.extend_from_slice(&x.to_bits().to_le_bytes());
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| "truncated".to_string())?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u64(&mut self) -> Result<u64, String> {
        let s = self.take(8)?;
        Ok(u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }

    fn u32s(&mut self, n: usize) -> Result<Vec<u32>, String> {
        let s = self.take(n.checked_mul(4).ok_or("too long")?)?;
        Ok(s.chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }

    fn f64s(&mut self, n: usize) -> Result<Vec<Real>, String> {
        let s = self.take(n.checked_mul(8).ok_or("too long")?)?;
        Ok(s.chunks_exact(8)
            .map(|c| Real::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes"))))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;
    use crate::simulation::Simulation;

    fn small() -> Simulation {
        let case = Case::default_case(&[
            "model.particles=40".into(),
            "setup.heights_mm=[5, 10]".into(),
        ])
        .unwrap();
        Simulation::new(case.spec()).unwrap()
    }

    #[test]
    fn a_checkpoint_round_trips_bit_for_bit_and_refuses_damage() {
        let mut sim = small();
        let settled = sim.settle().unwrap();
        let mut r = sim.run_height(0).unwrap();
        // Non-finite numbers survive (TOML keeps them, JSON would not).
        r.stop_measure = Real::INFINITY;
        r.balance.net_x_n = Real::NAN;
        let c = Checkpoint {
            settled,
            results: vec![r.clone()],
            state: sim.state(),
        };
        let bytes = c.encode();
        let back = Checkpoint::decode(&bytes, "t").unwrap();
        assert_eq!(back.state, c.state);
        // Everything but the (unsaved) relaxation history.
        let mut settled = c.settled.clone();
        settled.history.clear();
        assert_eq!(back.settled, settled);
        assert!(back.results[0].balance.net_x_n.is_nan());
        assert_eq!(back.results[0].stop_measure, Real::INFINITY);
        assert_eq!(
            serde_json::to_string(&back.results).unwrap(),
            serde_json::to_string(&c.results).unwrap()
        );
        for (a, b) in float_arrays(&back.state.particles)
            .iter()
            .zip(float_arrays(&c.state.particles))
        {
            assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        assert!(Checkpoint::decode(&bytes[..bytes.len() - 3], "t").is_err());
        assert!(Checkpoint::decode(b"garbage", "t").is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(Checkpoint::decode(&longer, "t").is_err());
    }

    #[test]
    fn a_restored_simulation_continues_bit_for_bit() {
        let mut a = small();
        a.settle().unwrap();
        let saved = Checkpoint::decode(
            &Checkpoint {
                settled: a.settled.clone().unwrap(),
                results: vec![],
                state: a.state(),
            }
            .encode(),
            "t",
        )
        .unwrap();
        let ra = a.run_height(0).unwrap();
        let mut b = small();
        b.restore(saved.state).unwrap();
        let rb = b.run_height(0).unwrap();
        assert_eq!(ra.iterations, rb.iterations);
        assert_eq!(ra.spread_mm.to_bits(), rb.spread_mm.to_bits());
        assert_eq!(a.particles, b.particles);
        // A state of another size is refused.
        let other = Simulation::new(
            Case::default_case(&["model.particles=30".into()])
                .unwrap()
                .spec(),
        )
        .unwrap();
        assert!(b.restore(other.state()).is_err());
    }
}
