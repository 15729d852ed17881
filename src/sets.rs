//! The schedules, and the ordered system sets of `Derivatives` and `Step`, where core systems
//! and plug-ins place their systems.
//!
//! `Derivatives` evaluates `dv/dt` and `du/dt` for the current state:
//! `Boundaries -> TreeRebuild -> Neighbours -> Density -> Eos -> ViscositySwitch ->
//! HydroForces -> Reset -> Gravity -> External -> Sources -> Remember`. Boundary conditions come
//! first so that the state being differentiated is inside the domain; `Reset` zeroes the
//! columns the plug-ins' forces add to ([`crate::systems::reset_forces`]); `Gravity`,
//! `External` and `Sources` are the plug-ins' (self-gravity, point masses and external
//! potentials, source terms that are rates), and `Remember` is where a plug-in keeps what the
//! next evaluation starts from, once every force is in.
//!
//! `Step` advances one step: `Limit -> Timestep -> SaveState -> Predict -> Evaluate ->
//! Correct -> Sources -> Accretion -> Collapse`. `Limit` is where plug-ins lower the step
//! ([`StepLimit`]). The RK2 step saves the state, predicts it to the midpoint, evaluates
//! `Derivatives` there (`Evaluate`) and corrects; the leapfrog step kicks and drifts in
//! `Predict` (its `Evaluate` and `Correct` are empty). `Sources` applies operator-split source
//! terms to the completed step (cooling, integrated exactly over `dt`); `Accretion` (sinks) and
//! `Collapse` (the collapse guard) act on the result.
//!
//! `Finish` completes a step after the driver's evaluation at its end: the leapfrog's closing
//! kick (empty for RK2).
//!
//! [`StepLimit`]: crate::resources::StepLimit

use bevy_ecs::prelude::SystemSet;
use bevy_ecs::schedule::ScheduleLabel;

#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Derivatives;

#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Step;

#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct Finish;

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
    Reset,
    Gravity,
    External,
    Sources,
    Remember,
}

impl Phase {
    pub const ALL: [Phase; 12] = [
        Phase::Boundaries,
        Phase::TreeRebuild,
        Phase::Neighbours,
        Phase::Density,
        Phase::Eos,
        Phase::ViscositySwitch,
        Phase::HydroForces,
        Phase::Reset,
        Phase::Gravity,
        Phase::External,
        Phase::Sources,
        Phase::Remember,
    ];
}

/// The ordered sets of the `Step` schedule.
#[derive(SystemSet, Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StepPhase {
    Limit,
    Timestep,
    SaveState,
    Predict,
    Evaluate,
    Correct,
    Sources,
    Accretion,
    Collapse,
}

impl StepPhase {
    pub const ALL: [StepPhase; 9] = [
        StepPhase::Limit,
        StepPhase::Timestep,
        StepPhase::SaveState,
        StepPhase::Predict,
        StepPhase::Evaluate,
        StepPhase::Correct,
        StepPhase::Sources,
        StepPhase::Accretion,
        StepPhase::Collapse,
    ];
}
