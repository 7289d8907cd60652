//! Joining the shards of a study (`towspread merge OUT DIR...`): every
//! shard's runs copied into one folder, which then holds the study as if
//! it had run in one piece; its tables (`sweep.csv`, each ensemble's
//! `ensemble.csv`, `summary.json` and picture) are made by continuing it,
//! which reads every finished run back and runs nothing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::study::{CASE_COPY, INITIAL_COPY, MEASUREMENTS_COPY, SHARD_RECORD, ShardRecord};
use super::{RunError, Study, is_complete};

/// Copy the runs of the shard folders `shards` (each written by
/// `towspread run --shard i/n`, all of one study, every shard once, every
/// run finished) into `out` (absent or empty), and return the study there,
/// to be run to write its tables. Nothing is copied when a check fails.
pub fn merge_shards(out: &Path, shards: &[PathBuf]) -> Result<Study, RunError> {
    if shards.is_empty() {
        return Err(RunError::Input(
            "merge: give the shard folders to join".into(),
        ));
    }
    if out.exists()
        && std::fs::read_dir(out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(true)
    {
        return Err(RunError::Input(format!(
            "merge: {} exists and is not empty (give a new folder)",
            out.display()
        )));
    }
    let mut case_text: Option<(String, &Path)> = None;
    let mut seen: BTreeMap<usize, &Path> = BTreeMap::new();
    let mut count = None;
    let mut runs: Vec<(String, &Path)> = Vec::new();
    for dir in shards {
        let case_path = dir.join(CASE_COPY);
        let text =
            std::fs::read_to_string(&case_path).map_err(|e| RunError::read(&case_path, e))?;
        match &case_text {
            None => case_text = Some((text, dir)),
            Some((first, from)) if *first != text => {
                return Err(RunError::Input(format!(
                    "merge: {} and {} hold different studies (their {CASE_COPY} differ)",
                    from.display(),
                    dir.display()
                )));
            }
            Some(_) => {}
        }
        let record_path = dir.join(SHARD_RECORD);
        let record: ShardRecord = std::fs::read_to_string(&record_path)
            .map_err(|e| RunError::read(&record_path, e))
            .and_then(|t| {
                serde_json::from_str(&t).map_err(|e| {
                    RunError::Input(format!(
                        "{}: not a shard record: {e}",
                        record_path.display()
                    ))
                })
            })?;
        let shard = record.shard;
        if *count.get_or_insert(shard.count) != shard.count {
            return Err(RunError::Input(format!(
                "merge: {} is shard {}/{}, the others are of {}",
                dir.display(),
                shard.index,
                shard.count,
                count.unwrap_or_default()
            )));
        }
        if let Some(other) = seen.insert(shard.index, dir) {
            return Err(RunError::Input(format!(
                "merge: {} and {} are both shard {}/{}",
                other.display(),
                dir.display(),
                shard.index,
                shard.count
            )));
        }
        for label in record.runs {
            let run = if label.is_empty() {
                dir.clone()
            } else {
                dir.join(&label)
            };
            if !is_complete(&run) {
                return Err(RunError::Input(format!(
                    "merge: run {} of shard {}/{} is not finished (continue it: towspread run --resume {})",
                    if label.is_empty() {
                        "(the case)"
                    } else {
                        label.as_str()
                    },
                    shard.index,
                    shard.count,
                    dir.display()
                )));
            }
            runs.push((label, dir));
        }
    }
    let count = count.unwrap_or_default();
    if let Some(missing) = (1..=count).find(|i| !seen.contains_key(i)) {
        return Err(RunError::Input(format!(
            "merge: shard {missing}/{count} is missing"
        )));
    }
    let (_, first) = case_text.expect("at least one shard");
    std::fs::create_dir_all(out).map_err(|e| RunError::write(out, e))?;
    for name in [CASE_COPY, INITIAL_COPY, MEASUREMENTS_COPY] {
        let from = first.join(name);
        if from.is_file() {
            std::fs::copy(&from, out.join(name))
                .map_err(|e| RunError::write(&out.join(name), e))?;
        }
    }
    for (label, dir) in &runs {
        if label.is_empty() {
            // The case alone: its run is the shard's folder itself.
            copy_tree(dir, out, &[CASE_COPY, SHARD_RECORD])?;
        } else {
            copy_tree(&dir.join(label), &out.join(label), &[])?;
        }
    }
    Study::resume(out, None)
}

/// Copy the folder `from` into `to` (created), leaving out the top-level
/// files named in `skip`.
fn copy_tree(from: &Path, to: &Path, skip: &[&str]) -> Result<(), RunError> {
    std::fs::create_dir_all(to).map_err(|e| RunError::write(to, e))?;
    let entries = std::fs::read_dir(from).map_err(|e| RunError::read(from, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| RunError::read(from, e))?;
        let name = entry.file_name();
        if skip.iter().any(|s| name == *s) {
            continue;
        }
        let (src, dst) = (entry.path(), to.join(&name));
        if src.is_dir() {
            copy_tree(&src, &dst, &[])?;
        } else if !dst.exists() {
            std::fs::copy(&src, &dst).map_err(|e| RunError::write(&dst, e))?;
        }
    }
    Ok(())
}
