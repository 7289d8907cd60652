//! Property-based fuzzing of the case parser and validator: arbitrary
//! text, mutations of the default case and arbitrary `--set` strings may
//! be refused, but must never panic; a case that is accepted must build a
//! simulation and its force field at every height without panicking.
//!
//! CI runs proptest's default number of cases (256 per property; raise
//! with `PROPTEST_CASES`). A long run, e.g. ten minutes:
//!
//! ```text
//! FUZZ_REPORT=1 PROPTEST_CASES=1000000 timeout 600 cargo test --release --test fuzz_case -- --nocapture
//! ```
//!
//! prints the cases executed so far every 10 000 cases per property.

use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use towspread::case::{Case, DEFAULT_CASE, apply_set, parse_table};
use towspread::simulation::Simulation;

static EXECUTED: [AtomicU64; 4] = [const { AtomicU64::new(0) }; 4];
/// Cases whose text was accepted as a valid case (so `exercise` ran).
static ACCEPTED: AtomicU64 = AtomicU64::new(0);

fn count(property: usize) {
    let n = EXECUTED[property].fetch_add(1, Ordering::Relaxed) + 1;
    if n.is_multiple_of(10_000) && std::env::var_os("FUZZ_REPORT").is_some() {
        let total: u64 = EXECUTED.iter().map(|c| c.load(Ordering::Relaxed)).sum();
        eprintln!(
            "fuzz property {property}: {n} cases (all properties {total}, accepted {})",
            ACCEPTED.load(Ordering::Relaxed)
        );
    }
}

/// Everything downstream of an accepted case: its sweep, its SI spec, the
/// simulation (particles drawn, stiffness and time step derived) and the
/// force field at every height. Skipped for huge particle counts (time).
fn exercise(case: &Case) {
    let variants = case
        .variants()
        .expect("an accepted case has valid variants");
    for v in variants.iter().take(3) {
        let spec = v.case.spec();
        if spec.particles > 1000 || spec.material.filaments > 10_000_000 {
            continue;
        }
        if let Ok(sim) = Simulation::new(spec) {
            for &h in &sim.spec.heights {
                let _ = sim.field(h, sim.spec.solver.virtual_damping);
            }
        }
    }
}

fn load(text: &str, sets: &[String]) {
    if let Ok(case) = Case::from_toml(text, "fuzz", sets) {
        ACCEPTED.fetch_add(1, Ordering::Relaxed);
        exercise(&case);
    }
}

/// Every key of the default case, dotted (the keys `--set` reaches).
fn keys() -> Vec<String> {
    let case = Case::default_case(&[]).unwrap();
    let table = toml::Table::try_from(&case).unwrap();
    let mut out = Vec::new();
    fn walk(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(t, &path, out),
                _ => out.push(path),
            }
        }
    }
    walk(&table, "", &mut out);
    out.extend(
        [
            "model.twist_deg",
            "model.twist_per_m",
            "solver.stiffness_n_per_m",
            "solver.fire_matched_stage",
            "solver.fire_coarse_gain",
            "solver.fire_finish",
        ]
        .map(String::from),
    );
    out
}

/// Values that probe the edges: zero, signs, huge and tiny, non-finite,
/// wrong types, empty and nested collections.
fn edge_value() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("0".to_string()),
        Just("-0.0".to_string()),
        Just("-1".to_string()),
        Just("1".to_string()),
        Just("2".to_string()),
        Just("0.5".to_string()),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("1e-308".to_string()),
        Just("5e-324".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("9223372036854775807".to_string()),
        Just("-9223372036854775808".to_string()),
        Just("4294967296".to_string()),
        Just("true".to_string()),
        Just("\"\"".to_string()),
        Just("\"fire\"".to_string()),
        Just("\"damped\"".to_string()),
        Just("\"strain\"".to_string()),
        Just("\"twisted\"".to_string()),
        Just("\"bundle\"".to_string()),
        Just("\"normal\"".to_string()),
        Just("\"bidisperse\"".to_string()),
        Just("\"equivalent_bidisperse\"".to_string()),
        Just("[]".to_string()),
        Just("[5, 10]".to_string()),
        Just("[10, 5]".to_string()),
        Just("[1e-9, 1e9]".to_string()),
        Just("[\"svg\"]".to_string()),
        Just("{}".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("1979-05-27T07:32:00Z".to_string()),
        (-1e6f64..1e6).prop_map(|v| v.to_string()),
        (0u64..100_000).prop_map(|v| v.to_string()),
        proptest::collection::vec(-100.0f64..1000.0, 0..5).prop_map(|v| format!("{v:?}")),
        "\\PC{0,12}",
    ]
}

/// A mutation of a text: insert, delete or replace characters.
#[derive(Clone, Debug)]
enum Edit {
    Insert(usize, String),
    Delete(usize, usize),
    Replace(usize, char),
}

fn edit() -> impl Strategy<Value = Edit> {
    let piece = prop_oneof![
        Just("[".to_string()),
        Just("]".to_string()),
        Just("=".to_string()),
        Just("\"".to_string()),
        Just("\n".to_string()),
        Just("#".to_string()),
        Just(".".to_string()),
        Just("-".to_string()),
        Just("[[x]]\n".to_string()),
        Just("[sweep]\n\"model.seed\" = [1, 2]\n".to_string()),
        Just("[sweep]\n\"setup.heights_mm\" = [[5], []]\n".to_string()),
        "\\PC{0,6}",
    ];
    prop_oneof![
        (any::<usize>(), piece).prop_map(|(at, s)| Edit::Insert(at, s)),
        (any::<usize>(), 1usize..20).prop_map(|(at, n)| Edit::Delete(at, n)),
        (any::<usize>(), any::<char>()).prop_map(|(at, c)| Edit::Replace(at, c)),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for e in edits {
        let len = chars.len().max(1);
        match e {
            Edit::Insert(at, s) => {
                let at = at % (chars.len() + 1);
                chars.splice(at..at, s.chars());
            }
            Edit::Delete(at, n) => {
                let at = at % len;
                let end = (at + n).min(chars.len());
                if at < end {
                    chars.drain(at..end);
                }
            }
            Edit::Replace(at, c) => {
                if !chars.is_empty() {
                    let at = at % chars.len();
                    chars[at] = *c;
                }
            }
        }
    }
    chars.into_iter().collect()
}

proptest! {
    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,300}") {
        count(0);
        load(&text, &[]);
        let mut t = toml::Table::new();
        let _ = apply_set(&mut t, &text);
        let _ = parse_table(&text, "fuzz");
    }

    #[test]
    fn mutated_default_cases_never_panic(edits in proptest::collection::vec(edit(), 1..6)) {
        count(1);
        load(&apply(DEFAULT_CASE, &edits), &[]);
    }

    #[test]
    fn a_value_replaced_at_any_key_never_panics(
        picks in proptest::collection::vec((any::<proptest::sample::Index>(), edge_value()), 1..4)
    ) {
        count(2);
        let keys = keys();
        let sets: Vec<String> = picks
            .iter()
            .map(|(i, v)| format!("{}={v}", keys[i.index(keys.len())]))
            .collect();
        load(DEFAULT_CASE, &sets);
        // The same values written into the file instead of --set.
        let mut text = DEFAULT_CASE.to_string();
        for s in &sets {
            let (key, value) = s.split_once('=').unwrap();
            let (table, leaf) = key.rsplit_once('.').unwrap_or(("", key));
            if table.is_empty() {
                text = format!("{leaf} = {value}\n{text}");
            } else {
                text.push_str(&format!("\n[{table}]\n{leaf} = {value}\n"));
            }
        }
        load(&text, &[]);
    }

    #[test]
    fn arbitrary_set_strings_never_panic(
        key in prop_oneof!["[a-z_.]{0,30}", "\\PC{0,20}"],
        sep in prop_oneof![Just("="), Just(""), Just("=="), Just(" = ")],
        value in prop_oneof![edge_value(), "\\PC{0,30}"],
    ) {
        count(3);
        load(DEFAULT_CASE, &[format!("{key}{sep}{value}")]);
    }
}

#[test]
fn edits_apply_as_described() {
    let t = apply(
        "abcdef",
        &[
            Edit::Delete(1, 2),
            Edit::Insert(0, "X".into()),
            Edit::Replace(1, 'Y'),
        ],
    );
    assert_eq!(t, "XYdef");
    assert!(keys().contains(&"solver.time_step_fraction".to_string()));
    assert!(keys().contains(&"setup.heights_mm".to_string()));
}
