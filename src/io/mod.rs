//! Outputs: snapshots, the diagnostics log, the run summary and pictures.

pub mod atomic;
pub mod binary;
pub mod diagnostics;
pub mod fields;
pub mod hdf5;
pub mod ics;
pub mod plot;
pub mod render;
pub mod snapshot;
