//! Sinks: accretion of bound gas onto point masses with an accretion radius, and new sinks
//! where the gas collapses past `collapse.sinks.density` ([`crate::systems::sinks`],
//! `StepPhase::Accretion`).
//!
//! Resources: `Collapse`, `SinkLog`; reads `Gravity`.

use super::{Plugin, Schedules};
use crate::dim::Vector;
use crate::gravity::settings::Collapse;
use crate::sets::StepPhase;
use crate::systems::sinks::{self, SinkLog};
use bevy_ecs::prelude::*;

pub struct Sinks {
    pub collapse: Collapse,
}

impl<V: Vector> Plugin<V> for Sinks {
    fn name(&self) -> &'static str {
        "sinks"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![sinks::NAME]
    }

    fn setup(&self, world: &mut World) {
        world.insert_resource(self.collapse);
        world.init_resource::<SinkLog>();
    }

    fn build(&self, schedules: &mut Schedules) {
        schedules
            .step
            .add_systems(sinks::sinks::<V>.in_set(StepPhase::Accretion));
    }
}
