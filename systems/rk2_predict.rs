//! RK2 (midpoint) predictor: `y_1/2 = y_0 + dt/2 f(y_0)` for `y = (x, v, u)`, with
//! `f = (v, dv/dt, du/dt)` from the evaluation at `t`; the clock moves to `t + dt/2`.
//!
//! Reads: `SavedState, Acceleration, EnergyRate`, `SimTime`.
//! Writes: `Position, Velocity, InternalEnergy`, `SimTime` (`t`, `step_start`).

use crate::components::{Acceleration, EnergyRate, InternalEnergy, Position, SavedState, Velocity};
use crate::dim::Vector;
use crate::resources::{SimTime, Timings};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "rk2_predict";

type State<'a, V> = (
    &'a mut Position<V>,
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a SavedState<V>,
    &'a Acceleration<V>,
    &'a EnergyRate,
);

pub fn rk2_predict<V: Vector>(
    mut query: Query<State<V>>,
    mut time: ResMut<SimTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let half = 0.5 * time.dt;
    for (mut x, mut v, mut u, s, a, du) in query.iter_mut() {
        x.0 = s.x + s.v * half;
        v.0 = s.v + a.0 * half;
        u.0 = s.u + du.0 * half;
    }
    time.step_start = time.t;
    time.t += half;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, set_rates, world_with};

    #[test]
    fn moves_half_a_step_from_the_saved_state() {
        let init = lattice_1d(3, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::open());
        set_rates(&mut world, DVec1(-4.0), 6.0);
        for (k, mut s) in world
            .query::<&mut SavedState<DVec1>>()
            .iter_mut(&mut world)
            .enumerate()
        {
            *s = SavedState {
                x: DVec1(k as f64),
                v: DVec1(2.0),
                u: 3.0,
            };
        }
        world.insert_resource(SimTime {
            t: 1.0,
            dt: 0.5,
            ..Default::default()
        });
        let mut schedule = Schedule::default();
        schedule.add_systems(rk2_predict::<DVec1>);
        schedule.run(&mut world);
        for (k, (x, v, u)) in world
            .query::<(&Position<DVec1>, &Velocity<DVec1>, &InternalEnergy)>()
            .iter(&world)
            .enumerate()
        {
            // x0 + dt/2 v0, v0 + dt/2 a, u0 + dt/2 du/dt.
            assert_eq!(x.0, DVec1(k as f64 + 0.5));
            assert_eq!(v.0, DVec1(1.0));
            assert_eq!(u.0, 4.5);
        }
        let time = world.resource::<SimTime>();
        assert_eq!((time.step_start, time.t), (1.0, 1.25));
    }
}
