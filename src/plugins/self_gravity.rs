//! Self-gravity of the gas: the tree walk of [`crate::systems::gravity`] in `Phase::Gravity`,
//! with the potential and gravitational acceleration in every HDF5 snapshot.
//!
//! Resources: `gravity::Solver` (from the scenario's `gravity` section, an `Opening::Auto`
//! resolved for the run's dimension), `PotentialEnergy`, `GravityStats`. With an opening that
//! scales by the last acceleration (relative, FMM), the column `PreviousGravity`, set in
//! `Phase::Remember` and kept in checkpoints.

use super::persist::Persist;
use super::{App, Plugin};
use crate::components::{GravityAcceleration, Potential};
use crate::dim::Vector;
use crate::gravity::{Opening, Solver};
use crate::io::binary::{Reader, Writer};
use crate::io::fields::{FieldInfo, OutputField, scalars, vectors};
use crate::resources::PotentialEnergy;
use crate::sets::Phase;
use crate::systems::gravity::{self, GravityStats, PreviousGravity};
use crate::with_kernel;
use bevy_ecs::prelude::*;

pub struct SelfGravity {
    pub params: Solver,
}

impl Persist for PreviousGravity {
    const SECTION: &'static str = "self-gravity: previous |g|";
    const VERSION: u32 = 1;
    fn save(&self, w: &mut Writer) {
        w.f64(self.0);
    }
    fn load(r: &mut Reader) -> Result<Self, String> {
        r.f64().map(PreviousGravity)
    }
}

/// The gravity fields every gravitating run writes, and the energy its forces add to.
pub fn gravitating<V: Vector>(app: &mut App<V>) {
    app.world.init_resource::<PotentialEnergy>();
    app.field(OutputField {
        info: FieldInfo {
            name: "Potentials",
            description: "Specific gravitational potentials of the particles",
            units: (0.0, 2.0, -2.0),
        },
        read: scalars::<Potential>,
    });
    app.field(OutputField {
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

    fn build(&self, app: &mut App<V>) {
        let params = Solver {
            opening: self.params.opening.for_dimension(V::D),
            ..self.params
        };
        app.world.insert_resource(params);
        app.world.init_resource::<GravityStats>();
        gravitating(app);
        if matches!(
            params.opening,
            Opening::Relative { .. } | Opening::Fmm { .. }
        ) {
            app.column(PreviousGravity(0.0));
            app.keep_column::<PreviousGravity>();
            app.derivatives
                .add_systems(gravity::remember_gravity::<V>.in_set(Phase::Remember));
        }
        with_kernel!(app.kernel, K => {
            app.derivatives
                .add_systems(gravity::gravity::<V, K>.in_set(Phase::Gravity));
        });
    }
}
