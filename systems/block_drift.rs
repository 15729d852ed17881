//! Individual time steps: the drift of every particle to the tick the step goes to
//! ([`crate::blocks`]), `dt` on from `t`:
//! `x += (v + a0 (t0 + tau/2 - t)) dt` (its step's half-kicked velocity, `v` being the velocity
//! predicted to `t`), `v += a0 dt`, `u += (du/dt)0 dt` (predicted with the derivatives its step
//! opened with), and `h *= exp(div v dt / D)` (the continuity equation with its last `div v`:
//! the inactive particles' kernel for their neighbours' sums, the active ones' first guess).
//! The density is not predicted: `rho *= exp(-div v dt)` with the `div v` of the last
//! evaluation overshoots at a shock front, where the compression stops soon after it (on Toro
//! 5 at 800 it tripled the L1 of rho); an inactive particle keeps its last density until it
//! or a neighbour is active (then the density pass solves it afresh), and its pressure follows
//! its predicted `u`. The clock moves to the new tick.
//!
//! Point masses take every step of the run, the global leapfrog's step
//! ([`crate::systems::leapfrog_drift`]) of length `dt`: a body's pull sums every gas
//! particle at its drifted position, which costs `O(N)` per body and step.
//!
//! Reads: `OpeningRates, VelocityDivergence, BlockStep` of the gas, `Acceleration,
//! EnergyRate` of the point masses, `BlockClock` (`next`). Writes: `Position, Velocity,
//! InternalEnergy, SmoothingLength` of the gas, `Position, Velocity, InternalEnergy,
//! OpeningRates` of the point masses, `BlockClock` (`tick`, `synchronised`), `SimTime` (`t`,
//! `step_start`, `step`). With several ranks (`Ranks`, `Halo`), `synchronised` holds when it
//! holds for every rank's own particles.

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::halo::Share;
use crate::resources::{SimTime, Timings};
use crate::systems::leapfrog_drift::{self, open_and_drift};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "block_drift";

type State<'a, V> = (
    &'a mut Position<V>,
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a mut SmoothingLength,
    &'a VelocityDivergence,
    &'a OpeningRates<V>,
    &'a BlockStep,
);

pub fn block_drift<V: Vector>(
    mut gas: Query<State<V>, Gas>,
    mut bodies: Query<leapfrog_drift::State<V>, With<PointMass>>,
    share: Share,
    mut clock: ResMut<BlockClock>,
    mut time: ResMut<SimTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (now, next) = (clock.tick, clock.next);
    let t_next = clock.time_of(next);
    let dt = t_next - time.t;
    let per_tick = clock.span(0, 1);
    let d = V::D as f64;
    let mut synchronised = true;
    if let Some((x, v, u, h, div_v, open, steps)) = one_table(gas.contiguous_iter_mut()) {
        let (x, v, u, h, div_v) = (
            value_slice(x),
            value_slice(v),
            value_slice(u),
            value_slice(h),
            values(div_v),
        );
        for i in 0..steps.len() {
            let (open, step) = (&open[i], &steps[i]);
            let lead = (0.5 * (step.start as f64 + step.end as f64) - now as f64) * per_tick;
            x[i] += (v[i] + open.a * lead) * dt;
            v[i] += open.a * dt;
            u[i] += open.du * dt;
            h[i] *= (div_v[i] * dt / d).exp();
            synchronised &= step.end == next || !share.owns(i);
        }
    }
    let synchronised = !share.ranks.any(!synchronised);
    open_and_drift(&mut bodies, dt);
    clock.tick = next;
    clock.synchronised = synchronised;
    time.step_start = time.t;
    time.t = t_next;
    time.step += 1;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::length;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn drifts_with_the_steps_half_kicked_velocity_and_predicts_the_rest() {
        let mut init = lattice_1d(1, 0.1, 1.0, 3.0);
        init[0].v = DVec1(2.0);
        let mut world = world_with(&init, crate::domain::Domain::open());
        // A cycle [0, 1]; the particle's step is [0, 1/2) and the clock a quarter into the
        // cycle, going on to 3/8.
        let (q, e) = (length(2), length(3));
        *world.resource_mut::<BlockClock>() = BlockClock {
            cycle_start: 0.0,
            cycle_end: 1.0,
            tick: q,
            next: 3 * e,
            synchronised: false,
            ..BlockClock::new(true)
        };
        world.resource_mut::<SimTime>().t = 0.25;
        for (mut s, mut o, mut d) in world
            .query::<(
                &mut BlockStep,
                &mut OpeningRates<DVec1>,
                &mut VelocityDivergence,
            )>()
            .iter_mut(&mut world)
        {
            *s = BlockStep {
                start: 0,
                end: 2 * q,
                bin: 1,
            };
            *o = OpeningRates {
                a: DVec1(-4.0),
                du: 6.0,
            };
            d.0 = 0.5;
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(block_drift::<DVec1>);
        schedule.run(&mut world);
        let (x, v, u, h) = world
            .query::<(
                &Position<DVec1>,
                &Velocity<DVec1>,
                &InternalEnergy,
                &SmoothingLength,
            )>()
            .single(&world)
            .map(|(x, v, u, h)| (x.0.0, v.0.0, u.0, h.0))
            .unwrap();
        // v here is v0 + a0 (t - t0); the drift velocity is v0 + a0 tau/2 = v + a0 (1/4 - 1/4).
        let dt = 0.125;
        assert_eq!(x, 0.05 + 2.0 * dt);
        assert_eq!(v, 2.0 - 4.0 * dt);
        assert_eq!(u, 3.0 + 6.0 * dt);
        assert!((h / (0.12 * (0.5 * dt).exp()) - 1.0).abs() < 1e-15);
        let clock = world.resource::<BlockClock>();
        assert_eq!((clock.tick, clock.synchronised), (3 * e, false));
        let time = world.resource::<SimTime>();
        assert_eq!((time.t, time.step_start, time.step), (0.375, 0.25, 1));
    }
}
