//! The collapse guard: a clean stop (final snapshot, exit status 0) when a runaway collapse
//! crosses a bound of the scenario's `collapse` section ([`crate::systems::collapse_guard`],
//! at the end of `StepPhase::Collapse`).
//!
//! Resources: `Collapse`.

use super::{App, Plugin};
use crate::dim::Vector;
use crate::gravity::settings::Collapse;
use crate::sets::StepPhase;
use crate::systems::collapse_guard;
use bevy_ecs::prelude::*;

pub struct CollapseGuard {
    pub collapse: Collapse,
}

impl<V: Vector> Plugin<V> for CollapseGuard {
    fn name(&self) -> &'static str {
        "collapse guard"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![collapse_guard::NAME]
    }

    fn build(&self, app: &mut App<V>) {
        app.world.insert_resource(self.collapse);
        app.step
            .add_systems(collapse_guard::collapse_guard.in_set(StepPhase::Collapse));
    }
}
