//! Helpers shared by the integration tests.
#![allow(dead_code)]

use nebula::run::{ProgressMode, RunOptions};
use nebula::scenario::{self, Scenario};
use std::path::{Path, PathBuf};

/// Options of a run without progress output, writing into `out` if given.
pub fn quiet(out: Option<PathBuf>) -> RunOptions {
    RunOptions {
        out,
        progress: ProgressMode::Quiet,
        max_steps: None,
        interrupt: None,
    }
}

/// A scenario from inline RON text, with overrides.
pub fn parse(text: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scenario::parse(Path::new("inline.ron"), text, &sets).unwrap_or_else(|e| panic!("{e}"))
}

/// Load a shipped scenario with overrides.
pub fn shipped(name: &str, sets: &[&str]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    scenario::load(&path, &sets).unwrap_or_else(|e| panic!("{e}"))
}

/// A fresh, empty folder under the target directory.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The Toro test 5 set-up at `n` particles per unit length, to `end_time`.
pub fn toro5(n: usize, end_time: f64) -> Scenario {
    let dl = 1.0 / n as f64;
    let dr = dl * 5.99924 / 5.99242;
    shipped(
        "toro5_800.ron",
        &[
            &format!("regions.0.spacing={dl}"),
            &format!("regions.1.spacing={dr}"),
            &format!("end_time={end_time}"),
            "outputs.profile_plot=false",
            "outputs.every=null",
        ],
    )
}
