//! The integration tests, built as one binary so that the engine is compiled for them once:
//! `cargo test --release --test suite` runs them all, `... --test suite fuzz::` one file's.

mod checkpoint;
mod cli;
mod common;
mod cooling;
mod engine;
mod fuzz;
mod gravity;
mod potentials;
mod shock_tubes;
mod stress;
mod vacuum;
