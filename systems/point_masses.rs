//! Point masses: the softened pull of each body `b` on the gas and, for live bodies, the
//! gas's pull back on it and the bodies' pulls on each other:
//!
//! `a_i += -G sum_b m_b (x_i - x_b) K(|x_i - x_b|, eps_b)`, `phi_i += G sum_b m_b phi(...)`,
//! `a_b  = -G sum_i m_i (x_b - x_i) K(|x_b - x_i|, eps_b) - G sum_c m_c (x_b - x_c) K(.., max eps)`,
//!
//! with `K, phi` the cubic-spline softening of [`crate::gravity::softening`] (Newtonian beyond
//! `2 eps`). Every gas-body pair enters both sums with the same factor, so a live body and the
//! gas exchange momentum exactly; a fixed body (`live: false`) stays where it is.
//!
//! With individual time steps ([`crate::blocks`]) the bodies are evaluated on every step of
//! the run (they take the run's step, see [`crate::systems::block_drift`]), from every gas
//! particle at its drifted position, but only the active gas particles' rows are written.
//!
//! The gas's pull on a body and the energy are exact sums ([`crate::sum`]) over the gas, so
//! they have the same bits at any count of threads or ranks. On several ranks every rank
//! holds every body and evaluates them alike, from its own particles' sums joined over the
//! ranks, so every body moves with one process's bits.
//!
//! Reads: `Position, Mass, BlockStep` of the gas, `PointMass, Position, Mass` of the bodies,
//! `GravitationalConstant`, `BlockClock`, `Halo` and `Ranks` (several ranks).
//! Writes (adds): `Acceleration` (gas and bodies), `GravityAcceleration`, `Potential`,
//! `PotentialEnergy` (`external`).

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::gravity::softening::softened;
use crate::halo::Share;
use crate::pairs::par_map;
use crate::resources::{GravitationalConstant, PotentialEnergy, Timings};
use crate::sum::ExactSum;
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "point_masses";

/// Run condition: the world holds a point mass.
pub fn present(bodies: Query<(), With<PointMass>>) -> bool {
    !bodies.is_empty()
}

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

#[allow(clippy::type_complexity)]
pub fn point_masses<V: Vector>(
    mut gas: Query<GasRow<V>, Gas>,
    mut bodies: Query<Body<V>>,
    g: Res<GravitationalConstant>,
    clock: Res<BlockClock>,
    share: Share,
    mut energy: ResMut<PotentialEnergy>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let g = g.0;
    let list: Vec<(V, f64, f64, bool)> = bodies
        .iter()
        .map(|(b, x, m, _)| (x.0, m.0, b.softening, b.live))
        .collect();
    let table = one_table(gas.contiguous_iter_mut());
    let (x, m): (&[V], &[f64]) = match &table {
        Some(((x, m, _), _)) => (values(x), values(m)),
        None => (&[], &[]),
    };
    let active = table
        .as_ref()
        .and_then(|((_, _, s), _)| clock.active_rows(s));
    // Per gas slot: its acceleration and potential from the bodies, and each live body's
    // pull from it.
    let field: Vec<(V, f64)> = par_map(x.len(), |i| {
        let mut a = V::ZERO;
        let mut phi = 0.0;
        for &(xb, mb, eps, _) in &list {
            let dx = x[i] - xb;
            let (k, f) = softened(dx.norm2().sqrt(), eps);
            a -= dx * (g * mb * k);
            phi += g * mb * f;
        }
        (a, phi)
    });
    let [mut external] = share.own_sums(x.len(), |i, s: &mut [ExactSum; 1]| {
        s[0] += m[i] * field[i].1;
    });
    let mut pulls = vec![V::ZERO; list.len()];
    for (b, &(xb, _, eps, live)) in list.iter().enumerate() {
        if !live {
            continue;
        }
        let pull = share.own_sums(x.len(), |i, s: &mut [ExactSum; 3]| {
            let dx = xb - x[i];
            let (k, _) = softened(dx.norm2().sqrt(), eps);
            let p = dx * (-g * m[i] * k);
            for (a, s) in s.iter_mut().enumerate().take(V::D) {
                *s += p.get(a);
            }
        });
        pulls[b] = V::from_fn(|a| pull[a].value());
        for (c, &(xc, mc, eps_c, _)) in list.iter().enumerate() {
            if c == b {
                continue;
            }
            let dx = xb - xc;
            let (k, _) = softened(dx.norm2().sqrt(), eps.max(eps_c));
            pulls[b] -= dx * (g * mc * k);
        }
    }
    for (b, &(xb, mb, eps, _)) in list.iter().enumerate() {
        for &(xc, mc, eps_c, _) in &list[b + 1..] {
            let (_, f) = softened((xb - xc).norm2().sqrt(), eps.max(eps_c));
            external += g * mb * mc * f;
        }
    }
    energy.external += external.value();
    for ((_, _, _, mut a), pull) in bodies.iter_mut().zip(pulls) {
        a.0 += pull;
    }
    if let Some((_, (acc, grav, pot))) = table {
        let (acc, grav, pot) = (value_slice(acc), value_slice(grav), value_slice(pot));
        for (i, &(ga, phi)) in field.iter().enumerate() {
            if active.as_ref().is_some_and(|a| !a[i]) || !share.owns(i) {
                continue;
            }
            acc[i] += ga;
            grav[i] += ga;
            pot[i] += phi;
        }
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::spawn_point_mass;
    use crate::domain::Domain;
    use crate::systems::tree_rebuild::tree_rebuild;
    use crate::testing::{at_rest, world_with};
    use glam::{DVec2, DVec3};

    #[test]
    fn pulls_are_newtonian_beyond_the_softening_and_exchange_momentum() {
        let points = [DVec2::new(1.0, 0.0), DVec2::new(0.0, -2.0)];
        let init = at_rest(0, &points, |k| 0.5 + k as f64);
        let mut world = world_with(&init, Domain::open());
        world.insert_resource(GravitationalConstant(2.0));
        world.insert_resource(PotentialEnergy::default());
        let body = PointMass {
            id: 0,
            softening: 0.1,
            live: true,
            accretion_radius: None,
            spin: DVec3::ZERO,
        };
        spawn_point_mass(&mut world, body, DVec2::ZERO, DVec2::ZERO, 3.0);
        let mut schedule = Schedule::default();
        schedule.add_systems((tree_rebuild::<DVec2>, point_masses::<DVec2>).chain());
        schedule.run(&mut world);

        let mut momentum = DVec2::ZERO;
        let mut e_pot = 0.0;
        let mut q = world.query::<(
            &Position<DVec2>,
            &Mass,
            &GravityAcceleration<DVec2>,
            &Potential,
        )>();
        for (x, m, g, phi) in q.iter(&world) {
            let r = x.0.length();
            let expect = -x.0 * (2.0 * 3.0 / (r * r * r));
            assert!((g.0 - expect).length() < 1e-14 * expect.length());
            assert!((phi.0 + 2.0 * 3.0 / r).abs() < 1e-14);
            momentum += g.0 * m.0;
            e_pot += m.0 * phi.0;
        }
        let mut b = world.query::<(&PointMass, &Acceleration<DVec2>)>();
        let (_, a) = b.single(&world).unwrap();
        momentum += a.0 * 3.0;
        assert!(momentum.length() < 1e-14, "{momentum:?}");
        assert!((world.resource::<PotentialEnergy>().external - e_pot).abs() < 1e-14);
    }
}
