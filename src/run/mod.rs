//! Running a scenario: the plug-ins it asks for ([`registry`]), the driver loop ([`driver`]),
//! what it writes ([`outputs`]), the report ([`report`]) and the progress display
//! ([`progress`]).

pub mod checkpoint;
pub mod diagnostics;
pub mod driver;
pub mod memory;
pub mod outputs;
pub mod progress;
pub mod registry;
pub mod report;
pub mod step_log;

pub use driver::Simulation;
pub use memory::default_max_particles;
pub use outputs::gathers;
pub use progress::ProgressMode;
pub use report::Report;

use crate::dim::{DVec1, Vector};
use crate::io::atomic::write_atomic;
use crate::ranks::Ranks;
use glam::{DVec2, DVec3};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder; `None` writes nothing.
    pub out: Option<PathBuf>,
    pub progress: ProgressMode,
    /// Stop cleanly (final snapshot, summary) after this many steps.
    pub max_steps: Option<u64>,
    /// Set to the number of a signal received (SIGINT, SIGTERM): the run finishes its step,
    /// writes a checkpoint, a snapshot and the summary, and stops.
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
}

#[derive(Debug)]
pub enum RunError {
    /// The run went unphysical; the report and the final snapshot were written.
    Unphysical(Box<Report>),
    Output {
        path: PathBuf,
        error: String,
    },
    Setup(String),
    /// The scenario's regions cannot make their particles (a profile's value, a file's
    /// content): bad input, as a validation problem is, with its place in the scenario.
    Region(crate::scenario::init::InitError),
    /// A checkpoint that cannot be resumed: bad input.
    Input(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Unphysical(r) => {
                let failure = r.failure.as_ref().expect("an unphysical run has a failure");
                write!(f, "run stopped: {failure}")?;
                if let Some(last) = r.snapshots.last() {
                    write!(f, "; final snapshot {}", last.display())?;
                }
                Ok(())
            }
            RunError::Output { path, error } => write!(f, "{}: {error}", path.display()),
            RunError::Setup(m) | RunError::Input(m) => write!(f, "{m}"),
            RunError::Region(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

/// What a run writes into its output folder: only these, and the checkpoint's parts on
/// several ranks ([`checkpoint::part_of`]), are cleared by `--overwrite`.
pub const OUTPUT_ENTRIES: [&str; 8] = [
    "checkpoint",
    "scenario.ron",
    "summary.json",
    "diagnostics.csv",
    "measurements.csv",
    "profiles.png",
    "snapshots",
    "maps",
];

/// Make `dir` ready for a run: absent or empty is fine; a previous run's outputs are refused
/// unless `overwrite`, then cleared (so that no old snapshot stays beside the new ones). A
/// folder holding anything a run does not write is never cleared.
pub fn prepare_output(dir: &Path, overwrite: bool) -> Result<(), String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let names: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    if !overwrite {
        return Err(format!(
            "{}: the output folder is not empty ({} entries): choose another --out, or pass \
             --overwrite to clear a previous run's outputs",
            dir.display(),
            names.len()
        ));
    }
    let foreign: Vec<&String> = names
        .iter()
        .filter(|n| {
            !OUTPUT_ENTRIES.contains(&n.as_str())
                && !n.ends_with(".tmp")
                && checkpoint::part_of(n).is_none()
        })
        .collect();
    if let Some(first) = foreign.first() {
        return Err(format!(
            "{}: --overwrite clears only a run's outputs, and `{first}` is not one ({} such \
             entries): choose another --out",
            dir.display(),
            foreign.len()
        ));
    }
    for name in &names {
        let path = dir.join(name);
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.map_err(|e| format!("{}: cannot clear: {e}", path.display()))?;
    }
    Ok(())
}

/// Build and run a scenario in its dimension, with the plug-ins it asks for.
pub fn run_scenario(
    scenario: crate::scenario::Scenario,
    opts: &RunOptions,
) -> Result<Report, RunError> {
    fn go<V: Vector>(
        scenario: crate::scenario::Scenario,
        opts: &RunOptions,
    ) -> Result<Report, RunError> {
        Simulation::<V>::new(scenario, Vec::new())?.run(opts)
    }
    match scenario.dimension {
        1 => go::<DVec1>(scenario, opts),
        2 => go::<DVec2>(scenario, opts),
        _ => go::<DVec3>(scenario, opts),
    }
}

/// Go on with the run whose checkpoint is `file` (in its output folder, where the outputs
/// continue), in the checkpoint's dimension.
pub fn resume(file: &Path, opts: &RunOptions) -> Result<Report, RunError> {
    let bytes = std::fs::read(file)
        .map_err(|e| RunError::Input(format!("cannot read the checkpoint: {e}")))?;
    // The file and the checkpoint read from it are let go before the run goes on.
    fn go<V: Vector>(file: &Path, bytes: Vec<u8>, opts: &RunOptions) -> Result<Report, RunError> {
        let c = checkpoint::Checkpoint::<V>::load(file, &bytes, &Ranks::default())
            .map_err(RunError::Input)?;
        drop(bytes);
        let (mut sim, ledger) = Simulation::<V>::from_checkpoint(&c, Vec::new())?;
        drop(c);
        sim.resume(opts, ledger)
    }
    match checkpoint::dimension(&bytes).map_err(RunError::Input)? {
        1 => go::<DVec1>(file, bytes, opts),
        2 => go::<DVec2>(file, bytes, opts),
        _ => go::<DVec3>(file, bytes, opts),
    }
}

/// Write `bytes` to `path` through a temporary file, as every output is.
fn write(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    write_atomic(path, bytes).map_err(|e| RunError::Output {
        path: path.to_path_buf(),
        error: e.to_string(),
    })
}
