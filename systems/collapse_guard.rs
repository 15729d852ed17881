//! Collapse guard: a clean stop when a runaway collapse crosses a bound the scenario set,
//! `max_i rho_i > collapse.max_density` or the stable time step `< collapse.min_dt`.
//! The driver then writes the final snapshot and the report, and the run ends with status 0.
//!
//! Runs once per step, after the corrector and the sinks. Reads: `ParticleId, Density` (on
//! several ranks every rank's own particles), `SimTime` (`t, stable_dt`), `Bounds`, `Ranks`. Writes: `Health` (a `limit` stop).

use crate::components::{Density, ParticleId};
use crate::halo::Share;
use crate::resources::{Health, SimTime, Timings, Unphysical};
use crate::table::{Gas, one_table};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "collapse_guard";

/// The bounds of the scenario's `collapse` section.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub max_density: Option<f64>,
    pub min_dt: Option<f64>,
}

pub fn collapse_guard(
    gas: Query<(&ParticleId, &Density), Gas>,
    bounds: Res<Bounds>,
    share: Share,
    time: Res<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let c = *bounds;
    if let Some(max) = c.max_density
        && let Some((rho, id)) = peak(&gas, &share)
        && rho > max
    {
        health.fail(Unphysical {
            system: NAME,
            particle: id,
            time: time.t,
            what: format!("peak density {rho:.6e} above collapse.max_density {max:e}"),
            limit: true,
        });
    }
    if let Some(min) = c.min_dt
        && time.stable_dt < min
    {
        health.fail(Unphysical {
            system: NAME,
            particle: time.limiting,
            time: time.t,
            what: format!(
                "stable time step {:.6e} below collapse.min_dt {min:e}",
                time.stable_dt
            ),
            limit: true,
        });
    }
    timings.record(NAME, start);
}

/// The densest particle `(rho, id)`, the last of equals in the global order, over every
/// rank's own particles.
fn peak(gas: &Query<(&ParticleId, &Density), Gas>, share: &Share) -> Option<(f64, u64)> {
    let mine = one_table(gas.contiguous_iter()).and_then(|(ids, rho)| {
        (0..ids.len())
            .filter(|&i| share.owns(i))
            .map(|i| (rho[i].0, ids[i].0))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    });
    let all = share.ranks.gather_one(mine);
    all.into_iter().flatten().max_by(|a, b| a.0.total_cmp(&b.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::SmoothingLength;

    fn guard(rho: f64, stable_dt: f64) -> Health {
        let mut world = World::new();
        world.spawn((ParticleId(7), Density(rho), SmoothingLength(0.1)));
        world.spawn((ParticleId(8), Density(1.0), SmoothingLength(0.1)));
        world.init_resource::<crate::ranks::Ranks>();
        world.insert_resource(Bounds {
            max_density: Some(100.0),
            min_dt: Some(1e-6),
        });
        world.insert_resource(SimTime {
            t: 0.25,
            stable_dt,
            limiting: 8,
            ..Default::default()
        });
        world.insert_resource(Health::default());
        world.insert_resource(Timings::default());
        let mut schedule = Schedule::default();
        schedule.add_systems(collapse_guard);
        schedule.run(&mut world);
        world.resource::<Health>().clone()
    }

    #[test]
    fn crossing_a_bound_is_a_clean_stop_naming_the_particle() {
        assert!(guard(99.0, 1e-3).is_ok());
        let dense = guard(101.0, 1e-3).0.expect("density bound crossed");
        assert_eq!((dense.particle, dense.time, dense.limit), (7, 0.25, true));
        assert!(dense.what.contains("max_density"), "{}", dense.what);
        let slow = guard(1.0, 1e-7).0.expect("step bound crossed");
        assert_eq!((slow.particle, slow.limit), (8, true));
        assert!(slow.what.contains("collapse.min_dt"), "{}", slow.what);
    }
}
