//! Sinks: accretion of bound gas onto point masses with an accretion radius, and new sinks
//! where the gas collapses past `collapse.sinks.density` ([`crate::systems::sinks`],
//! `StepPhase::Accretion`).
//!
//! Resources: `Collapse`, `SinkLog` (kept in checkpoints); reads `Gravity`.

use super::persist::Persist;
use super::{App, Plugin};
use crate::dim::Vector;
use crate::gravity::settings::Collapse;
use crate::io::binary::{Reader, Writer};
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

    fn build(&self, app: &mut App<V>) {
        app.world.insert_resource(self.collapse);
        app.world.init_resource::<SinkLog>();
        app.keep::<SinkLog>();
        app.step
            .add_systems(sinks::sinks::<V>.in_set(StepPhase::Accretion));
    }
}

impl Persist for SinkLog {
    const SECTION: &'static str = "sinks";
    const VERSION: u32 = 1;

    fn save(&self, w: &mut Writer) {
        w.list(&self.formed, |w, (t, id)| {
            w.f64(*t);
            w.u64(*id);
        });
        w.u64(self.accreted_particles);
        w.f64(self.accreted_mass);
        w.f64(self.accreted_energy);
    }

    fn load(r: &mut Reader) -> Result<Self, String> {
        Ok(SinkLog {
            formed: r.list(|r| Ok((r.f64()?, r.u64()?)))?,
            accreted_particles: r.u64()?,
            accreted_mass: r.f64()?,
            accreted_energy: r.f64()?,
        })
    }
}
