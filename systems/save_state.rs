//! First act of an RK2 step: remember `x0, v0, u0`.
//!
//! Reads: `Position, Velocity, InternalEnergy`. Writes: `SavedState`.

use crate::components::{InternalEnergy, Position, SavedState, Velocity};
use crate::dim::Vector;
use crate::resources::Timings;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "save_state";

type State<'a, V> = (
    &'a Position<V>,
    &'a Velocity<V>,
    &'a InternalEnergy,
    &'a mut SavedState<V>,
);

pub fn save_state<V: Vector>(mut query: Query<State<V>>, mut timings: ResMut<Timings>) {
    let start = Instant::now();
    for (x, v, u, mut saved) in query.iter_mut() {
        *saved = SavedState {
            x: x.0,
            v: v.0,
            u: u.0,
        };
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn remembers_every_particles_state() {
        let mut init = lattice_1d(5, 0.1, 1.0, 2.0);
        for (k, p) in init.iter_mut().enumerate() {
            p.v = DVec1(k as f64 - 2.0);
            p.u = 1.0 + k as f64;
        }
        let mut world = world_with(&init, crate::domain::Domain::open());
        for (mut x, mut s) in world
            .query::<(&mut Position<DVec1>, &mut SavedState<DVec1>)>()
            .iter_mut(&mut world)
        {
            x.0.0 += 10.0;
            s.u = -1.0;
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(save_state::<DVec1>);
        schedule.run(&mut world);
        for (x, v, u, s) in world
            .query::<(
                &Position<DVec1>,
                &Velocity<DVec1>,
                &InternalEnergy,
                &SavedState<DVec1>,
            )>()
            .iter(&world)
        {
            assert_eq!((s.x, s.v, s.u), (x.0, v.0, u.0));
        }
        assert_eq!(world.resource::<Timings>().calls(NAME), 1);
    }
}
