//! Point masses (external bodies and sinks): their softened pull on the gas and, for live
//! ones, the gas's pull back ([`crate::systems::point_masses`], `Phase::External`), and their
//! limits on the time step ([`crate::systems::point_mass_step`], `StepPhase::Limit`). The
//! bodies are spawned here from the scenario's `gravity.point_masses`; sinks that form later
//! are point masses too, so a run with sinks installs this plug-in even without bodies.
//!
//! Resources: `Gravity` (the scenario's section), `PotentialEnergy`.

use super::{App, Plugin};
use crate::components::{PointMass, spawn_point_mass};
use crate::dim::Vector;
use crate::gravity::settings::Gravity;
use crate::sets::{Phase, StepPhase};
use crate::systems::{point_mass_step, point_masses};
use bevy_ecs::prelude::*;

pub struct PointMasses {
    pub gravity: Gravity,
}

impl<V: Vector> Plugin<V> for PointMasses {
    fn name(&self) -> &'static str {
        "point masses"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![point_masses::NAME, point_mass_step::NAME]
    }

    fn build(&self, app: &mut App<V>) {
        app.world.insert_resource(self.gravity.clone());
        super::self_gravity::gravitating(app);
        for (k, pm) in self.gravity.point_masses.iter().enumerate() {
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
