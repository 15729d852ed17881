//! The equation of state ([`crate::hydro::eos`]): `p, c` of every particle from its density
//! and `u` (the ideal gas `p = (gamma - 1) rho u`, `c = sqrt(gamma p / rho)`, by default). With
//! `hydro.u_min` set, `u` is first raised to it (counted, with the energy added, in `GuardLog`).
//! With individual time steps only the rows the evaluation reads ([`NeighbourList::reached`])
//! take their `p, c` and have their `u` checked; another row's are taken afresh, from its
//! state then, when it is next read (every row is at a cycle's end, where outputs are written).
//!
//! Reads: `Density, InternalEnergy, Mass, ParticleId`, `EquationOfState` (`law`), `Hydro`
//! (`u_min`), `SimTime`, `NeighbourList`.
//! Writes: `Pressure`, `SoundSpeed`, `InternalEnergy` and `GuardLog` under a floor, `Health` on
//! a negative or non-finite internal energy.

use crate::components::*;
use crate::hydro::settings::EquationOfState;
use crate::hydro::settings::Hydro;
use crate::pairs::{each_row, par_fill2, par_map};
use crate::resources::{GuardLog, Health, NeighbourList, SimTime, Timings, Unphysical};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "eos";

type Row<'a> = (
    &'a ParticleId,
    &'a Density,
    &'a Mass,
    &'a mut InternalEnergy,
    &'a mut Pressure,
    &'a mut SoundSpeed,
);

pub fn eos(
    mut gas: Query<Row, Gas>,
    eos: Res<EquationOfState>,
    hydro: Res<Hydro>,
    (time, list): (Res<SimTime>, Res<NeighbourList>),
    mut guards: ResMut<GuardLog>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let Some((id, rho, m, u, p, c)) = one_table(gas.contiguous_iter_mut()) else {
        return;
    };
    let (rho, m, u) = (values(rho), values(m), value_slice(u));
    if let Some(floor) = hydro.u_min {
        for (u, m) in u.iter_mut().zip(m) {
            // A NaN stays NaN, for the check below.
            if *u < floor {
                guards.u_floored += 1;
                guards.u_floor_energy += m * (floor - *u);
                *u = floor;
            }
        }
    }
    let u = &*u;
    let (p, c) = (value_slice(p), value_slice(c));
    let law = eos.law;
    let rows = list.reached_rows();
    match rows {
        None => par_fill2(p, c, |i, p, c| (*p, *c) = law.pressure(rho[i], u[i])),
        Some(rows) => {
            let pc = par_map(rows.len(), |k| {
                let i = rows[k] as usize;
                law.pressure(rho[i], u[i])
            });
            for (&i, pc) in rows.iter().zip(pc) {
                (p[i as usize], c[i as usize]) = pc;
            }
        }
    }
    let unphysical = |u: f64| !(u.is_finite() && u >= 0.0);
    if let Some(i) = each_row(u.len(), rows).find(|&i| unphysical(u[i])) {
        health.fail(Unphysical {
            system: NAME,
            particle: id[i].0,
            time: time.t,
            what: format!("specific internal energy {}", u[i]),
            limit: false,
        });
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::kernel::CubicSpline;
    use crate::systems::{density::density, neighbours::neighbours, tree_rebuild::tree_rebuild};
    use crate::testing::{lattice_1d, world_with};

    fn run(u: f64) -> World {
        run_with(u, None)
    }

    fn run_with(u: f64, u_min: Option<f64>) -> World {
        evaluated(&lattice_1d(30, 0.1, 2.0, u), |world| {
            world.resource_mut::<Hydro>().u_min = u_min
        })
    }

    /// The world of `init`, `prepare`d, after a tree, a search, the density and the EOS.
    fn evaluated(init: &[ParticleInit<DVec1>], prepare: impl FnOnce(&mut World)) -> World {
        let mut world = world_with(init, Domain::<DVec1>::open());
        prepare(&mut world);
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec1>,
                neighbours::<DVec1, CubicSpline>,
                density::<DVec1, CubicSpline>,
                eos,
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
        let (p, c) = crate::hydro::eos::Eos::IdealGas { gamma: 5.0 / 3.0 }.pressure(2.0, 0.9);
        assert!((p - 1.2).abs() < 1e-15 && (c - 1.0).abs() < 1e-15);
    }

    #[test]
    fn with_individual_steps_only_the_rows_the_evaluation_reads_take_their_pressure() {
        // Every tenth particle active, with limiter 2: the active rows are listed, and their
        // neighbours are reached; the rest keep the pressure they had (here, none).
        let mut world = evaluated(&lattice_1d(60, 0.1, 2.0, 3.0), |world| {
            crate::testing::block_mid_cycle(world, 2, |id| id.is_multiple_of(10));
            // The densities of an earlier evaluation, which the rows not solved now keep.
            for mut d in world
                .query::<&mut crate::components::Density>()
                .iter_mut(world)
            {
                d.0 = 2.0;
            }
        });
        let list = world.resource::<NeighbourList>().clone();
        let reached = list
            .reached_rows()
            .expect("individual steps list some rows");
        let mut q = world.query::<(&crate::components::Density, &Pressure, &SoundSpeed)>();
        let rows: Vec<(f64, f64, f64)> = q.iter(&world).map(|(d, p, c)| (d.0, p.0, c.0)).collect();
        let mut taken = 0;
        for (i, &(rho, p, c)) in rows.iter().enumerate() {
            if reached.contains(&(i as u32)) {
                assert!((p - 0.4 * rho * 3.0).abs() < 1e-13 * p, "row {i}");
                assert!((c - (1.4f64 * 0.4 * 3.0).sqrt()).abs() < 1e-13, "row {i}");
                taken += 1;
            } else {
                assert_eq!((p, c), (0.0, 0.0), "row {i}");
            }
        }
        assert!(
            taken > 12 && taken < rows.len() - 12,
            "{taken} of {}",
            rows.len()
        );
    }

    #[test]
    fn negative_energy_is_reported_with_the_particle() {
        let world = run(-1.0);
        let failure = world.resource::<Health>().0.clone().expect("must fail");
        assert_eq!(failure.system, NAME);
        assert!(failure.what.contains("-1"));
    }

    #[test]
    fn the_energy_floor_raises_u_and_counts_what_it_added() {
        let mut world = run_with(-1.0, Some(0.5));
        assert!(world.resource::<Health>().is_ok());
        let u: Vec<f64> = world
            .query::<&InternalEnergy>()
            .iter(&world)
            .map(|u| u.0)
            .collect();
        assert!(u.iter().all(|&u| u == 0.5));
        let mass: f64 = world.query::<&Mass>().iter(&world).map(|m| m.0).sum();
        let g = world.resource::<GuardLog>();
        assert_eq!(g.u_floored, 30);
        assert!((g.u_floor_energy - 1.5 * mass).abs() < 1e-12 * mass);
        // Above the floor nothing is touched.
        let world = run_with(3.0, Some(0.5));
        assert_eq!(world.resource::<GuardLog>().u_floored, 0);
    }
}
