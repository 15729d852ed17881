//! Self-gravity of the gas: the tree walk of [`crate::systems::gravity`] in `Phase::Gravity`,
//! with the potential and gravitational acceleration in every HDF5 snapshot.
//!
//! Resources: `gravity::Params` (from the scenario's `gravity` section, an `Opening::Auto`
//! resolved for the run's dimension), `PotentialEnergy`, `GravityStats`.

use super::{Plugin, Schedules};
use crate::components::{GravityAcceleration, Potential};
use crate::dim::Vector;
use crate::gravity::Params;
use crate::io::fields::{FieldInfo, OutputField, OutputFields, scalars, vectors};
use crate::kernel::KernelKind;
use crate::resources::PotentialEnergy;
use crate::sets::Phase;
use crate::systems::gravity::{self, GravityStats};
use crate::with_kernel;
use bevy_ecs::prelude::*;

pub struct SelfGravity {
    pub params: Params,
    /// The hydro kernel, whose gradient the adaptive-softening term uses.
    pub kernel: KernelKind,
}

/// The gravity fields every gravitating run writes.
pub fn register_fields<V: Vector>(world: &mut World) {
    let mut fields = world.get_resource_or_init::<OutputFields>();
    fields.add(OutputField {
        info: FieldInfo {
            name: "Potentials",
            description: "Specific gravitational potentials of the particles",
            units: (0.0, 2.0, -2.0),
        },
        read: scalars::<Potential>,
    });
    fields.add(OutputField {
        info: FieldInfo {
            name: "GravitationalAccelerations",
            description: "Gravitational accelerations of the particles (self-gravity and point masses)",
            units: (0.0, 1.0, -2.0),
        },
        read: vectors::<V, GravityAcceleration<V>>,
    });
}

impl<V: Vector> Plugin<V> for SelfGravity {
    fn name(&self) -> &'static str {
        "self-gravity"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![gravity::NAME]
    }

    fn setup(&self, world: &mut World) {
        world.insert_resource(Params {
            opening: self.params.opening.for_dimension(V::D),
            ..self.params
        });
        world.init_resource::<PotentialEnergy>();
        world.init_resource::<GravityStats>();
        register_fields::<V>(world);
    }

    fn build(&self, schedules: &mut Schedules) {
        with_kernel!(self.kernel, K => {
            schedules
                .derivatives
                .add_systems(gravity::gravity::<V, K>.in_set(Phase::Gravity));
        });
    }
}
