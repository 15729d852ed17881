//! Exact solutions used to verify runs.

pub mod riemann;

pub use riemann::Riemann;
