//! nebula: smoothed particle hydrodynamics for gravitational gas dynamics, on an ECS core.
//!
//! Conventions, fixed once for the whole code:
//! * units are the scenario's own (the paper's problems are dimensionless); `G` is a setting;
//! * `h` is the smoothing length: the cubic spline reaches `2h`, every other kernel the support
//!   that gives it the cubic spline's width at the same `h` ([`kernel`]);
//! * `u` is the specific internal energy (the paper's `e`), `p = (gamma - 1) rho u`;
//! * the density is a gather sum over `W(r, h_i)` ([`hydro::density`]);
//! * the pressure force uses each particle's own kernel with the grad-h terms, or (the paper's
//!   form) both on the kernel average `(grad W(r, h_i) + grad W(r, h_j))/2`; the viscosity uses
//!   `h_ij = (h_i + h_j)/2` and the averaged gradient, so every pair force is exactly
//!   antisymmetric ([`hydro::force`]);
//! * the particles' components are their only state, in one table kept in tree order
//!   ([`table`]).

pub mod blocks;
pub mod components;
pub mod dim;
pub mod domain;
pub mod exact;
pub mod expression;
pub mod footprint;
pub mod gravity;
pub mod halo;
pub mod heap;
pub mod hydro;
pub mod integrator;
pub mod io;
pub mod kernel;
pub mod lanes;
pub mod measure;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod pairs;
pub mod plugins;
pub mod problem;
pub mod ranks;
pub mod resources;
pub mod run;
pub mod scenario;
pub mod schedule;
pub mod sets;
pub mod sum;
pub mod table;
#[cfg(test)]
pub(crate) mod testing;
pub mod tree;
pub mod verify;

#[path = "../systems/mod.rs"]
pub mod systems;
