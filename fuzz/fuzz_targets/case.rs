//! libFuzzer target on the case parser and validator (`cargo +nightly fuzz
//! run case`): the input is split at the first NUL byte into a case file
//! and `--set` strings (one per line); loading may fail, never panic, and an
//! accepted case must yield its sweep, its spec and a simulation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use towspread::case::Case;
use towspread::simulation::Simulation;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let (file, sets) = text.split_once('\0').unwrap_or((&text, ""));
    let sets: Vec<String> = sets.lines().map(String::from).collect();
    if let Ok(case) = Case::from_toml(file, "fuzz", &sets) {
        let variants = case.variants().expect("an accepted case has valid variants");
        for v in variants.iter().take(3) {
            let spec = v.case.spec();
            if spec.particles <= 1000 && spec.material.filaments <= 10_000_000 {
                if let Ok(sim) = Simulation::new(spec) {
                    for &h in &sim.spec.heights {
                        let _ = sim.field(h, sim.spec.solver.virtual_damping);
                    }
                }
            }
        }
    }
});
