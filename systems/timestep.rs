//! Time step: `dt = min_i min(C_cour h_i / v_sig,i, C_acc sqrt(h_i / |a_i|))`, then cut to land
//! exactly on the next stop (an output or the end): a step that would overshoot ends on it,
//! and one that would leave less than half a step before it is halved, to avoid a sliver.
//! A step below `min_dt` marks the run as collapsed.
//!
//! Reads: `SmoothingLength, SignalSpeed, Acceleration, ParticleId`, `Settings`.
//! Writes: `SimTime` (`dt`), `Health` when the step collapses.

use crate::components::{Acceleration, ParticleId, SignalSpeed, SmoothingLength};
use crate::dim::Vector;
use crate::resources::{Health, Settings, SimTime, Timings, Unphysical};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "timestep";

/// Largest stable step of one particle.
pub fn particle_dt(h: f64, vsig: f64, acc: f64, s: &Settings) -> f64 {
    let courant = if vsig > 0.0 {
        s.courant * h / vsig
    } else {
        f64::INFINITY
    };
    let accel = if acc > 0.0 {
        s.acceleration_factor * (h / acc).sqrt()
    } else {
        f64::INFINITY
    };
    courant.min(accel)
}

pub fn timestep<V: Vector>(
    query: Query<(
        &ParticleId,
        &SmoothingLength,
        &SignalSpeed,
        &Acceleration<V>,
    )>,
    settings: Res<Settings>,
    mut time: ResMut<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (mut dt, mut limiting) = (f64::INFINITY, 0);
    for (id, h, vsig, a) in query.iter() {
        let dti = particle_dt(h.0, vsig.0, a.0.norm2().sqrt(), &settings);
        if dti < dt {
            dt = dti;
            limiting = id.0;
        }
    }
    if dt < settings.min_dt || dt.is_nan() {
        health.fail(Unphysical {
            system: NAME,
            particle: limiting,
            time: time.t,
            what: format!("time step {dt:e} below min_dt {:e}", settings.min_dt),
        });
    }
    let left = time.next_stop - time.t;
    time.lands = dt >= left;
    time.dt = if time.lands {
        left
    } else if dt > 0.5 * left {
        0.5 * left
    } else {
        dt
    };
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn courant_and_acceleration_limits() {
        let s = Settings::default();
        assert_eq!(particle_dt(0.1, 2.0, 0.0, &s), 0.3 * 0.1 / 2.0);
        assert_eq!(
            particle_dt(0.1, 0.0, 1000.0, &s),
            0.25 * (0.1f64 / 1000.0).sqrt()
        );
        assert_eq!(particle_dt(0.1, 0.0, 0.0, &s), f64::INFINITY);
    }
}
