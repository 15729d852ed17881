//! A cooling law's limit on the time step: every gas particle's step below `f t_cool(rho, u)`,
//! `t_cool = u / |du/dt|` and `f` the law's `timestep`, for the accuracy of the coupling with the
//! flow (the exact integration of [`crate::systems::cooling`] needs no limit for stability).
//! With individual time steps the limit is each particle's own: it sets that particle's bin,
//! not everyone's.
//!
//! Reads: `ParticleId, Density, InternalEnergy`, the law `L`. Writes: `StepLimit` (lowers the
//! run's limit or the rows').

use super::cooling::CoolingLaw;
use crate::components::{Density, InternalEnergy, ParticleId};
use crate::resources::{StepLimit, Timings};
use crate::table::{Gas, one_table};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "cooling_step";

pub fn cooling_step<L: CoolingLaw>(
    gas: Query<(&ParticleId, &Density, &InternalEnergy), Gas>,
    law: Res<L>,
    mut limit: ResMut<StepLimit>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let factor = law.timestep().unwrap_or(f64::INFINITY);
    if let Some((id, rho, u)) = one_table(gas.contiguous_iter()) {
        for i in 0..id.len() {
            let dt = factor * law.time(rho[i].0, u[i].0);
            limit.lower_row(i, id.len(), dt, id[i].0);
        }
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::plugins::cooling::Cooling;
    use crate::testing::{lattice_1d, world_with};
    use approx::assert_relative_eq;

    /// `du/dt = -2 rho^a u`, the step at most a tenth of the cooling time.
    fn law(a: f64) -> Cooling {
        Cooling {
            lambda: 2.0,
            density_exponent: a,
            energy_exponent: 1.0,
            u_min: 0.0,
            timestep: Some(0.1),
        }
    }

    fn limit_of(world: &mut World) -> StepLimit {
        let mut schedule = Schedule::default();
        schedule.add_systems(cooling_step::<Cooling>);
        schedule.run(world);
        world.resource::<StepLimit>().clone()
    }

    #[test]
    fn the_run_step_stays_below_a_tenth_of_the_cooling_time() {
        let init = lattice_1d(10, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for mut rho in world.query::<&mut Density>().iter_mut(&mut world) {
            rho.0 = 1.0;
        }
        world.insert_resource(law(0.0));
        // The cooling time is 1/2: dt <= 0.05.
        assert_relative_eq!(limit_of(&mut world).dt, 0.05, max_relative = 1e-15);
    }

    #[test]
    fn with_individual_steps_each_particle_gets_its_own_limit() {
        let init = lattice_1d(6, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for (k, mut rho) in world
            .query::<&mut Density>()
            .iter_mut(&mut world)
            .enumerate()
        {
            rho.0 = 1.0 + k as f64;
        }
        // du/dt = -2 rho u: the cooling time is 1 / (2 rho).
        world.insert_resource(law(1.0));
        let rho: Vec<f64> = world
            .query::<&Density>()
            .iter(&world)
            .map(|r| r.0)
            .collect();
        let limit = limit_of(&mut world);
        assert_eq!((limit.every, limit.run), (f64::INFINITY, f64::INFINITY));
        assert_eq!(limit.rows.len(), 6);
        for (row, rho) in rho.iter().enumerate() {
            assert_relative_eq!(limit.of_row(row), 0.1 / (2.0 * rho), max_relative = 1e-15);
        }
    }
}
