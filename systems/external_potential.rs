//! An external potential's pull: `a_i += -grad phi(x_i)`, `g_i += -grad phi(x_i)`,
//! `phi_i += phi(x_i)` for every gas particle being evaluated, `a_b += -grad phi(x_b)` for
//! every live point mass (a fixed one stays put), and `PotentialEnergy::external += sum_i m_i
//! phi(x_i) + sum_b m_b phi(x_b)` over all of them (the law: [`crate::plugins::potentials`]).
//!
//! The field is fixed, so momentum is not conserved: the potential's source takes it up. With
//! individual time steps only the active gas rows are written; the energy sums every particle
//! at its drifted position. The gas's energy is an exact sum ([`crate::sum`]), on several
//! ranks over every rank's own particles joined over the ranks; the bodies' terms follow, in
//! their order, on every rank alike.
//!
//! Reads: `Position, Mass, BlockStep` (gas), `PointMass, Position, Mass` (bodies),
//! `External<P>`, `GravitationalConstant`, `BlockClock`, `Halo` and `Ranks` (several ranks).
//! Writes (adds): `Acceleration`, `GravityAcceleration`,
//! `Potential` (gas), `Acceleration` (live bodies), `PotentialEnergy` (`external`).

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::gravity::external::{External, Law};
use crate::halo::Share;
use crate::pairs::par_map;
use crate::resources::{GravitationalConstant, PotentialEnergy, Timings};
use crate::sum::ExactSum;
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "external_potential";

type GasRow<'a, V> = (
    (&'a Position<V>, &'a Mass, &'a BlockStep),
    (
        &'a mut Acceleration<V>,
        &'a mut GravityAcceleration<V>,
        &'a mut Potential,
    ),
);

type Body<'a, V> = (
    &'a PointMass,
    &'a Position<V>,
    &'a Mass,
    &'a mut Acceleration<V>,
);

pub fn external_potential<V: Vector, P: Law>(
    mut gas: Query<GasRow<V>, Gas>,
    mut bodies: Query<Body<V>>,
    (potential, g): (Res<External<P>>, Res<GravitationalConstant>),
    clock: Res<BlockClock>,
    share: Share,
    mut energy: ResMut<PotentialEnergy>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (law, g) = (&potential.law, g.0);
    let table = one_table(gas.contiguous_iter_mut());
    let (x, m): (&[V], &[f64]) = match &table {
        Some(((x, m, _), _)) => (values(x), values(m)),
        None => (&[], &[]),
    };
    let field = par_map(x.len(), |i| law.field(x[i], g));
    let [gas_energy] = share.own_sums(x.len(), |i, s: &mut [ExactSum; 1]| {
        s[0] += m[i] * field[i].1;
    });
    let mut external = gas_energy.value();
    if let Some(((_, _, steps), (acc, grav, pot))) = table {
        let active = clock.active_rows(steps);
        let (acc, grav, pot) = (value_slice(acc), value_slice(grav), value_slice(pot));
        for (i, &(a, phi)) in field.iter().enumerate() {
            if active.as_ref().is_none_or(|act| act[i]) {
                acc[i] += a;
                grav[i] += a;
                pot[i] += phi;
            }
        }
    }
    for (body, x, m, mut a) in &mut bodies {
        let (pull, phi) = law.field(x.0, g);
        external += m.0 * phi;
        if body.live {
            a.0 += pull;
        }
    }
    energy.external += external;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::systems::reset_forces::reset_forces;
    use crate::testing::{Kepler, at_rest, world_with};
    use glam::{DVec2, DVec3};

    #[test]
    fn adds_the_field_to_the_gas_and_live_bodies_and_counts_its_energy() {
        let points = [DVec2::new(1.0, 0.0), DVec2::new(0.0, -2.0)];
        let init = at_rest(0, &points, |k| 0.5 + k as f64);
        let mut world = world_with(&init, Domain::open());
        let law = Kepler {
            gm: 2.0,
            softening: 0.5,
            timestep: None,
        };
        world.insert_resource(External { law: law.clone() });
        world.insert_resource(GravitationalConstant(1.5));
        world.insert_resource(PotentialEnergy::default());
        let body = |live| PointMass {
            id: 0,
            softening: 0.1,
            live,
            accretion_radius: None,
            spin: DVec3::ZERO,
        };
        spawn_point_mass(
            &mut world,
            body(true),
            DVec2::new(0.0, 3.0),
            DVec2::ZERO,
            4.0,
        );
        spawn_point_mass(
            &mut world,
            body(false),
            DVec2::new(3.0, 0.0),
            DVec2::ZERO,
            4.0,
        );
        // Something else has pulled already: the potential adds to it.
        for mut a in world
            .query::<&mut Acceleration<DVec2>>()
            .iter_mut(&mut world)
        {
            a.0 = DVec2::new(10.0, 0.0);
        }
        let mut schedule = Schedule::default();
        schedule.add_systems((reset_forces::<DVec2>, external_potential::<DVec2, Kepler>).chain());
        schedule.run(&mut world);
        let mut e = 0.0;
        let mut q = world.query_filtered::<(
            &Position<DVec2>,
            &Mass,
            &Acceleration<DVec2>,
            &GravityAcceleration<DVec2>,
            &Potential,
        ), Gas>();
        for (x, m, a, g, phi) in q.iter(&world) {
            let (pull, f) = law.field(x.0, 1.5);
            assert_eq!((g.0, phi.0), (pull, f));
            assert_eq!(a.0, DVec2::new(10.0, 0.0) + pull);
            e += m.0 * f;
        }
        let mut b = world.query::<(&PointMass, &Position<DVec2>, &Acceleration<DVec2>)>();
        for (body, x, a) in b.iter(&world) {
            e += 4.0 * law.field(x.0, 1.5).1;
            let expect = if body.live {
                law.field(x.0, 1.5).0
            } else {
                DVec2::ZERO
            };
            assert_eq!(
                a.0, expect,
                "the reset zeroes every body, the potential pulls live ones"
            );
        }
        assert!((world.resource::<PotentialEnergy>().external - e).abs() < 1e-14);
    }

    #[test]
    fn on_three_ranks_the_energy_has_the_bits_of_one_process() {
        use crate::testing::{lattice_2d, with_ghosts_on_three_ranks};
        let init = lattice_2d(20, 0.05, 1.0, 1.0, |_| DVec2::ZERO);
        let pull = |world: &mut World| {
            world.insert_resource(External {
                law: Kepler {
                    gm: 2.0,
                    softening: 0.1,
                    timestep: None,
                },
            });
            world.insert_resource(PotentialEnergy::default());
            let mut schedule = Schedule::default();
            schedule
                .add_systems((reset_forces::<DVec2>, external_potential::<DVec2, Kepler>).chain());
            schedule.run(world);
            world.resource::<PotentialEnergy>().external.to_bits()
        };
        let alone = pull(&mut world_with(&init, Domain::open()));
        let shared = with_ghosts_on_three_ranks(&init, Domain::open(), pull);
        assert_eq!(shared, vec![alone; 3]);
    }
}
