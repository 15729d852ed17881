//! The ECS systems, one per file. Each doc comment names the equation the system implements
//! and the components and resources it reads and writes.

pub mod block_drift;
pub mod block_kick;
pub mod block_timestep;
pub mod boundaries;
pub mod collapse_guard;
pub mod cullen_dehnen;
pub mod density;
pub mod eos;
pub mod external_potential;
pub mod freeze_energy;
pub mod gravity;
pub mod hydro_forces;
pub mod leapfrog_drift;
pub mod leapfrog_kick;
pub mod morris_monaghan;
pub mod neighbours;
pub mod point_mass_step;
pub mod point_masses;
pub mod potential_step;
pub mod reset_forces;
pub mod rk2_correct;
pub mod rk2_predict;
pub mod save_state;
pub mod sinks;
pub mod timestep;
pub mod tree_rebuild;
pub mod viscosity_switch;

#[cfg(test)]
pub(crate) mod testing;
