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
    time.t = if time.lands {
        time.next_stop
    } else {
        time.step_start + dt
    };
    time.step += 1;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Mass, ParticleInit, spawn_particles};
    use crate::dim::DVec1;
    use crate::systems::rk2_predict::rk2_predict;
    use crate::systems::save_state::save_state;

    /// Harmonic oscillator `a = -x` through the real RK2 systems; returns the error at t = 1.
    fn oscillator_error(steps: u32) -> f64 {
        let mut world = World::new();
        spawn_particles(
            &mut world,
            &[ParticleInit {
                id: 0,
                x: DVec1(1.0),
                v: DVec1(0.0),
                m: 1.0,
                u: 1.0,
                h: 1.0,
            }],
            1.0,
        );
        let dt = 1.0 / steps as f64;
        world.insert_resource(SimTime {
            dt,
            next_stop: 1.0,
            ..Default::default()
        });
        world.insert_resource(Timings::default());
        fn force(mut q: Query<(&Position<DVec1>, &mut Acceleration<DVec1>, &Mass)>) {
            for (x, mut a, m) in q.iter_mut() {
                a.0 = -x.0 * (1.0 / m.0);
            }
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                force,
                save_state::<DVec1>,
                rk2_predict::<DVec1>,
                force,
                rk2_correct::<DVec1>,
            )
                .chain(),
        );
        for _ in 0..steps {
            schedule.run(&mut world);
        }
        assert!((world.resource::<SimTime>().t - 1.0).abs() < 1e-12);
        let x = world
            .query::<&Position<DVec1>>()
            .single(&world)
            .unwrap()
            .0
            .0;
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
