//! Shared by the tests that run the binary: running it in a folder and
//! reading what it printed.

use std::path::Path;
use std::process::{Command, Output};

/// `towspread ARGS` run in `dir`.
#[allow(dead_code)]
pub fn towspread(args: &[&str], dir: &Path) -> Output {
    towspread_with(args, dir, &[])
}

/// `towspread ARGS` run in `dir` with the environment variables `env`.
#[allow(dead_code)]
pub fn towspread_with(args: &[&str], dir: &Path, env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_towspread"));
    c.args(args).current_dir(dir);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("runs towspread")
}

/// Standard output, then standard error.
#[allow(dead_code)]
pub fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
