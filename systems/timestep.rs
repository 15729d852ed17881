//! Time step: `dt = min_i min(C_cour h_i / v_sig,i, C_acc sqrt(h_i / |a_i|), C_u u_i / |du_i/dt|)`
//! (the last only where `du/dt < 0`: a cooling particle loses at most the fraction `C_u` of its
//! energy per step, so expansion into vacuum cannot drive `u` negative; heating is left to the
//! Courant limit, since a cold gas being shocked has `u ~ 0` and would stall the run), and the
//! limits the plug-ins set this step ([`StepLimit`]), then cut to land exactly on the next stop (an output
//! or the end): a step that would overshoot ends on it, and one that would leave less than half
//! a step before it is halved, to avoid a sliver. A step below `min_dt` marks the run as
//! collapsed.
//!
//! With several ranks the step is the smallest of every rank's own particles' (ghosts left
//! out), the same on all of them.
//!
//! Reads: `SmoothingLength, SignalSpeed, Acceleration, InternalEnergy, EnergyRate, ParticleId`
//! of the gas, `Ranks`, `Halo` (`owned`), `Integrator`,
//! `StepLimit`. Writes: `SimTime` (`dt`, `stable_dt`, `limiting`, `lands`), `StepLimit` (reset),
//! `Health` when the step collapses.

use crate::components::{
    Acceleration, EnergyRate, InternalEnergy, ParticleId, SignalSpeed, SmoothingLength,
};
use crate::dim::Vector;
use crate::halo::Share;
use crate::integrator::Integrator;
use crate::resources::{Health, SimTime, StepLimit, Timings, Unphysical};
use crate::table::Gas;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "timestep";

/// What a particle's `du/dt` allows: `C_u u / |du/dt|` when it cools, no limit otherwise.
pub fn energy_dt(u: f64, dudt: f64, integrator: &Integrator) -> f64 {
    if dudt < 0.0 {
        integrator.energy() * u / -dudt
    } else {
        f64::INFINITY
    }
}

/// A particle's own limit: its motion's ([`particle_dt`]) and its energy's ([`energy_dt`]).
pub fn own_dt<V: Vector>(
    h: f64,
    vsig: f64,
    a: V,
    (u, dudt): (f64, f64),
    integrator: &Integrator,
) -> f64 {
    particle_dt(h, vsig, a.norm2().sqrt(), integrator).min(energy_dt(u, dudt, integrator))
}

/// The failure of a step `dt` below `min_dt` (or not a number) set by `particle` at `t`.
pub fn below_min_dt(
    system: &'static str,
    particle: u64,
    t: f64,
    dt: f64,
    min_dt: f64,
) -> Option<Unphysical> {
    (dt < min_dt || dt.is_nan()).then(|| Unphysical {
        system,
        particle,
        time: t,
        what: format!("time step {dt:e} below min_dt {min_dt:e}"),
        limit: false,
    })
}

/// Largest stable step of one particle from its motion.
pub fn particle_dt(h: f64, vsig: f64, acc: f64, integrator: &Integrator) -> f64 {
    let courant = if vsig > 0.0 {
        integrator.courant() * h / vsig
    } else {
        f64::INFINITY
    };
    let accel = if acc > 0.0 {
        integrator.acceleration() * (h / acc).sqrt()
    } else {
        f64::INFINITY
    };
    courant.min(accel)
}

/// What a particle's own limit reads.
pub type Row<'a, V> = (
    &'a ParticleId,
    &'a SmoothingLength,
    &'a SignalSpeed,
    &'a Acceleration<V>,
    &'a InternalEnergy,
    &'a EnergyRate,
);

pub fn timestep<V: Vector>(
    gas: Query<Row<V>, Gas>,
    share: Share,
    integrator: Res<Integrator>,
    mut limit: ResMut<StepLimit>,
    mut time: ResMut<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (mut dt, mut limiting) = (limit.dt, limit.particle);
    for (i, (id, h, vsig, a, u, dudt)) in gas.iter().enumerate() {
        if !share.owns(i) {
            continue;
        }
        let dti = own_dt(h.0, vsig.0, a.0, (u.0, dudt.0), &integrator);
        if dti < dt {
            dt = dti;
            limiting = id.0;
        }
    }
    (dt, limiting) = share.ranks.min_tagged((dt, limiting));
    limit.reset();
    let min_dt = integrator.min_dt();
    if let Some(failure) = below_min_dt(NAME, limiting, time.t, dt, min_dt) {
        health.fail(failure);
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
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn courant_and_acceleration_limits() {
        let s = Integrator::paper();
        assert_eq!(particle_dt(0.1, 2.0, 0.0, &s), 0.3 * 0.1 / 2.0);
        assert_eq!(
            particle_dt(0.1, 0.0, 1000.0, &s),
            0.25 * (0.1f64 / 1000.0).sqrt()
        );
        assert_eq!(particle_dt(0.1, 0.0, 0.0, &s), f64::INFINITY);
    }

    #[test]
    fn cooling_particles_lose_at_most_c_u_of_their_energy() {
        let s = Integrator::paper();
        assert_eq!(energy_dt(2.0, -10.0, &s), 0.3 * 2.0 / 10.0);
        assert_eq!(energy_dt(2.0, 10.0, &s), f64::INFINITY);
        assert_eq!(energy_dt(0.0, 0.0, &s), f64::INFINITY);
        // A first-order step of that length leaves 1 - C_u of u.
        let dt = energy_dt(2.0, -10.0, &s);
        assert!((2.0 - 10.0 * dt - 0.7 * 2.0).abs() < 1e-15);
    }

    fn step_of(vsig: f64, limit: StepLimit, next_stop: f64) -> SimTime {
        let init = lattice_1d(4, 0.1, 1.0, 1.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for (k, mut s) in world
            .query::<&mut SignalSpeed>()
            .iter_mut(&mut world)
            .enumerate()
        {
            s.0 = vsig * (1.0 + k as f64);
        }
        world.insert_resource(limit);
        world.resource_mut::<SimTime>().next_stop = next_stop;
        let mut schedule = Schedule::default();
        schedule.add_systems(timestep::<DVec1>);
        schedule.run(&mut world);
        assert_eq!(world.resource::<StepLimit>().dt, f64::INFINITY);
        world.resource::<SimTime>().clone()
    }

    #[test]
    fn fastest_particle_or_a_plugin_limit_sets_the_step() {
        // The fastest of the four has v_sig = 4: dt = 0.3 * 0.12 / 4.
        let t = step_of(1.0, StepLimit::default(), 1.0);
        assert!((t.stable_dt - 0.009).abs() < 1e-15);
        assert_eq!((t.limiting, t.dt, t.lands), (3, t.stable_dt, false));
        let mut limit = StepLimit::default();
        limit.lower_row(2, 4, 0.001, 77);
        let t = step_of(1.0, limit, 1.0);
        assert_eq!((t.stable_dt, t.limiting), (0.001, 77));
    }

    #[test]
    fn steps_land_on_the_next_stop_without_slivers() {
        let t = step_of(1.0, StepLimit::default(), 0.005);
        assert_eq!((t.dt, t.lands), (0.005, true));
        let t = step_of(1.0, StepLimit::default(), 0.012);
        assert_eq!((t.dt, t.lands), (0.006, false));
    }

    #[test]
    fn a_collapsing_step_is_reported() {
        let init = lattice_1d(2, 0.1, 1.0, 1.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        let mut limit = StepLimit::default();
        limit.lower(1e-20, 5);
        world.insert_resource(limit);
        let mut schedule = Schedule::default();
        schedule.add_systems(timestep::<DVec1>);
        schedule.run(&mut world);
        let failure = world.resource::<Health>().0.clone().expect("collapsed");
        assert_eq!((failure.system, failure.particle), (NAME, 5));
    }
}
