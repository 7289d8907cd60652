//! Sharded studies: a study split as `--shard i/n` into normal output
//! folders and joined by `merge` gives the files and numbers of the study
//! run in one piece, bit for bit (wall times aside); bad joins are refused.

mod common;

use std::path::{Path, PathBuf};

use towspread::case::Case;
use towspread::runner::{Outcome, Shard, Silent, Study, merge_shards};

/// A sweep of two values, each an ensemble of two seeds: four runs.
fn study_case() -> Case {
    let mut c = common::small_case(&[
        "model.particles=60",
        "setup.heights_mm=[5, 10]",
        "output.plots=false",
        "output.vtk=false",
        "ensemble.seeds=2",
    ]);
    c.sweep = Some(toml::from_str("\"model.cohesion\" = [0, 1]").unwrap());
    c
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// A file's text without its wall times: the `seconds` column of a CSV,
/// the timing lines of a summary.
fn untimed(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    if path.extension().is_some_and(|e| e == "csv") {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let Some(k) = header.iter().position(|h| *h == "seconds") else {
            return text;
        };
        std::iter::once(header.join(","))
            .chain(lines.map(|l| {
                let mut cells: Vec<&str> = l.split(',').collect();
                cells.remove(k);
                cells.join(",")
            }))
            .collect::<Vec<_>>()
            .join("\n")
    } else {
        text.lines()
            .filter(|l| !l.contains("seconds") && !l.contains("_s\""))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

#[test]
fn merged_shards_are_the_study_run_in_one_piece() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let Outcome::Sweep(expected) = Study::new(study_case(), &whole).run(&Silent).unwrap() else {
        panic!("a sweep");
    };
    assert_eq!(expected.runs, 4);
    let mut dirs = Vec::new();
    let mut held = 0;
    for i in 1..=3 {
        let dir = tmp.path().join(format!("shard{i}"));
        let shard = Shard { index: i, count: 3 };
        match Study::new(study_case(), &dir)
            .shard(shard)
            .run(&Silent)
            .unwrap()
        {
            Outcome::Shard(s) => {
                assert_eq!(s.shard, shard);
                assert!(s.failures.is_empty());
                held += s.runs;
            }
            other => panic!("a shard: {other:?}"),
        }
        assert!(!dir.join("sweep.csv").exists(), "a shard writes no table");
        dirs.push(dir);
    }
    assert_eq!(held, 4, "every run in one shard");
    let merged = tmp.path().join("merged");
    let Outcome::Sweep(joined) = merge_shards(&merged, &dirs).unwrap().run(&Silent).unwrap() else {
        panic!("a sweep");
    };
    assert_eq!(joined.ensembles, expected.ensembles);
    let (a, b) = (files(&whole), files(&merged));
    assert_eq!(a, b, "the same files");
    assert!(a.len() > 20, "{a:?}");
    for f in &a {
        if f.extension().is_some_and(|e| e == "bin") {
            continue; // checkpoints hold wall times
        }
        assert_eq!(
            untimed(&whole.join(f)),
            untimed(&merged.join(f)),
            "{}",
            f.display()
        );
    }
    // The tables without times are the same bytes.
    for f in [
        "sweep.csv",
        "model.cohesion=1/ensemble.csv",
        "model.cohesion=0/summary.json",
    ] {
        assert_eq!(
            std::fs::read(whole.join(f)).unwrap(),
            std::fs::read(merged.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn bad_joins_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let shard = |i: usize, case: Case| {
        let dir = tmp.path().join(format!("s{i}-{}", case.model.particles));
        Study::new(case, &dir)
            .shard(Shard { index: i, count: 2 })
            .run(&Silent)
            .unwrap();
        dir
    };
    let one = shard(1, study_case());
    let two = shard(2, study_case());
    let mut other = study_case();
    other.model.particles = 50;
    let foreign = shard(2, other);
    let err = |dirs: &[PathBuf], out: &str| match merge_shards(&tmp.path().join(out), dirs) {
        Err(e) => e.message().to_string(),
        Ok(_) => panic!("{dirs:?} merged"),
    };
    assert!(err(std::slice::from_ref(&one), "a").contains("shard 2/2 is missing"));
    assert!(err(&[one.clone(), one.clone()], "b").contains("are both shard 1/2"));
    assert!(err(&[one.clone(), foreign], "c").contains("different studies"));
    std::fs::create_dir_all(tmp.path().join("full")).unwrap();
    std::fs::write(tmp.path().join("full/x"), "").unwrap();
    assert!(err(&[one.clone(), two.clone()], "full").contains("not empty"));
    for (text, ok) in [
        ("2/3", true),
        ("0/3", false),
        ("4/3", false),
        ("3", false),
        ("a/b", false),
    ] {
        assert_eq!(Shard::parse(text).is_ok(), ok, "{text}");
    }
    // A failed merge wrote nothing.
    assert!(!tmp.path().join("a").exists());
    assert!(merge_shards(&tmp.path().join("ok"), &[two, one]).is_ok());
}
