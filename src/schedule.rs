//! The schedules and the order of their system sets.
//!
//! `Derivatives` evaluates `dv/dt` and `du/dt` for the current state:
//! `Boundaries -> TreeRebuild -> Neighbours -> Density -> Eos -> ViscositySwitch ->
//! HydroForces -> Gravity -> External -> Sources`. Boundary conditions come first so that
//! the state being differentiated is inside the domain.
//!
//! `Step` advances one RK2 step: `Timestep -> SaveState -> Predict -> Evaluate -> Correct ->
//! Collapse`, where `Evaluate` runs `Derivatives` at the midpoint and `Collapse` (sinks, then
//! the collapse guard) acts on the completed step. The driver runs `Derivatives` once at
//! the start of every step (and writes outputs from that consistent state), then `Step`:
//! two evaluations per step. Systems run in order on one thread; each parallelises inside
//! itself on rayon's pool. Every set stops running once [`Health`](crate::resources::Health)
//! records an unphysical state, and a system the scenario does not need has a run condition
//! that keeps it from running at all.

use crate::dim::Vector;
use crate::domain::Domain;
use crate::plugin::Plugin;
use crate::resources::{Settings, Timings, healthy};
use crate::systems::*;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;

#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Derivatives;

#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Step;

/// The ordered sets of the `Derivatives` schedule.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Phase {
    Boundaries,
    TreeRebuild,
    Neighbours,
    Density,
    Eos,
    ViscositySwitch,
    HydroForces,
    Gravity,
    External,
    Sources,
}

impl Phase {
    pub const ALL: [Phase; 10] = [
        Phase::Boundaries,
        Phase::TreeRebuild,
        Phase::Neighbours,
        Phase::Density,
        Phase::Eos,
        Phase::ViscositySwitch,
        Phase::HydroForces,
        Phase::Gravity,
        Phase::External,
        Phase::Sources,
    ];
}

/// The ordered sets of the `Step` schedule.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StepPhase {
    Timestep,
    SaveState,
    Predict,
    Evaluate,
    Correct,
    Collapse,
}

fn evaluate(world: &mut World) {
    world.run_schedule(Derivatives);
}

fn bounded<V: Vector>(domain: Res<Domain<V>>) -> bool {
    domain.is_bounded()
}

fn balsara(settings: Res<Settings>) -> bool {
    settings.balsara
}

/// The `Derivatives` schedule for dimension `V`, with the plug-ins' systems.
pub fn derivatives<V: Vector>(plugins: &[Box<dyn Plugin<V>>]) -> Schedule {
    let mut s = Schedule::new(Derivatives);
    s.configure_sets(
        (
            Phase::Boundaries,
            Phase::TreeRebuild,
            Phase::Neighbours,
            Phase::Density,
            Phase::Eos,
            Phase::ViscositySwitch,
            Phase::HydroForces,
            Phase::Gravity,
            Phase::External,
            Phase::Sources,
        )
            .chain(),
    );
    for phase in Phase::ALL {
        s.configure_sets(phase.run_if(healthy));
    }
    s.add_systems((
        boundaries::boundaries::<V>
            .in_set(Phase::Boundaries)
            .run_if(bounded::<V>),
        tree_rebuild::tree_rebuild::<V>.in_set(Phase::TreeRebuild),
        neighbours::neighbours::<V>.in_set(Phase::Neighbours),
        density::density::<V>.in_set(Phase::Density),
        eos::eos::<V>.in_set(Phase::Eos),
        viscosity_switch::viscosity_switch::<V>
            .in_set(Phase::ViscositySwitch)
            .run_if(balsara),
        hydro_forces::hydro_forces::<V>.in_set(Phase::HydroForces),
        gravity::gravity::<V>
            .in_set(Phase::Gravity)
            .run_if(gravity::enabled),
        point_masses::point_masses::<V>
            .in_set(Phase::External)
            .run_if(point_masses::present),
    ));
    for plugin in plugins {
        plugin.build(&mut s);
    }
    s
}

/// The `Step` schedule for dimension `V`.
pub fn step<V: Vector>() -> Schedule {
    let mut s = Schedule::new(Step);
    s.configure_sets(
        (
            StepPhase::Timestep,
            StepPhase::SaveState,
            StepPhase::Predict,
            StepPhase::Evaluate,
            StepPhase::Correct,
            StepPhase::Collapse,
        )
            .chain(),
    );
    for phase in [
        StepPhase::Timestep,
        StepPhase::SaveState,
        StepPhase::Predict,
        StepPhase::Evaluate,
        StepPhase::Correct,
        StepPhase::Collapse,
    ] {
        s.configure_sets(phase.run_if(healthy));
    }
    s.add_systems((
        timestep::timestep::<V>.in_set(StepPhase::Timestep),
        save_state::save_state::<V>.in_set(StepPhase::SaveState),
        rk2_predict::rk2_predict::<V>.in_set(StepPhase::Predict),
        evaluate.in_set(StepPhase::Evaluate),
        rk2_correct::rk2_correct::<V>.in_set(StepPhase::Correct),
        (
            sinks::sinks::<V>.run_if(sinks::active),
            collapse_guard::collapse_guard.run_if(collapse_guard::bounded),
        )
            .chain()
            .in_set(StepPhase::Collapse),
    ));
    s
}

/// Names of the core systems in schedule order, so the log lists skipped ones too.
pub const CORE_SYSTEMS: [&str; 15] = [
    boundaries::NAME,
    tree_rebuild::NAME,
    neighbours::NAME,
    density::NAME,
    eos::NAME,
    viscosity_switch::NAME,
    hydro_forces::NAME,
    gravity::NAME,
    point_masses::NAME,
    timestep::NAME,
    save_state::NAME,
    rk2_predict::NAME,
    rk2_correct::NAME,
    sinks::NAME,
    collapse_guard::NAME,
];

/// Add both schedules to `world` and register every system's name for the timings.
pub fn install<V: Vector>(world: &mut World, plugins: &[Box<dyn Plugin<V>>]) {
    for plugin in plugins {
        plugin.setup(world);
    }
    world.add_schedule(derivatives::<V>(plugins));
    world.add_schedule(step::<V>());
    let mut timings = world.resource_mut::<Timings>();
    for name in CORE_SYSTEMS {
        timings.register(name);
    }
}
