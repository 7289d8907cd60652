//! `run --resume` refuses a damaged checkpoint, or one written by another
//! version, with exit code 2 and a message naming the file, and changes
//! nothing in the folder.

mod bin;
use bin::{text, towspread_with as towspread};

#[test]
fn resume_refuses_a_damaged_or_foreign_checkpoint_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let o = towspread(
        &[
            "run",
            "--quiet",
            "--out",
            "part",
            "--set",
            "model.particles=40",
            "--set",
            "setup.heights_mm=[5, 10]",
            "--set",
            "output.plots=false",
            "--set",
            "output.vtk=false",
            "--set",
            "output.fields=false",
        ],
        tmp.path(),
        &[("TOWSPREAD_STOP_AFTER_HEIGHTS", "1")],
    );
    assert_eq!(o.status.code(), Some(130), "{}", text(&o));
    let part = tmp.path().join("part");
    let file = part.join("checkpoint.bin");
    let good = std::fs::read(&file).unwrap();
    let summary = std::fs::read(part.join("summary.json")).unwrap();

    let mut flipped = good.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x10;
    let mut legacy = b"TOWSPREAD-CHECKPOINT-1\n".to_vec();
    legacy.extend_from_slice(&good[good.len() / 3..]);
    let mut future = good.clone();
    future[b"TOWSPREAD-CHECKPOINT-".len()] = b'9';
    for (bytes, needle) in [
        (flipped, "the checkpoint is corrupted (checksum mismatch"),
        (
            good[..good.len() - 7].to_vec(),
            "the checkpoint is truncated",
        ),
        (
            b"not a checkpoint at all".to_vec(),
            "the checkpoint is corrupted",
        ),
        (legacy, "written by an older version of towspread"),
        (future, "written by a newer version of towspread"),
    ] {
        std::fs::write(&file, &bytes).unwrap();
        let o = towspread(&["run", "--resume", "part", "--quiet"], tmp.path(), &[]);
        assert_eq!(o.status.code(), Some(2), "{needle}: {}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&file.display().to_string()) || err.contains("part/checkpoint.bin"),
            "{err}"
        );
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(err.contains("cannot be resumed"), "{err}");
        assert_eq!(std::fs::read(&file).unwrap(), bytes, "{needle}");
        assert_eq!(
            std::fs::read(part.join("summary.json")).unwrap(),
            summary,
            "{needle}"
        );
        assert!(!part.join("h_10mm").exists(), "{needle}");
    }
    // The intact checkpoint still resumes.
    std::fs::write(&file, &good).unwrap();
    let o = towspread(&["run", "--resume", "part", "--quiet"], tmp.path(), &[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(part.join("h_10mm").exists());
}
