//! The point masses' limits on the time step: every gas particle's step stays below
//! `C_acc sqrt(max(r_ib, eps_b)^3 / (G m_b))` for each body `b` (a fraction of the time to fall
//! in, which the `h`-based limit misses for a particle with few neighbours), and a live body's
//! below `C_acc sqrt(eps_b / |a_b|)`. With individual time steps the first are the gas
//! particles' own limits and the second the run's step ([`StepLimit`]).
//!
//! Reads: `ParticleId, Position` of the gas, `PointMass, Position, Mass, Acceleration` of the
//! bodies, `GravitationalConstant`, `Integrator` (`C_acc`). Writes: `StepLimit` (lowers).

use crate::components::{Acceleration, Mass, ParticleId, PointMass, Position};
use crate::dim::Vector;
use crate::integrator::Integrator;
use crate::resources::{GravitationalConstant, StepLimit, Timings};
use crate::table::Gas;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "point_mass_step";

pub fn point_mass_step<V: Vector>(
    gas: Query<(&ParticleId, &Position<V>), Gas>,
    bodies: Query<(&PointMass, &Position<V>, &Mass, &Acceleration<V>)>,
    g: Res<GravitationalConstant>,
    integrator: Res<Integrator>,
    mut limit: ResMut<StepLimit>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let c_acc = integrator.acceleration();
    let mut body_dt = f64::INFINITY;
    let pulls: Vec<(V, f64, f64)> = bodies
        .iter()
        .map(|(b, x, m, a)| {
            let ab = a.0.norm2().sqrt();
            if b.live && ab > 0.0 {
                body_dt = body_dt.min(c_acc * (b.softening / ab).sqrt());
            }
            (x.0, g.0 * m.0, b.softening)
        })
        .collect();
    limit.lower_run(body_dt);
    let rows = gas.iter().len();
    for (row, (id, x)) in gas.iter().enumerate() {
        for &(xb, gm, eps) in &pulls {
            let r = (x.0 - xb).norm2().sqrt().max(eps);
            limit.lower_row(row, rows, c_acc * (r * r * r / gm).sqrt(), id.0);
        }
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::spawn_point_mass;
    use crate::domain::Domain;
    use crate::testing::{at_rest, world_with};
    use glam::{DVec2, DVec3};

    #[test]
    fn gas_near_a_body_and_a_pulled_live_body_limit_the_step() {
        let init = at_rest(10, &[DVec2::new(2.0, 0.0), DVec2::new(0.5, 0.0)], |_| 1.0);
        let mut world = world_with(&init, Domain::open());
        world.insert_resource(StepLimit::default());
        let body = PointMass {
            id: 0,
            softening: 0.1,
            live: false,
            accretion_radius: None,
            spin: DVec3::ZERO,
        };
        spawn_point_mass(&mut world, body, DVec2::ZERO, DVec2::ZERO, 4.0);
        let mut schedule = Schedule::default();
        schedule.add_systems(point_mass_step::<DVec2>);
        schedule.run(&mut world);
        // The nearer particle (r = 0.5): 0.25 sqrt(0.125 / 4).
        let limit = world.resource::<StepLimit>().clone();
        assert!((limit.dt - 0.25 * (0.125f64 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(limit.particle, 11);

        // A live body pulled at |a| = 1000 by something: 0.25 sqrt(0.1 / 1000).
        let live = PointMass { live: true, ..body };
        let e = spawn_point_mass(&mut world, live, DVec2::new(9.0, 9.0), DVec2::ZERO, 1e-9);
        world
            .entity_mut(e)
            .insert(Acceleration(DVec2::new(1000.0, 0.0)));
        world.insert_resource(StepLimit::default());
        schedule.run(&mut world);
        let limit = world.resource::<StepLimit>().clone();
        assert!((limit.dt - 0.25 * (0.1f64 / 1000.0).sqrt()).abs() < 1e-15);
    }
}
