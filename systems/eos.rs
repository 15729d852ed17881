//! Ideal-gas equation of state: `p = (gamma - 1) rho u`, `c = sqrt(gamma p / rho)`.
//!
//! Reads: `Particles` (`rho, u`), `Settings` (`gamma`), `SimTime`.
//! Writes: `Particles` (`p, c`), `Pressure`, `SoundSpeed`, `Health` on a negative or
//! non-finite internal energy.

use crate::components::{Pressure, SoundSpeed};
use crate::dim::Vector;
use crate::pairs::par_map;
use crate::particles::Particles;
use crate::resources::{Health, Settings, SimTime, Timings, Unphysical};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "eos";

pub fn eos<V: Vector>(
    mut query: Query<(Entity, &mut Pressure, &mut SoundSpeed)>,
    mut particles: ResMut<Particles<V>>,
    settings: Res<Settings>,
    time: Res<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let gamma = settings.gamma;
    let p = &mut *particles;
    let (rho, u) = (&p.rho, &p.u);
    let state = par_map(p.len(), |i| {
        let pressure = (gamma - 1.0) * rho[i] * u[i];
        (pressure, (gamma * pressure / rho[i]).sqrt())
    });
    for (i, (pressure, c)) in state.into_iter().enumerate() {
        p.p[i] = pressure;
        p.c[i] = c;
    }
    if let Some(i) = p.u.iter().position(|u| !(u.is_finite() && *u >= 0.0)) {
        health.fail(Unphysical {
            system: NAME,
            particle: p.id[i],
            time: time.t,
            what: format!("specific internal energy {}", p.u[i]),
            limit: false,
        });
    }
    p.for_each_row(
        query.iter_mut().map(|(e, pr, c)| (e, (pr, c))),
        |slot, (mut pr, mut c)| {
            pr.0 = p.p[slot];
            c.0 = p.c[slot];
        },
    );
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::systems::testing::{lattice_1d, world_with};
    use crate::systems::{density::density, neighbours::neighbours, tree_rebuild::tree_rebuild};

    fn run(u: f64) -> World {
        let init = lattice_1d(30, 0.1, 2.0, u);
        let mut world = world_with(&init, Domain::<DVec1>::open());
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec1>,
                neighbours::<DVec1>,
                density::<DVec1>,
                eos::<DVec1>,
            )
                .chain(),
        );
        schedule.run(&mut world);
        world
    }

    #[test]
    fn ideal_gas_pressure_and_sound_speed() {
        let mut world = run(3.0);
        let rho: Vec<f64> = world
            .query::<&crate::components::Density>()
            .iter(&world)
            .map(|d| d.0)
            .collect();
        let pr: Vec<f64> = world
            .query::<&Pressure>()
            .iter(&world)
            .map(|p| p.0)
            .collect();
        let c: Vec<f64> = world
            .query::<&SoundSpeed>()
            .iter(&world)
            .map(|c| c.0)
            .collect();
        for k in 0..rho.len() {
            assert!((pr[k] - 0.4 * rho[k] * 3.0).abs() < 1e-13 * pr[k]);
            assert!((c[k] - (1.4f64 * 0.4 * 3.0).sqrt()).abs() < 1e-13);
        }
        assert!(world.resource::<Health>().is_ok());
    }

    #[test]
    fn negative_energy_is_reported_with_the_particle() {
        let world = run(-1.0);
        let failure = world.resource::<Health>().0.clone().expect("must fail");
        assert_eq!(failure.system, NAME);
        assert!(failure.what.contains("-1"));
    }
}
