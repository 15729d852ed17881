//! Leapfrog closing kick, after the evaluation at the end of the step: the velocity and energy
//! the drift predicted with the opening derivatives get the second half-kick with the new ones,
//! `v_n+1 = v + dt/2 (a_n+1 - a_n)`, `u_n+1 = u + dt/2 ((du/dt)_n+1 - (du/dt)_n)`, which is
//! `v_n + dt/2 (a_n + a_n+1)` for the velocity as drifted. Written as a correction of the
//! predicted values, so what acted on them between the drift and the evaluation (operator-split
//! cooling, a wall's reflection) is kept.
//!
//! Runs in the `Finish` schedule, which the driver runs after the evaluation that ends a step.
//!
//! Reads: `Acceleration, EnergyRate, OpeningRates`, `SimTime` (`dt`). Writes: `Velocity,
//! InternalEnergy`.

use crate::components::{Acceleration, EnergyRate, InternalEnergy, OpeningRates, Velocity};
use crate::dim::Vector;
use crate::resources::{SimTime, Timings};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "leapfrog_kick";

/// What the closing kick of one particle or body reads and writes.
pub type State<'a, V> = (
    &'a mut Velocity<V>,
    &'a mut InternalEnergy,
    &'a OpeningRates<V>,
    &'a Acceleration<V>,
    &'a EnergyRate,
);

pub fn leapfrog_kick<V: Vector>(
    mut query: Query<State<V>>,
    time: Res<SimTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let half = 0.5 * time.dt;
    for (mut v, mut u, open, a, du) in query.iter_mut() {
        kick(&mut v.0, &mut u.0, open, (a.0, du.0), half);
    }
    timings.record(NAME, start);
}

/// The closing half-kick of a step of length `2 half`: `v += (a1 - a0) half`,
/// `u += ((du/dt)1 - (du/dt)0) half`.
#[inline(always)]
pub fn kick<V: Vector>(
    v: &mut V,
    u: &mut f64,
    open: &OpeningRates<V>,
    (a, du): (V, f64),
    half: f64,
) {
    *v += (a - open.a) * half;
    *u += (du - open.du) * half;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{ParticleInit, spawn_particles};
    use crate::dim::DVec1;
    use crate::systems::leapfrog_drift::leapfrog_drift;
    use crate::testing::{oscillator, oscillator_force, run_oscillator, set_rates};

    /// Harmonic oscillator `a = -x` through the two leapfrog systems, `steps` steps to t = 1:
    /// the position error and the energy error.
    fn errors(steps: u32) -> (f64, f64) {
        let mut world = oscillator(steps);
        let mut first = Schedule::default();
        first.add_systems(oscillator_force);
        first.run(&mut world);
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                leapfrog_drift::<DVec1>,
                oscillator_force,
                leapfrog_kick::<DVec1>,
            )
                .chain(),
        );
        let (x, v) = run_oscillator(&mut world, &mut schedule, steps);
        assert_eq!(world.resource::<SimTime>().step, steps as u64);
        ((x - 1f64.cos()).abs(), (0.5 * (x * x + v * v) - 0.5).abs())
    }

    #[test]
    fn second_order_on_an_oscillator() {
        let (e1, _) = errors(50);
        let (e2, _) = errors(100);
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.05, "order {order} ({e1} -> {e2})");
    }

    #[test]
    fn energy_error_is_bounded_and_second_order() {
        // Symplectic: the energy error of an oscillator oscillates at O(dt^2) without drift.
        let (_, w1) = errors(50);
        let (_, w2) = errors(100);
        assert!(w1 < 0.02 * 0.02 && w2 < w1, "{w1} {w2}");
        assert!(((w1 / w2).log2() - 2.0).abs() < 0.1, "{w1} -> {w2}");
    }

    #[test]
    fn kicks_by_half_the_change_of_the_derivatives() {
        let mut world = World::new();
        spawn_particles(
            &mut world,
            &[ParticleInit {
                id: 0,
                x: DVec1(0.0),
                v: DVec1(1.0),
                m: 1.0,
                u: 2.0,
                h: 1.0,
            }],
            1.0,
            &crate::integrator::Integrator::paper(),
        );
        world.insert_resource(SimTime {
            dt: 0.5,
            ..Default::default()
        });
        world.insert_resource(Timings::default());
        set_rates(&mut world, DVec1(3.0), -1.0);
        for mut open in world
            .query::<&mut OpeningRates<DVec1>>()
            .iter_mut(&mut world)
        {
            *open = OpeningRates {
                a: DVec1(1.0),
                du: 1.0,
            };
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(leapfrog_kick::<DVec1>);
        schedule.run(&mut world);
        let (v, u) = world
            .query::<(&Velocity<DVec1>, &InternalEnergy)>()
            .single(&world)
            .map(|(v, u)| (v.0.0, u.0))
            .unwrap();
        assert_eq!((v, u), (1.0 + 0.25 * 2.0, 2.0 - 0.25 * 2.0));
    }
}
