//! Files: snapshots and initial conditions, the binary layout of checkpoints, and pictures.

pub mod atomic;
pub mod binary;
pub mod fields;
pub mod hdf5;
pub mod ics;
pub mod map_spec;
pub mod plot;
pub mod render;
pub mod snapshot;
pub mod step_plot;
pub mod units;
