//! Keys that are each in range but together derive an absurd run (a
//! non-finite or extreme stiffness, time step, mass or load, a slow mode
//! no run could relax, unstable damping) are bad input: refused before
//! anything runs, exit 2, nothing written, with a message naming the
//! derived quantity, the keys it comes from with their values, and what
//! is allowed.

mod bin;
use bin::towspread;

use towspread::case::{Case, CaseError};

/// `--set` overrides and the parts the message must hold.
const BAD: &[(&[&str], &[&str])] = &[
    (
        &["setup.weight_g=1e308"],
        &[
            "total tension T = 9.810e305 N",
            "setup.weight_g = 1e308",
            "between 1e-50 and 1e50 N",
        ],
    ),
    (
        &["setup.weight_g=1e-300"],
        &[
            "total tension T",
            "setup.weight_g = 1e-300",
            "between 1e-50 and 1e50 N",
        ],
    ),
    (
        &["tow.density_g_cm3=1e308"],
        &["particle mass m = inf kg/m", "tow.density_g_cm3 = 1e308"],
    ),
    (
        &["tow.density_g_cm3=1e-300"],
        &[
            "particle mass m",
            "tow.density_g_cm3 = 1e-300",
            "between 1e-50 and 1e50 kg/m",
        ],
    ),
    (
        &["tow.diameter_um=1e-300"],
        &[
            "particle radius a",
            "tow.diameter_um = 1e-300",
            "model.particles = 500",
        ],
    ),
    (
        &["tow.diameter_um=1e300"],
        &["particle radius a", "tow.diameter_um = 1e300"],
    ),
    (
        &["tow.filaments=9000000000000000000"],
        &[
            "radius of the tow's bundle",
            "tow.filaments = 9000000000000000000",
            "smaller than the clamp distance",
        ],
    ),
    (
        &["setup.clamp_distance_mm=1e300"],
        &[
            "largest expected contact force",
            "setup.clamp_distance_mm = 1e300",
        ],
    ),
    (
        &["solver.stiffness_n_per_m=1e308"],
        &[
            "contact stiffness k = 1.000e308 N/m",
            "solver.stiffness_n_per_m = 1e308",
            "between 1e-50 and 1e50 N/m",
        ],
    ),
    (
        &["solver.stiffness_n_per_m=1e-300"],
        &["contact stiffness k", "solver.stiffness_n_per_m = 1e-300"],
    ),
    (
        &["solver.max_overlap=1e-300"],
        &[
            "contact stiffness k",
            "solver.max_overlap = 1e-300",
            "setup.weight_g = 200",
        ],
    ),
    (
        &["solver.time_step_fraction=1e-300"],
        &[
            "time step Δt",
            "solver.time_step_fraction = 1e-300",
            "between 1e-50 and 1e50 s",
        ],
    ),
    (
        &["solver.stiffness_n_per_m=1e30"],
        &[
            "period of the lateral tension mode",
            "time steps",
            "solver.stiffness_n_per_m = 1e30",
            "at most 1e9 steps",
        ],
    ),
    (
        &["solver.virtual_damping=1e300"],
        &[
            "virtual damping per time step",
            "solver.virtual_damping = 1e300",
            "at most 1",
            "solver.virtual_damping at most 20952",
        ],
    ),
    (
        &["solver.settle_virtual_damping=1e9"],
        &[
            "virtual damping per time step",
            "solver.settle_virtual_damping = 1e9 at h = 1 mm",
        ],
    ),
    (
        &["solver.stiffness_n_per_m=1e-3"],
        &[
            "virtual damping per time step",
            "solver.settle_virtual_damping = 5",
        ],
    ),
    (
        &["tow.distribution=normal", "tow.diameter_sd_um=3"],
        &[
            "contact time of the lightest pair",
            "overdamped",
            "tow.diameter_sd_um = 3",
            "solver.restitution = 0.5",
            "ζ² = 0.04642",
        ],
    ),
    (
        &["tow.distribution=bidisperse", "tow.size_ratio=0.01"],
        &["contact time of the lightest pair", "tow.size_ratio = 0.01"],
    ),
    (
        &["model.tension=strain", "tow.modulus_gpa=1e-6"],
        &["mean filament strain", "tow.modulus_gpa = 1e-6", "below 1"],
    ),
    (
        &["model.tension=strain", "tow.modulus_gpa=1e308"],
        &[
            "lateral stiffness of the stretched filaments = inf N/m",
            "tow.modulus_gpa = 1e308",
            "at most the contact stiffness",
        ],
    ),
];

#[test]
fn absurd_derived_quantities_are_refused_before_the_run_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    for (sets, needles) in BAD {
        let mut args = vec!["run", "--quiet", "--out", "res"];
        for s in *sets {
            args.extend(["--set", s]);
        }
        let o = towspread(&args, tmp.path());
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {err}");
        assert!(err.contains("error: invalid "), "{sets:?}: {err}");
        for needle in *needles {
            assert!(
                err.contains(needle),
                "{sets:?}: message lacks `{needle}`: {err}"
            );
        }
        assert!(!tmp.path().join("res").exists(), "{sets:?}: wrote output");
        // `check` refuses it too, with the same message.
        let mut args = vec!["check"];
        for s in *sets {
            args.extend(["--set", s]);
        }
        let o = towspread(&args, tmp.path());
        assert_eq!(o.status.code(), Some(2), "check {sets:?}");
        assert_eq!(String::from_utf8_lossy(&o.stderr), err, "check {sets:?}");
    }
}

/// A particle count beyond memory is refused before anything is drawn.
#[test]
fn a_particle_count_beyond_memory_is_refused() {
    let e = Case::default_case(&[
        "tow.filaments=9223372036854775807".into(),
        "model.particles=9223372036854775807".into(),
    ])
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("model.particles") && e.contains("at most 10000000 particles"),
        "{e}"
    );
}

#[test]
fn derived_refusals_come_from_case_validate() {
    for (sets, needles) in BAD {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        match Case::default_case(&sets) {
            Err(e @ CaseError::Derived { .. }) => {
                assert!(e.to_string().contains(needles[0]), "{sets:?}: {e}");
            }
            other => panic!("{sets:?}: {other:?}"),
        }
    }
    // A swept value is checked the same way.
    let text = format!(
        "{}\n[sweep]\n\"setup.weight_g\" = [200, 1e308]\n",
        towspread::case::DEFAULT_CASE
    );
    let e = Case::from_toml(&text, "t", &[]).unwrap_err().to_string();
    assert!(
        e.contains("setup.weight_g = 1e308") && e.contains("total tension"),
        "{e}"
    );
}

/// Unusual but sound cases stay valid.
#[test]
fn sound_cases_near_the_edges_are_accepted() {
    for sets in [
        &[][..],
        &["setup.weight_g=1e-3"],
        &["setup.weight_g=1e6"],
        &["tow.density_g_cm3=1e-10"],
        &["tow.density_g_cm3=1e6"],
        &["solver.stiffness_n_per_m=1000"],
        &["solver.stiffness_n_per_m=1e12"],
        &["solver.time_step_fraction=1e-4"],
        &[
            "solver.virtual_damping=1000",
            "solver.settle_virtual_damping=1000",
        ],
        &["solver.restitution=1e-300"],
        &["setup.bar_radius_mm=1e-6"],
        &["setup.clamp_distance_mm=1e4"],
        &["model.tension=strain"],
        &["model.tension=strain", "model.extra_length_mm=300"],
        &["model.tension=strain", "tow.modulus_gpa=1e4"],
        &["tow.distribution=normal", "tow.diameter_sd_um=0.7"],
        &["tow.distribution=bidisperse", "tow.size_ratio=0.3"],
        &["model.particles=2"],
        &["model.particles=3000"],
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        if let Err(e) = Case::default_case(&sets) {
            panic!("{sets:?}: {e}");
        }
    }
    for f in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../cases")).unwrap() {
        let path = f.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            Case::from_file(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
}
