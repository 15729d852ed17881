//! nebula: smoothed particle hydrodynamics for gravitational gas dynamics, on an ECS core.
//!
//! Conventions, fixed once for the whole code:
//! * units are the scenario's own (the paper's problems are dimensionless); `G` is a setting;
//! * `h` is the smoothing length and the cubic-spline kernel reaches `2h` ([`kernel`]);
//! * `u` is the specific internal energy (the paper's `e`), `p = (gamma - 1) rho u`;
//! * pair terms use the kernel average `(W(r, h_i) + W(r, h_j))/2` and `h_ij = (h_i + h_j)/2`
//!   in the viscosity, so every pair force is exactly antisymmetric ([`systems::hydro_forces`]);
//! * the density is a gather sum over `W(r, h_i)` ([`systems::density`]).

pub mod components;
pub mod dim;
pub mod domain;
pub mod exact;
pub mod gravity;
pub mod io;
pub mod kernel;
pub mod measure;
pub mod pairs;
pub mod particles;
pub mod plugin;
pub mod resources;
pub mod run;
pub mod scenario;
pub mod schedule;
pub mod tree;
pub mod verify;

#[path = "../systems/mod.rs"]
pub mod systems;
