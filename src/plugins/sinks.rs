//! Sinks: accretion of bound gas onto point masses with an accretion radius, and new sinks
//! where the gas collapses past `collapse.sinks.density` ([`crate::systems::sinks`],
//! `StepPhase::Accretion`).
//!
//! Resources: `Formation` (from `collapse.sinks`), `SinkLog` and `EnergyLedger` (both kept in
//! checkpoints); reads
//! `GravitationalConstant`.

use super::collapse_guard::Collapse;
use super::persist::Persist;
use super::{App, Plugin, Summary};
use crate::dim::Vector;
use crate::io::binary::{Reader, Writer};
use crate::problem::{Path, Problem, positive};
use crate::resources::EnergyLedger;
use crate::sets::StepPhase;
use crate::systems::sinks::{self, SinkLog};
use bevy_ecs::prelude::*;

/// The scenario's `collapse.sinks`: the rule the sinks system reads.
pub use crate::systems::sinks::Formation as Sinks;

impl Sinks {
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        positive(out, at.field("density"), "density", self.density);
        positive(out, at.field("radius"), "radius", self.radius);
    }
}

pub struct SinkParticles {
    pub collapse: Collapse,
}

fn summary(world: &mut World) -> Summary {
    let log = world.resource::<SinkLog>();
    Summary {
        lines: vec![format!(
            "{} sinks formed; {} gas particles ({:.4e} in mass) accreted",
            log.formed.len(),
            log.accreted_particles,
            log.accreted_mass
        )],
        entries: vec![
            ("sinks_formed", serde_json::json!(log.formed)),
            ("accreted_particles", log.accreted_particles.into()),
            ("accreted_mass", log.accreted_mass.into()),
        ],
    }
}

impl<V: Vector> Plugin<V> for SinkParticles {
    fn name(&self) -> &'static str {
        "sinks"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![sinks::NAME]
    }

    fn build(&self, app: &mut App<V>) {
        if let Some(rule) = self.collapse.sinks {
            app.world.insert_resource(rule);
        }
        app.world.init_resource::<SinkLog>();
        app.keep::<SinkLog>();
        app.keep::<EnergyLedger>();
        app.summary(summary);
        app.step
            .add_systems(sinks::sinks::<V>.in_set(StepPhase::Accretion));
    }
}

impl Persist for SinkLog {
    const SECTION: &'static str = "sinks";
    const VERSION: u32 = 2;

    fn save(&self, w: &mut Writer) {
        w.list(&self.formed, |w, (t, id)| {
            w.f64(*t);
            w.u64(*id);
        });
        w.u64(self.accreted_particles);
        w.f64(self.accreted_mass);
    }

    fn load(r: &mut Reader) -> Result<Self, String> {
        Ok(SinkLog {
            formed: r.list(|r| Ok((r.f64()?, r.u64()?)))?,
            accreted_particles: r.u64()?,
            accreted_mass: r.f64()?,
        })
    }
}
