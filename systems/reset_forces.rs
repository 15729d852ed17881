//! The start of the plug-ins' forces: `g_i = 0`, `phi_i = 0` for every gas particle being
//! evaluated, `a_b = 0` for every point mass, and `PotentialEnergy::external = 0`, so that
//! every gravitational plug-in (self-gravity, point masses, external potentials) adds its
//! part in schedule order and none needs to know whether another ran first.
//!
//! The zero written is `-0.0`, the exact additive identity (`-0.0 + x == x` for every `x`,
//! `+0.0` and `-0.0` included), so a sum that starts from it has the bits of its first term.
//!
//! Runs in `Phase::Reset` when a plug-in keeps `PotentialEnergy` (every gravitational one
//! does). With individual time steps only the active gas rows are reset: the others keep the
//! fields of their last evaluation, as every force column does.
//!
//! Reads: `BlockStep`, `BlockClock`. Writes: `GravityAcceleration`, `Potential` (gas),
//! `Acceleration` (point masses), `PotentialEnergy` (`external`).

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::resources::{PotentialEnergy, Timings};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "reset_forces";

type GasRow<'a, V> = (
    &'a BlockStep,
    (&'a mut GravityAcceleration<V>, &'a mut Potential),
);

pub fn reset_forces<V: Vector>(
    mut gas: Query<GasRow<V>, Gas>,
    mut bodies: Query<&mut Acceleration<V>, With<PointMass>>,
    clock: Res<BlockClock>,
    mut energy: ResMut<PotentialEnergy>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let zero = V::from_fn(|_| -0.0);
    if let Some((steps, (g, phi))) = one_table(gas.contiguous_iter_mut()) {
        let active = clock.active_rows(steps);
        for (i, (g, phi)) in value_slice(g).iter_mut().zip(value_slice(phi)).enumerate() {
            if active.as_ref().is_none_or(|a| a[i]) {
                *g = zero;
                *phi = -0.0;
            }
        }
    }
    for mut a in &mut bodies {
        a.0 = zero;
    }
    energy.external = -0.0;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn sums_started_from_the_reset_keep_the_bits_of_their_first_term() {
        for x in [0.0, -0.0, 1.5, -2.25, f64::MIN_POSITIVE, 1e300] {
            assert_eq!((-0.0 + x).to_bits(), x.to_bits(), "{x}");
        }
    }

    #[test]
    fn gas_fields_bodies_and_the_external_energy_are_zeroed_active_rows_only() {
        let mut world = world_with(&lattice_1d(4, 0.25, 1.0, 1.0), Domain::<DVec1>::open());
        for (mut g, mut phi) in world
            .query::<(&mut GravityAcceleration<DVec1>, &mut Potential)>()
            .iter_mut(&mut world)
        {
            g.0 = DVec1(3.0);
            phi.0 = -7.0;
        }
        let body = PointMass {
            id: 0,
            softening: 0.1,
            live: true,
            accretion_radius: None,
            spin: glam::DVec3::ZERO,
        };
        spawn_point_mass(&mut world, body, DVec1(0.0), DVec1(0.0), 1.0);
        for mut a in world
            .query_filtered::<&mut Acceleration<DVec1>, With<PointMass>>()
            .iter_mut(&mut world)
        {
            a.0 = DVec1(5.0);
        }
        world.insert_resource(PotentialEnergy {
            self_gravity: 2.0,
            external: 4.0,
        });
        // With individual steps, rows 1 and 3 are between their steps' ends.
        let mut clock = BlockClock::new(true);
        clock.synchronised = false;
        clock.tick = 4;
        world.insert_resource(clock);
        for (k, mut s) in world
            .query::<&mut BlockStep>()
            .iter_mut(&mut world)
            .enumerate()
        {
            *s = BlockStep {
                start: 0,
                end: if k % 2 == 0 { 4 } else { 8 },
                bin: 0,
            };
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(reset_forces::<DVec1>);
        schedule.run(&mut world);
        let rows: Vec<(f64, f64)> = world
            .query::<(&GravityAcceleration<DVec1>, &Potential)>()
            .iter(&world)
            .map(|(g, phi)| (g.0.0, phi.0))
            .collect();
        for (k, &(g, phi)) in rows.iter().enumerate() {
            if k % 2 == 0 {
                assert_eq!(
                    (g.to_bits(), phi.to_bits()),
                    ((-0.0f64).to_bits(), (-0.0f64).to_bits())
                );
            } else {
                assert_eq!((g, phi), (3.0, -7.0));
            }
        }
        let mut bodies = world.query_filtered::<&Acceleration<DVec1>, With<PointMass>>();
        assert_eq!(
            bodies.single(&world).unwrap().0.0.to_bits(),
            (-0.0f64).to_bits()
        );
        let e = world.resource::<PotentialEnergy>();
        assert_eq!(
            (e.self_gravity, e.external.to_bits()),
            (2.0, (-0.0f64).to_bits())
        );
    }
}
