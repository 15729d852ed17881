//! Exact solutions used to verify runs.

pub mod isothermal;
pub mod riemann;
pub mod sedov;
pub mod settings;
pub mod vacuum;

pub use riemann::Riemann;
pub use sedov::Sedov;
pub use vacuum::VacuumFan;
