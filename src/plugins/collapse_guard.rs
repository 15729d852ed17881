//! The collapse guard: a clean stop (final snapshot, exit status 0) when a runaway collapse
//! crosses a bound of the scenario's `collapse` section ([`crate::systems::collapse_guard`],
//! at the end of `StepPhase::Collapse`).
//!
//! Resources: `Collapse`.

use super::sinks::Sinks;
use super::{App, Plugin};
use crate::dim::Vector;
use crate::problem::{Path, Problem, positive};
use crate::sets::StepPhase;
use crate::systems::collapse_guard::{self, Bounds};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// What to do when a collapse runs away: stop cleanly (final snapshot, exit status 0) when a
/// bound is crossed, and/or hand the densest gas to a sink.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Collapse {
    pub max_density: Option<f64>,
    pub min_dt: Option<f64>,
    pub sinks: Option<Sinks>,
}

impl Collapse {
    /// What is wrong with the section, at `at`.
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        if let Some(rho) = self.max_density {
            positive(out, at.field("max_density"), "max_density", rho);
        }
        if let Some(dt) = self.min_dt {
            positive(out, at.field("min_dt"), "min_dt", dt);
        }
        if let Some(sinks) = self.sinks {
            sinks.problems(&at.field("sinks"), out);
        }
    }
}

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
        app.world.insert_resource(Bounds {
            max_density: self.collapse.max_density,
            min_dt: self.collapse.min_dt,
        });
        app.step
            .add_systems(collapse_guard::collapse_guard.in_set(StepPhase::Collapse));
    }
}
