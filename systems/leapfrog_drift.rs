//! Leapfrog (kick-drift-kick) opening kick and drift in one pass, from the derivatives
//! `a_n, (du/dt)_n` at the start of the step:
//! `x_n+1 = x_n + dt (v_n + dt/2 a_n)` (the drift with the half-kicked velocity),
//! `v = v_n + dt a_n`, `u = u_n + dt (du/dt)_n` (the velocity and energy predicted to the end of
//! the step, which the evaluation there sees; the closing kick [`super::leapfrog_kick`] makes
//! them `v_n + dt/2 (a_n + a_n+1)`, `u_n + dt/2 ((du/dt)_n + (du/dt)_n+1)`). The clock moves to
//! `t + dt` (exactly onto the next stop when the step was cut to reach it).
//!
//! Reads: `Acceleration, EnergyRate`, `SimTime`. Writes: `Position, Velocity, InternalEnergy,
//! OpeningRates`, `SimTime` (`t`, `step_start`, `step`).

use crate::components::{
    Acceleration, EnergyRate, InternalEnergy, OpeningRates, Position, Velocity,
};
use crate::dim::Vector;
use crate::resources::{SimTime, Timings};
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryFilter;
use std::time::Instant;

pub const NAME: &str = "leapfrog_drift";

/// What the opening and drift of one particle or body reads and writes.
pub type State<'a, V> = (
    &'a mut Position<V>,
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a mut OpeningRates<V>,
    &'a Acceleration<V>,
    &'a EnergyRate,
);

pub fn leapfrog_drift<V: Vector>(
    mut query: Query<State<V>>,
    mut time: ResMut<SimTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    open_and_drift(&mut query, time.dt);
    time.step_start = time.t;
    time.complete_step();
    timings.record(NAME, start);
}

/// The opening of a step of length `dt` for every particle (or body) of `query`: the drift
/// with the half-kicked velocity, `v` and `u` predicted to the step's end, and the opening
/// derivatives kept for the closing kick.
pub fn open_and_drift<V: Vector, F: QueryFilter>(query: &mut Query<State<V>, F>, dt: f64) {
    let half = 0.5 * dt;
    for (mut x, mut v, mut u, mut open, a, du) in query.iter_mut() {
        x.0 += (v.0 + a.0 * half) * dt;
        v.0 += a.0 * dt;
        u.0 += du.0 * dt;
        *open = OpeningRates { a: a.0, du: du.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, set_rates, world_with};

    #[test]
    fn drifts_with_the_half_kicked_velocity_and_predicts_v_and_u() {
        let mut init = lattice_1d(3, 0.1, 1.0, 3.0);
        for p in &mut init {
            p.v = DVec1(2.0);
        }
        let mut world = world_with(&init, crate::domain::Domain::open());
        set_rates(&mut world, DVec1(-4.0), 6.0);
        world.insert_resource(SimTime {
            t: 1.0,
            dt: 0.5,
            ..Default::default()
        });
        let mut schedule = Schedule::default();
        schedule.add_systems(leapfrog_drift::<DVec1>);
        schedule.run(&mut world);
        for (k, (x, v, u, open)) in world
            .query::<(
                &Position<DVec1>,
                &Velocity<DVec1>,
                &InternalEnergy,
                &OpeningRates<DVec1>,
            )>()
            .iter(&world)
            .enumerate()
        {
            // x0 + dt (v0 + dt/2 a) = x0 + 0.5 (2 - 1); v0 + dt a; u0 + dt du/dt.
            assert_eq!(x.0, DVec1((k as f64 + 0.5) * 0.1 + 0.5));
            assert_eq!(v.0, DVec1(0.0));
            assert_eq!(u.0, 6.0);
            assert_eq!(
                *open,
                OpeningRates {
                    a: DVec1(-4.0),
                    du: 6.0
                }
            );
        }
        let time = world.resource::<SimTime>();
        assert_eq!((time.step_start, time.t, time.step), (1.0, 1.5, 1));
    }
}
