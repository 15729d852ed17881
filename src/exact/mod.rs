//! Exact solutions used to verify runs.

pub mod riemann;
pub mod vacuum;

pub use riemann::Riemann;
pub use vacuum::VacuumFan;
