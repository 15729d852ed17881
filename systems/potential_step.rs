//! An external potential's limit on the time step: every gas particle's step below
//! `f t_dyn(x_i)` and, for live point masses, the run's step below `f t_dyn(x_b)`, with
//! `t_dyn` the potential's dynamical time at the particle ([`crate::plugins::potentials::Law`])
//! and `f` its `timestep` (default the integrator's `acceleration` factor `C_acc`). With
//! individual time steps the gas limits are the particles' own ([`StepLimit`]).
//!
//! Reads: `ParticleId, Position` (gas), `PointMass, Position` (bodies), `External<P>`, `GravitationalConstant`,
//! `Integrator`. Writes: `StepLimit` (lowers).

use crate::components::{ParticleId, PointMass, Position};
use crate::dim::Vector;
use crate::gravity::external::{External, Law};
use crate::integrator::Integrator;
use crate::resources::{GravitationalConstant, StepLimit, Timings};
use crate::table::Gas;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "potential_step";

pub fn potential_step<V: Vector, P: Law>(
    gas: Query<(&ParticleId, &Position<V>), Gas>,
    bodies: Query<(&PointMass, &Position<V>)>,
    (potential, g): (Res<External<P>>, Res<GravitationalConstant>),
    integrator: Res<Integrator>,
    mut limit: ResMut<StepLimit>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (law, g) = (&potential.law, g.0);
    let f = law.timestep().unwrap_or_else(|| integrator.acceleration());
    for (body, x) in &bodies {
        if body.live {
            limit.lower_run(f * law.dynamical_time(x.0, g));
        }
    }
    let rows = gas.iter().len();
    for (row, (id, x)) in gas.iter().enumerate() {
        limit.lower_row(row, rows, f * law.dynamical_time(x.0, g), id.0);
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::testing::{Kepler, at_rest, world_with};
    use glam::DVec2;

    #[test]
    fn the_nearest_particle_sets_the_step() {
        let points = [3.0, 0.5, 0.01].map(|r| DVec2::new(0.0, r));
        let init = at_rest(10, &points, |_| 1.0);
        let mut world = world_with(&init, Domain::open());
        let law = Kepler {
            gm: 2.0,
            softening: 0.1,
            timestep: Some(0.05),
        };
        world.insert_resource(External { law });
        let mut schedule = Schedule::default();
        schedule.add_systems(potential_step::<DVec2, Kepler>);
        schedule.run(&mut world);
        // Inside the softening, t_dyn at s: sqrt(s^3 / gm).
        let limit = world.resource::<StepLimit>().clone();
        assert!(
            (limit.dt - 0.05 * (0.001f64 / 2.0).sqrt()).abs() < 1e-15,
            "{}",
            limit.dt
        );
        assert_eq!(limit.particle, 12);
    }
}
