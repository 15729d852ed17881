//! Optional physics: a plug-in adds its systems to the sets of the `Derivatives` schedule
//! (usually [`Phase::Sources`](crate::schedule::Phase::Sources)) and never touches the driver.
//! A system that adds to `Acceleration` or `EnergyRate` components must also add to the
//! matching [`Particles`](crate::particles::Particles) arrays only if a later pair loop reads
//! them; the integrator reads the components.

use crate::dim::Vector;
use bevy_ecs::prelude::{Schedule, World};

pub trait Plugin<V: Vector>: Send + Sync {
    /// Name shown in the run log.
    fn name(&self) -> &'static str;

    /// Insert resources the plug-in's systems need.
    fn setup(&self, _world: &mut World) {}

    /// Add systems to the `Derivatives` schedule, each in one of its sets.
    fn build(&self, derivatives: &mut Schedule);
}
