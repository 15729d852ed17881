//! The ECS systems, one per file. Each doc comment names the equation the system implements
//! and the components and resources it reads and writes.

pub mod block_drift;
pub mod block_kick;
pub mod block_timestep;
pub mod boundaries;
pub mod collapse_guard;
pub mod cooling;
pub mod cooling_step;
pub mod cullen_dehnen;
pub mod density;
pub mod eos;
pub mod exchange_domains;
pub mod exchange_halo;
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

use crate::blocks::BlockClock;
use crate::components::ViscosityAlpha;
use crate::dim::Vector;
use crate::domain::Domain;
use crate::hydro::settings::{EquationOfState, Hydro};
use crate::integrator::Integrator;
use crate::io::fields::{FieldInfo, OutputField, OutputFields, scalars};
use crate::resources::{
    EnergyLedger, GravitationalConstant, GuardLog, Health, NeighbourList, SimTime, StepLimit,
    Timings,
};
use crate::tree::Tree;
use bevy_ecs::prelude::World;
use density::DensityClock;

/// Insert the resources the core systems need: the settings of the scenario's sections, `G`
/// (`g`), and the run's empty state (clock, tree, lists, timings, health, the energy ledger,
/// the plug-ins' registries).
pub fn insert_core_resources<V: Vector>(
    world: &mut World,
    domain: Domain<V>,
    eos: EquationOfState,
    hydro: &Hydro,
    integrator: &Integrator,
    g: f64,
) {
    world.insert_resource(domain);
    world.insert_resource(GravitationalConstant(g));
    world.insert_resource(EnergyLedger::default());
    world.insert_resource(eos);
    world.insert_resource(hydro.clone());
    world.insert_resource(integrator.clone());
    world.insert_resource(BlockClock::new(integrator.is_block()));
    world.insert_resource(SimTime::default());
    world.insert_resource(StepLimit::default());
    world.insert_resource(Tree::<V>::default());
    world.insert_resource(NeighbourList::default());
    world.insert_resource(DensityClock::default());
    world.insert_resource(Timings::default());
    world.insert_resource(Health::default());
    world.insert_resource(crate::ranks::Ranks::default());
    world.insert_resource(GuardLog::default());
    let mut fields = OutputFields::default();
    if hydro.viscosity.switch.time_dependent().is_some() {
        fields.add(OutputField {
            info: FieldInfo {
                name: "ViscosityParameters",
                description: "The time-dependent switch's viscosity alpha_i of the particles",
                units: (0.0, 0.0, 0.0),
            },
            read: scalars::<ViscosityAlpha>,
        });
    }
    world.insert_resource(fields);
}
