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
