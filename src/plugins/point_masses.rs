//! Point masses (external bodies and sinks): their softened pull on the gas and, for live
//! ones, the gas's pull back ([`crate::systems::point_masses`], `Phase::External`), and their
//! limits on the time step ([`crate::systems::point_mass_step`], `StepPhase::Limit`). The
//! bodies are spawned here from the scenario's `gravity.point_masses`; sinks that form later
//! are point masses too, so a run with sinks installs this plug-in even without bodies.
//!
//! Resources: `PotentialEnergy`. Reports the number of point masses at the end.

use super::{App, Plugin, Summary};
use crate::components::{PointMass, spawn_point_mass};
use crate::dim::Vector;
use crate::problem::{Path, Problem, length, positive};
use crate::sets::{Phase, StepPhase};
use crate::systems::{point_mass_step, point_masses};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// A softened point mass.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointMassSpec {
    pub mass: f64,
    /// One entry per dimension.
    pub position: Vec<f64>,
    /// One entry per dimension (default at rest); a fixed mass must be at rest.
    #[serde(default)]
    pub velocity: Vec<f64>,
    /// Softening length (the pull is Newtonian beyond twice it).
    pub softening: f64,
    /// Moves under the gas's pull; otherwise fixed in place.
    #[serde(default)]
    pub live: bool,
    /// Accrete bound gas closer than this.
    #[serde(default)]
    pub accretion_radius: Option<f64>,
}

impl PointMassSpec {
    pub fn problems(&self, at: &Path, dim: usize, out: &mut Vec<Problem>) {
        positive(out, at.field("mass"), "mass", self.mass);
        positive(out, at.field("softening"), "softening", self.softening);
        let position = self.position.len();
        length(out, at.field("position"), "position", position, dim);
        if !self.velocity.is_empty() {
            let velocity = self.velocity.len();
            length(out, at.field("velocity"), "velocity", velocity, dim);
            if !self.live && self.velocity.iter().any(|&v| v != 0.0) {
                out.push(Problem {
                    path: at.field("velocity"),
                    message: "a fixed point mass (live: false) must be at rest".into(),
                });
            }
        }
        if let Some(r) = self.accretion_radius {
            positive(out, at.field("accretion_radius"), "accretion_radius", r);
        }
    }
}

pub struct PointMasses {
    /// The scenario's `gravity.point_masses`.
    pub bodies: Vec<PointMassSpec>,
}

fn summary(world: &mut World) -> Summary {
    let n = world.query::<&PointMass>().iter(world).count();
    Summary {
        lines: vec![format!("{n} point masses at the end")],
        entries: vec![("point_masses", n.into())],
    }
}

impl<V: Vector> Plugin<V> for PointMasses {
    fn name(&self) -> &'static str {
        "point masses"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![point_masses::NAME, point_mass_step::NAME]
    }

    fn build(&self, app: &mut App<V>) {
        super::self_gravity::gravitating(app);
        app.summary(summary);
        for (k, pm) in self.bodies.iter().enumerate() {
            let vec = |c: &[f64]| V::from_fn(|a| c.get(a).copied().unwrap_or(0.0));
            let v = if pm.live { vec(&pm.velocity) } else { V::ZERO };
            spawn_point_mass(
                app.world,
                PointMass {
                    id: k as u64,
                    softening: pm.softening,
                    live: pm.live,
                    accretion_radius: pm.accretion_radius,
                    spin: glam::DVec3::ZERO,
                },
                vec(&pm.position),
                v,
                pm.mass,
            );
        }
        app.derivatives.add_systems(
            point_masses::point_masses::<V>
                .in_set(Phase::External)
                .run_if(point_masses::present),
        );
        app.step.add_systems(
            point_mass_step::point_mass_step::<V>
                .in_set(StepPhase::Limit)
                .run_if(point_masses::present),
        );
    }
}
