//! Time step: `dt = min_i min(C_cour h_i / v_sig,i, C_acc sqrt(h_i / |a_i|))`, then cut to land
//! exactly on the next stop (an output or the end): a step that would overshoot ends on it,
//! and one that would leave less than half a step before it is halved, to avoid a sliver.
//! A step below `min_dt` marks the run as collapsed.
//!
//! Point masses add two limits: every gas particle's step stays below
//! `C_acc sqrt(max(r_ib, eps_b)^3 / (G m_b))` for each body `b` (a fraction of the time to fall
//! in, which the `h`-based limit misses for a particle with few neighbours), and a live body's
//! below `C_acc sqrt(eps_b / |a_b|)`.
//!
//! Reads: `SmoothingLength, SignalSpeed, Acceleration, ParticleId, Position`, the bodies'
//! `PointMass, Position, Mass, Acceleration`, `Settings`.
//! Writes: `SimTime` (`dt`, `stable_dt`, `limiting`), `Health` when the step collapses.

use crate::components::{
    Acceleration, Mass, ParticleId, PointMass, Position, SignalSpeed, SmoothingLength,
};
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

type Gas<'a, V> = (
    &'a ParticleId,
    &'a SmoothingLength,
    &'a SignalSpeed,
    &'a Acceleration<V>,
    &'a Position<V>,
);

pub fn timestep<V: Vector>(
    query: Query<Gas<V>>,
    bodies: Query<(&PointMass, &Position<V>, &Mass, &Acceleration<V>)>,
    settings: Res<Settings>,
    mut time: ResMut<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (mut dt, mut limiting) = (f64::INFINITY, 0);
    let pulls: Vec<(V, f64, f64)> = bodies
        .iter()
        .map(|(b, x, m, a)| {
            if b.live {
                let ab = a.0.norm2().sqrt();
                if ab > 0.0 {
                    dt = dt.min(settings.acceleration_factor * (b.softening / ab).sqrt());
                }
            }
            (x.0, settings.g * m.0, b.softening)
        })
        .collect();
    for (id, h, vsig, a, x) in query.iter() {
        let mut dti = particle_dt(h.0, vsig.0, a.0.norm2().sqrt(), &settings);
        for &(xb, gm, eps) in &pulls {
            let r = (x.0 - xb).norm2().sqrt().max(eps);
            dti = dti.min(settings.acceleration_factor * (r * r * r / gm).sqrt());
        }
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
            limit: false,
        });
    }
    time.stable_dt = dt;
    time.limiting = limiting;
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
