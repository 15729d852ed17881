//! Individual time steps: the closing kick of the particles whose step ends on the current
//! tick ([`crate::blocks`]), after the evaluation there: `v += (a1 - a0) tau/2`,
//! `u += ((du/dt)1 - (du/dt)0) tau/2` for the step's length `tau`, which makes the velocity
//! predicted with `a0` the leapfrog's `v0 + (a0 + a1) tau/2`. Inactive particles are left as
//! predicted. Point masses take every step of the run: their kick is the global leapfrog's
//! ([`crate::systems::leapfrog_kick`]) over the run's step.
//!
//! The active rows are found among the evaluation's listed ones (`NeighbourList`), so the
//! kick costs what they do.
//!
//! Reads: `Acceleration, EnergyRate, OpeningRates`, `BlockStep` of the gas, `BlockClock`,
//! `SimTime` (the run's step), `NeighbourList`, `Halo`. Writes: `Velocity, InternalEnergy`, `Timings` (the particles
//! kicked, the step's active ones).

use crate::blocks::{self, BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::halo::Halo;
use crate::resources::{NeighbourList, SimTime, Timings};
use crate::systems::leapfrog_kick::{self, kick};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "block_kick";

type State<'a, V> = (
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a OpeningRates<V>,
    &'a Acceleration<V>,
    &'a EnergyRate,
    &'a BlockStep,
);

pub fn block_kick<V: Vector>(
    mut gas: Query<State<V>, Gas>,
    mut bodies: Query<leapfrog_kick::State<V>, With<PointMass>>,
    clock: Res<BlockClock>,
    time: Res<SimTime>,
    list: Res<NeighbourList>,
    halo: Option<Res<Halo>>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let clock = *clock;
    let mut kicked = 0;
    if let Some((v, u, open, a, du, steps)) = one_table(gas.contiguous_iter_mut()) {
        let (v, u, a, du) = (value_slice(v), value_slice(u), values(a), values(du));
        // The active rows are among the evaluation's listed ones (on one process: on several
        // the active ghosts, not listed, are kicked too).
        let listed = list.listed_for(steps.len(), halo.is_some());
        for i in blocks::ending(steps, listed, clock.tick) {
            let (i, step) = (i as usize, &steps[i as usize]);
            let half = 0.5 * clock.span(step.start, step.end);
            kick(&mut v[i], &mut u[i], &open[i], (a[i], du[i]), half);
            kicked += 1;
        }
    }
    timings.count(NAME, kicked);
    let half = 0.5 * (time.t - time.step_start);
    for (mut v, mut u, open, a, du) in bodies.iter_mut() {
        kick(&mut v.0, &mut u.0, open, (a.0, du.0), half);
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::length;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, set_rates, world_with};

    #[test]
    fn kicks_only_the_particles_whose_step_ends_by_half_its_length() {
        let mut world = world_with(&lattice_1d(2, 0.1, 1.0, 1.0), crate::domain::Domain::open());
        *world.resource_mut::<BlockClock>() = BlockClock {
            cycle_start: 0.0,
            cycle_end: 2.0,
            tick: length(1),
            synchronised: false,
            ..BlockClock::new(true)
        };
        set_rates(&mut world, DVec1(3.0), -1.0);
        for (id, mut s, mut o) in world
            .query::<(&ParticleId, &mut BlockStep, &mut OpeningRates<DVec1>)>()
            .iter_mut(&mut world)
        {
            // Particle 0's step [0, 1) ends now; particle 1's [0, 2) does not.
            let end = if id.0 == 0 { length(1) } else { length(0) };
            *s = BlockStep {
                start: 0,
                end,
                bin: 1,
            };
            *o = OpeningRates {
                a: DVec1(1.0),
                du: 1.0,
            };
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(block_kick::<DVec1>);
        schedule.run(&mut world);
        let mut q = world.query::<(&ParticleId, &Velocity<DVec1>, &InternalEnergy)>();
        for (id, v, u) in q.iter(&world) {
            let (v, u) = (v.0.0, u.0);
            if id.0 == 0 {
                // tau = 1: v += (3 - 1) / 2, u += (-1 - 1) / 2.
                assert_eq!((v, u), (1.0, 0.0));
            } else {
                assert_eq!((v, u), (0.0, 1.0));
            }
        }
    }
}
