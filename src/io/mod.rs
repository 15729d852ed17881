//! Outputs: snapshots, the diagnostics log, the run summary and pictures.

pub mod atomic;
pub mod diagnostics;
pub mod plot;
pub mod snapshot;
