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
