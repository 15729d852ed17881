//! Optional physics as plug-ins.
//!
//! A plug-in is a value built from the scenario ([`crate::run::registry`]): it inserts its resources and
//! entities, registers any per-particle column it adds ([`crate::table::ParticleColumns`]) and
//! any snapshot field ([`crate::io::fields::OutputFields`]) in [`Plugin::setup`], and places its
//! systems in the sets of either schedule ([`crate::sets`]) in [`Plugin::build`]: forces in
//! `Phase::Gravity`/`External`/`Sources`, time-step limits in `StepPhase::Limit` (lowering
//! [`crate::resources::StepLimit`]), operator-split sources in `StepPhase::Sources`, and
//! end-of-step actions in `StepPhase::Collapse`. The driver knows none of them; the run log
//! names each.
//!
//! Self-gravity, point masses, sinks and the collapse guard come from the scenario's `gravity`
//! and `collapse` sections; the others are listed in its `physics` ([`physics`]).

pub mod collapse_guard;
pub mod cooling;
pub mod physics;
pub mod point_masses;
pub mod self_gravity;
pub mod sinks;

use crate::dim::Vector;
use bevy_ecs::prelude::{Schedule, World};

/// The two schedules a plug-in adds its systems to.
pub struct Schedules<'a> {
    pub derivatives: &'a mut Schedule,
    pub step: &'a mut Schedule,
}

/// What the scenario's `physics` list needs of a plug-in's settings besides being its
/// plug-in ([`physics`]).
pub trait PhysicsSettings: serde::Serialize + serde::de::DeserializeOwned {
    /// What is wrong with the settings: `(field, message)` pairs, none when they are sound.
    fn problems(&self) -> Vec<(&'static str, String)>;
}

pub trait Plugin<V: Vector>: Send + Sync {
    /// Name shown in the run log.
    fn name(&self) -> &'static str;

    /// Names of its systems (as they record their timings), for the run report.
    fn systems(&self) -> Vec<&'static str>;

    /// Insert resources and entities, register columns and output fields.
    fn setup(&self, _world: &mut World) {}

    /// Add systems to the schedules, each in one of their sets.
    fn build(&self, schedules: &mut Schedules);
}
