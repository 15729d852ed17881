//! Collapse guard: a clean stop when a runaway collapse crosses a bound the scenario set,
//! `max_i rho_i > collapse.max_density` or the stable time step `< collapse.min_dt`.
//! The driver then writes the final snapshot and the report, and the run ends with status 0.
//!
//! Runs once per step, after the corrector and the sinks. Reads: `ParticleId, Density`,
//! `SimTime` (`t, stable_dt`), `Bounds`. Writes: `Health` (a `limit` stop).

use crate::components::{Density, ParticleId};
use crate::resources::{Health, SimTime, Timings, Unphysical};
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
    gas: Query<(&ParticleId, &Density)>,
    bounds: Res<Bounds>,
    time: Res<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let c = *bounds;
    if let Some(max) = c.max_density
        && let Some((id, rho)) = gas.iter().max_by(|a, b| a.1.0.total_cmp(&b.1.0))
        && rho.0 > max
    {
        health.fail(Unphysical {
            system: NAME,
            particle: id.0,
            time: time.t,
            what: format!(
                "peak density {:.6e} above collapse.max_density {max:e}",
                rho.0
            ),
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

#[cfg(test)]
mod tests {
    use super::*;

    fn guard(rho: f64, stable_dt: f64) -> Health {
        let mut world = World::new();
        world.spawn((ParticleId(7), Density(rho)));
        world.spawn((ParticleId(8), Density(1.0)));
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
