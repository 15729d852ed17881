//! RK2 (midpoint) corrector: `y_1 = y_0 + dt f(y_1/2)`, i.e. `x = x0 + dt v_1/2`,
//! `v = v0 + dt a_1/2`, `u = u0 + dt (du/dt)_1/2`; the clock lands on `t0 + dt` (exactly on
//! the next output or end time when the step was cut to reach it).
//!
//! Reads: `SavedState, Velocity, Acceleration, EnergyRate`, `SimTime`.
//! Writes: `Position, Velocity, InternalEnergy`, `SimTime` (`t`, `step`).

use crate::components::{Acceleration, EnergyRate, InternalEnergy, Position, SavedState, Velocity};
use crate::dim::Vector;
use crate::resources::{SimTime, Timings};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "rk2_correct";

type State<'a, V> = (
    &'a mut Position<V>,
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a SavedState<V>,
    &'a Acceleration<V>,
    &'a EnergyRate,
);

pub fn rk2_correct<V: Vector>(
    mut query: Query<State<V>>,
    mut time: ResMut<SimTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let dt = time.dt;
    for (mut x, mut v, mut u, s, a, du) in query.iter_mut() {
        x.0 = s.x + v.0 * dt;
        v.0 = s.v + a.0 * dt;
        u.0 = s.u + du.0 * dt;
    }
    time.complete_step();
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::systems::rk2_predict::rk2_predict;
    use crate::systems::save_state::save_state;
    use crate::testing::{oscillator, oscillator_force, run_oscillator};

    /// Harmonic oscillator `a = -x` through the real RK2 systems; returns the error at t = 1.
    fn oscillator_error(steps: u32) -> f64 {
        let mut world = oscillator(steps);
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                oscillator_force,
                save_state::<DVec1>,
                rk2_predict::<DVec1>,
                oscillator_force,
                rk2_correct::<DVec1>,
            )
                .chain(),
        );
        let (x, _) = run_oscillator(&mut world, &mut schedule, steps);
        (x - 1f64.cos()).abs()
    }

    #[test]
    fn second_order_on_an_oscillator() {
        let e1 = oscillator_error(50);
        let e2 = oscillator_error(100);
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.05, "order {order} ({e1} -> {e2})");
    }
}
