//! `checkpoint.bin`: everything a run needs to continue after its last
//! finished stage (`run --resume`), written atomically after settling and
//! after each height.
//!
//! Layout: a header line `TOWSPREAD-CHECKPOINT-<version>\n` (the format
//! version in decimal, [`FORMAT_VERSION`]), the payload's length (u64,
//! little endian) and its CRC-32 (u32, little endian), then the payload:
//! MessagePack (serde, structs as maps) of the stages done (the settling
//! result and the results so far) and the state after the last one (the
//! particle arrays, the neighbour list, the cohesion reference F_a).
//! Floats are stored as their 64 bits, so every value, NaN and infinity
//! included, comes back bit for bit.
//!
//! Reading refuses, with a message naming the file: a truncated file, one
//! whose checksum does not match (corrupted), one that is not a checkpoint,
//! one of another format version (older ones, such as the version-1 files
//! of earlier releases, cannot be resumed), and a state that is not
//! consistent (array lengths, particle ids, neighbour list, finite values).

use std::borrow::Cow;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::math::Real;
use crate::particles::Particles;
use crate::simulation::{HeightResult, SimState};

/// Name of the checkpoint file in the run folder.
pub const FILE_NAME: &str = "checkpoint.bin";

/// The format this version writes and the only one it reads.
pub const FORMAT_VERSION: u32 = 3;

/// The header line starts with this, the version follows (`1\n` in the
/// files of the first format, which had no checksum).
const MAGIC: &[u8] = b"TOWSPREAD-CHECKPOINT-";

/// At most this many digits of version.
const VERSION_DIGITS: usize = 9;

/// The names of the float arrays of [`Particles`], in payload order.
pub const FLOAT_ARRAYS: [&str; 20] = Particles::FLOAT_ARRAYS;

/// A run's progress: the stages done and the state after the last one.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The settling stage's result.
    pub settled: HeightResult,
    /// One per finished height, in order.
    pub results: Vec<HeightResult>,
    /// The state after the last finished stage.
    pub state: SimState,
}

/// The payload (borrowed when writing, owned when read).
#[derive(Serialize, Deserialize)]
struct Payload<'a> {
    settled: Cow<'a, HeightResult>,
    results: Cow<'a, [HeightResult]>,
    state: State<'a>,
}

/// [`SimState`] as stored: the particle arrays, then the neighbour list.
#[derive(Serialize, Deserialize)]
struct State<'a> {
    id: Cow<'a, [u32]>,
    /// In the order of [`FLOAT_ARRAYS`].
    floats: Vec<Cow<'a, [Real]>>,
    list_start: Cow<'a, [u32]>,
    list_nbr: Cow<'a, [u32]>,
    list_x_ref: Cow<'a, [Real]>,
    list_y_ref: Cow<'a, [Real]>,
    list_rebuilds: u64,
    cohesion_reference: Real,
    /// The frictional contacts' pairs (ids) and stretches.
    contact_ids: Cow<'a, [(u32, u32)]>,
    contact_slide: Vec<Real>,
    contact_roll: Vec<Real>,
}

/// Why a file's bytes are not a checkpoint this version can resume.
enum Refusal {
    Truncated(String),
    Corrupted(String),
    Older(u32),
    Newer(u32),
}

impl Refusal {
    fn message(self, origin: &str) -> String {
        match self {
            Refusal::Truncated(what) => format!(
                "{origin}: the checkpoint is truncated ({what}) and cannot be resumed; start the run again"
            ),
            Refusal::Corrupted(what) => format!(
                "{origin}: the checkpoint is corrupted ({what}) and cannot be resumed; start the run again"
            ),
            Refusal::Older(v) => format!(
                "{origin}: the checkpoint was written by an older version of towspread \
                 (checkpoint format {v}, this version reads format {FORMAT_VERSION}) and cannot \
                 be resumed; start the run again"
            ),
            Refusal::Newer(v) => format!(
                "{origin}: the checkpoint was written by a newer version of towspread \
                 (checkpoint format {v}, this version reads format {FORMAT_VERSION}) and cannot \
                 be resumed by this one; resume it with that version or start the run again"
            ),
        }
    }
}

/// The header line of this format.
fn header_line() -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(FORMAT_VERSION.to_string().as_bytes());
    b.push(b'\n');
    b
}

/// The payload of a file (its header checked), or why there is none.
fn payload(bytes: &[u8]) -> Result<&[u8], Refusal> {
    let truncated = |what: &str| Refusal::Truncated(what.into());
    let corrupted = |what: &str| Refusal::Corrupted(what.into());
    if bytes.is_empty() {
        return Err(truncated("empty file"));
    }
    let magic = &bytes[..bytes.len().min(MAGIC.len())];
    if magic != &MAGIC[..magic.len()] {
        return Err(corrupted("not a towspread checkpoint: wrong magic bytes"));
    }
    if bytes.len() <= MAGIC.len() {
        return Err(truncated("the header ends in the magic bytes"));
    }
    let rest = &bytes[MAGIC.len()..];
    let digits = rest.iter().take_while(|b| b.is_ascii_digit()).count();
    if digits == 0 || digits > VERSION_DIGITS {
        return Err(corrupted("no format version in the header"));
    }
    if digits == rest.len() {
        return Err(truncated("the header ends in the format version"));
    }
    if rest[digits] != b'\n' {
        return Err(corrupted("no line end after the format version"));
    }
    let version: u32 = std::str::from_utf8(&rest[..digits])
        .expect("ASCII digits")
        .parse()
        .map_err(|_| corrupted("format version out of range"))?;
    match version.cmp(&FORMAT_VERSION) {
        std::cmp::Ordering::Less => return Err(Refusal::Older(version)),
        std::cmp::Ordering::Greater => return Err(Refusal::Newer(version)),
        std::cmp::Ordering::Equal => {}
    }
    let rest = &rest[digits + 1..];
    if rest.len() < 12 {
        return Err(truncated(&format!(
            "{} of the header's 12 bytes of length and checksum",
            rest.len()
        )));
    }
    let len = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(rest[8..12].try_into().expect("4 bytes"));
    let data = &rest[12..];
    if (data.len() as u64) < len {
        return Err(truncated(&format!(
            "{} of {len} bytes of payload",
            data.len()
        )));
    }
    if data.len() as u64 > len {
        return Err(corrupted(&format!(
            "{} bytes after the {len}-byte payload",
            data.len() as u64 - len
        )));
    }
    let found = crc32fast::hash(data);
    if found != crc {
        return Err(corrupted(&format!(
            "checksum mismatch: the header says {crc:08x}, the payload has {found:08x}"
        )));
    }
    Ok(data)
}

/// Everything a restore needs to hold, checked without the case (the
/// checksum guards against damage; this against a file that was written
/// wrong or made by hand).
/// The contacts' history from a checkpoint's columns.
fn contact_history(
    ids: Vec<(u32, u32)>,
    slide: Vec<Real>,
    roll: Vec<Real>,
) -> Result<crate::force::history::PairHistory, String> {
    if slide.len() != ids.len() || roll.len() != ids.len() {
        return Err(format!(
            "{} contact pairs with {} and {} stretches",
            ids.len(),
            slide.len(),
            roll.len()
        ));
    }
    if let Some(v) = slide.iter().chain(&roll).find(|v| !v.is_finite()) {
        return Err(format!("a non-finite contact stretch ({v})"));
    }
    let states = slide
        .into_iter()
        .zip(roll)
        .map(|(slide, roll)| crate::force::tangential::Stretch { slide, roll })
        .collect();
    let mut history = crate::force::history::PairHistory::default();
    *history.stretch_mut() = crate::force::history::ContactStore::from_entries(ids, states);
    Ok(history)
}

fn check_state(s: &SimState) -> Result<(), String> {
    let p = &s.particles;
    let n = p.id.len();
    if n == 0 {
        return Err("no particles".into());
    }
    for (name, a) in FLOAT_ARRAYS.iter().zip(Particles::float_arrays(p)) {
        if a.len() != n {
            return Err(format!("{} values of `{name}` for {n} particles", a.len()));
        }
        if let Some(v) = a.iter().find(|v| !v.is_finite()) {
            return Err(format!("a non-finite `{name}` ({v})"));
        }
    }
    for (name, a) in [
        ("radius", &p.radius),
        ("mass", &p.mass),
        ("inv_mass", &p.inv_mass),
    ] {
        if let Some(v) = a.iter().find(|&&v| v <= 0.0) {
            return Err(format!("a `{name}` that is not positive ({v})"));
        }
    }
    let mut seen = vec![false; n];
    for &id in &p.id {
        match seen.get_mut(id as usize) {
            Some(s) if !*s => *s = true,
            _ => return Err(format!("particle id {id} out of range or repeated")),
        }
    }
    let list_ok = s.list_start.len() == n + 1
        && s.list_x_ref.len() == n
        && s.list_y_ref.len() == n
        && s.list_start.windows(2).all(|w| w[0] <= w[1])
        && s.list_start[n] as usize == s.list_nbr.len()
        && s.list_nbr.iter().all(|&j| (j as usize) < n)
        && s.list_x_ref
            .iter()
            .chain(&s.list_y_ref)
            .all(|v| v.is_finite());
    if !list_ok {
        return Err(format!(
            "an inconsistent neighbour list for {n} particles ({} starts, {} pairs)",
            s.list_start.len(),
            s.list_nbr.len()
        ));
    }
    if !s.cohesion_reference.is_finite() {
        return Err(format!(
            "a non-finite cohesion reference ({})",
            s.cohesion_reference
        ));
    }
    Ok(())
}

impl Checkpoint {
    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let s = &self.state;
        let payload = Payload {
            settled: Cow::Borrowed(&self.settled),
            results: Cow::Borrowed(&self.results),
            state: State {
                id: Cow::Borrowed(&s.particles.id),
                floats: Particles::float_arrays(&s.particles)
                    .into_iter()
                    .map(|a| Cow::Borrowed(a.as_slice()))
                    .collect(),
                list_start: Cow::Borrowed(&s.list_start),
                list_nbr: Cow::Borrowed(&s.list_nbr),
                list_x_ref: Cow::Borrowed(&s.list_x_ref),
                list_y_ref: Cow::Borrowed(&s.list_y_ref),
                list_rebuilds: s.list_rebuilds,
                cohesion_reference: s.cohesion_reference,
                contact_ids: Cow::Borrowed(s.history.stretch().entries().0),
                contact_slide: s
                    .history
                    .stretch()
                    .states()
                    .iter()
                    .map(|t| t.slide)
                    .collect(),
                contact_roll: s
                    .history
                    .stretch()
                    .states()
                    .iter()
                    .map(|t| t.roll)
                    .collect(),
            },
        };
        let data = rmp_serde::to_vec_named(&payload).expect("a checkpoint serialises");
        let mut b = header_line();
        b.reserve(12 + data.len());
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
        b.extend_from_slice(&crc32fast::hash(&data).to_le_bytes());
        b.extend_from_slice(&data);
        b
    }

    /// Parse a file's bytes (`origin` names it in errors).
    pub fn decode(bytes: &[u8], origin: &str) -> Result<Self, String> {
        let data = payload(bytes).map_err(|r| r.message(origin))?;
        let corrupted = |what: String| Refusal::Corrupted(what).message(origin);
        let mut de = rmp_serde::Deserializer::new(std::io::Cursor::new(data));
        let p = Payload::deserialize(&mut de)
            .map_err(|e| corrupted(format!("the payload does not decode: {e}")))?;
        if de.position() != data.len() as u64 {
            return Err(corrupted("bytes after the payload's end".into()));
        }
        let st = p.state;
        if st.floats.len() != FLOAT_ARRAYS.len() {
            return Err(corrupted(format!(
                "{} particle arrays, expected {}",
                st.floats.len(),
                FLOAT_ARRAYS.len()
            )));
        }
        let mut particles = Particles {
            id: st.id.into_owned(),
            ..Default::default()
        };
        for (a, v) in Particles::float_arrays_mut(&mut particles)
            .into_iter()
            .zip(st.floats)
        {
            *a = v.into_owned();
        }
        let state = SimState {
            particles,
            list_start: st.list_start.into_owned(),
            list_nbr: st.list_nbr.into_owned(),
            list_x_ref: st.list_x_ref.into_owned(),
            list_y_ref: st.list_y_ref.into_owned(),
            list_rebuilds: st.list_rebuilds,
            cohesion_reference: st.cohesion_reference,
            history: contact_history(
                st.contact_ids.into_owned(),
                st.contact_slide,
                st.contact_roll,
            )
            .map_err(corrupted)?,
        };
        check_state(&state).map_err(|e| corrupted(format!("the saved state has {e}")))?;
        Ok(Self {
            settled: p.settled.into_owned(),
            results: p.results.into_owned(),
            state,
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

    /// A real checkpoint after settling and one height, with non-finite
    /// numbers (a NaN with a payload among them) in its results.
    fn real() -> Checkpoint {
        let mut sim = small();
        let settled = sim.settle().unwrap();
        let mut r = sim.run_height(0).unwrap();
        r.stop_measure = Real::INFINITY;
        r.max_residual = Real::NEG_INFINITY;
        r.balance.net_x_n = Real::NAN;
        r.balance.tension_y_n = Real::from_bits(0xfff4_0000_dead_beef);
        let mut state = sim.state();
        // Odd but finite values survive too.
        state.particles.vx[0] = -0.0;
        state.particles.vy[0] = Real::from_bits(1);
        Checkpoint {
            settled,
            results: vec![r],
            state,
        }
    }

    /// A frictional run's checkpoint keeps every contact's stretches, the
    /// disks' turns and the bar contacts' stretches, bit for bit.
    #[test]
    fn a_frictional_checkpoint_keeps_its_stretches() {
        let case = Case::default_case(&[
            "model.particles=40".into(),
            "setup.heights_mm=[5]".into(),
            "model.friction=0.3".into(),
            "model.bar_friction=0.3".into(),
            "model.rolling_friction=0.05".into(),
        ])
        .unwrap();
        let mut sim = Simulation::new(case.spec()).unwrap();
        let settled = sim.settle().unwrap();
        let state = sim.state();
        let stretches = state.history.stretch().states();
        assert!(stretches.iter().filter(|s| s.slide != 0.0).count() > 10);
        assert!(stretches.iter().any(|s| s.roll != 0.0));
        assert!(state.particles.turn.iter().any(|&u| u != 0.0));
        assert!(state.particles.bar_slide.iter().any(|&s| s != 0.0));
        let c = Checkpoint {
            settled,
            results: vec![],
            state,
        };
        let back = Checkpoint::decode(&c.encode(), "t").unwrap();
        assert_eq!(back.state, c.state);
    }

    fn json(r: &[HeightResult]) -> String {
        serde_json::to_string(r).unwrap()
    }

    #[test]
    fn a_checkpoint_round_trips_bit_for_bit() {
        let c = real();
        let bytes = c.encode();
        assert!(bytes.starts_with(b"TOWSPREAD-CHECKPOINT-3\n"));
        let back = Checkpoint::decode(&bytes, "t").unwrap();
        assert_eq!(back.state, c.state);
        // Everything but the (unsaved) relaxation history.
        let mut settled = c.settled.clone();
        settled.history.clear();
        assert_eq!(back.settled, settled);
        let (a, b) = (&back.results[0], &c.results[0]);
        for (x, y) in [
            (a.balance.net_x_n, b.balance.net_x_n),
            (a.balance.tension_y_n, b.balance.tension_y_n),
            (a.stop_measure, b.stop_measure),
            (a.max_residual, b.max_residual),
            (a.spread_mm, b.spread_mm),
        ] {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        assert_eq!(json(&back.results), json(&c.results));
        for (x, y) in Particles::float_arrays(&back.state.particles)
            .iter()
            .zip(Particles::float_arrays(&c.state.particles))
        {
            assert!(x.iter().zip(y).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        // Encoding again gives the same bytes.
        assert_eq!(back.encode(), bytes);
    }

    /// Every single-byte change anywhere, header or payload, is refused.
    #[test]
    fn a_flipped_byte_anywhere_is_refused() {
        let bytes = real().encode();
        assert!(bytes.len() > 1000, "{}", bytes.len());
        for at in 0..bytes.len() {
            for mask in [0x01u8, 0x80, 0xff] {
                let mut bad = bytes.clone();
                bad[at] ^= mask;
                let e = match Checkpoint::decode(&bad, "dir/checkpoint.bin") {
                    Ok(_) => panic!("byte {at} ^ {mask:#x} of {} accepted", bytes.len()),
                    Err(e) => e,
                };
                assert!(e.starts_with("dir/checkpoint.bin: "), "{e}");
                assert!(
                    e.contains("corrupted")
                        || e.contains("truncated")
                        || e.contains("version of towspread"),
                    "byte {at}: {e}"
                );
                // The payload is guarded by its checksum.
                if at >= header_line().len() + 12 {
                    assert!(e.contains("corrupted (checksum mismatch"), "byte {at}: {e}");
                }
            }
        }
    }

    #[test]
    fn a_truncated_or_extended_file_is_refused() {
        let bytes = real().encode();
        for len in 0..bytes.len() {
            let e = Checkpoint::decode(&bytes[..len], "f").unwrap_err();
            assert!(e.contains("f: the checkpoint is truncated"), "{len}: {e}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        let e = Checkpoint::decode(&longer, "f").unwrap_err();
        assert!(e.contains("corrupted"), "{e}");
        for garbage in [
            &b"garbage"[..],
            b"\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0",
            b"TOWSPREAD-CHECKPOINT-x\n",
        ] {
            let e = Checkpoint::decode(garbage, "f").unwrap_err();
            assert!(e.contains("f: the checkpoint is corrupted"), "{e}");
        }
    }

    #[test]
    fn other_format_versions_are_refused_as_older_or_newer() {
        // A file of the first format (no checksum): magic, a TOML length
        // and text, then the state.
        let mut legacy = b"TOWSPREAD-CHECKPOINT-1\n".to_vec();
        legacy.extend_from_slice(&5u64.to_le_bytes());
        legacy.extend_from_slice(b"a = 1");
        legacy.extend_from_slice(&[0; 64]);
        let e = Checkpoint::decode(&legacy, "old/checkpoint.bin").unwrap_err();
        assert!(
            e.starts_with("old/checkpoint.bin: ")
                && e.contains("written by an older version of towspread")
                && e.contains("cannot be resumed")
                && e.contains("start the run again"),
            "{e}"
        );
        let mut future = real().encode();
        future[MAGIC.len()] = b'4';
        let e = Checkpoint::decode(&future, "new").unwrap_err();
        assert!(
            e.contains("written by a newer version of towspread") && e.contains("format 4"),
            "{e}"
        );
        let e = Checkpoint::decode(b"TOWSPREAD-CHECKPOINT-17\nanything", "new").unwrap_err();
        assert!(
            e.contains("newer version") && e.contains("format 17"),
            "{e}"
        );
    }

    /// A payload with a valid checksum but an impossible state (a file
    /// written wrong) is refused too.
    #[test]
    fn an_inconsistent_state_is_refused() {
        let c = real();
        let mut cases: Vec<(Checkpoint, &str)> = Vec::new();
        let mut d = c.clone();
        d.state.particles.id[1] = d.state.particles.id[0];
        cases.push((d, "repeated"));
        let mut d = c.clone();
        d.state.particles.tension.pop();
        cases.push((d, "`tension`"));
        let mut d = c.clone();
        d.state.particles.x[3] = Real::NAN;
        cases.push((d, "non-finite `x`"));
        let mut d = c.clone();
        d.state.particles.mass[2] = 0.0;
        cases.push((d, "`mass`"));
        let mut d = c.clone();
        d.state.list_nbr.push(0);
        cases.push((d, "neighbour list"));
        let mut d = c.clone();
        d.state.list_start.pop();
        cases.push((d, "neighbour list"));
        let mut d = c.clone();
        *d.state.list_nbr.last_mut().unwrap() = 40;
        cases.push((d, "neighbour list"));
        for (d, needle) in cases {
            let e = Checkpoint::decode(&d.encode(), "f").unwrap_err();
            assert!(
                e.contains("corrupted") && e.contains(needle),
                "{needle}: {e}"
            );
        }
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
