//! Sinks: accretion onto point masses, and new sinks where the gas collapses.
//!
//! Accretion (every body with an accretion radius `r_acc`): a gas particle `i` closer than
//! `r_acc` to body `b` and bound to it, `|v_i - v_b|^2 / 2 + G m_b phi_s(r / eps_b) / eps_b < 0`,
//! is removed and its mass and momentum join the body, which moves to the pair's centre of
//! mass; their angular momentum about it joins the body's spin: mass, momentum, angular
//! momentum and the centre of mass are conserved.
//!
//! Formation (with a [`Formation`] rule): when the densest gas particle is denser than `density` and
//! outside every existing body's accretion radius, it and all gas within `radius` become one
//! live sink (softening and accretion radius `radius`) at their centre of mass, with their
//! momentum.
//!
//! Gas is merged in id order, so the result does not depend on the table's row order. Runs
//! once per step, after the corrector (RK2) or the drift (leapfrog, whose velocities are then
//! the predicted ones): a merged body's `OpeningRates` become the members' mass-weighted mean
//! acceleration, so the closing kick `(a_n+1 - a_n) dt/2` corrects the momentum they brought.
//! Reads: `ParticleId, Position, Velocity, Mass, Density, InternalEnergy, OpeningRates` of the
//! gas, `GravitationalConstant`, `Formation`. Writes: the bodies' `PointMass, Position,
//! Velocity, Mass, OpeningRates`, `SinkLog`, `EnergyLedger` (`accreted`: the gas taken's
//! `m u + mu |v - v_b|^2 / 2 + m phi_b`, `mu` the reduced mass; a new sink's gas counts with its
//! internal and kinetic energy about the sink's centre of mass); despawns accreted gas and
//! spawns sinks (commands).

use crate::components::{
    Density, InternalEnergy, Mass, OpeningRates, ParticleId, PointMass, Position, Velocity,
    point_mass_bundle,
};
use crate::dim::Vector;
use crate::gravity::softening::potential_factor;
use crate::resources::{EnergyLedger, GravitationalConstant, SimTime, Timings};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use std::time::Instant;

pub const NAME: &str = "sinks";

/// What the sinks did so far.
#[derive(Resource, Clone, Debug, Default, PartialEq)]
pub struct SinkLog {
    pub formed: Vec<(f64, u64)>,
    pub accreted_particles: u64,
    pub accreted_mass: f64,
}

/// The rule of sink formation, the scenario's `collapse.sinks` (validated by
/// [`crate::plugins::sinks`]): gas denser than `density` becomes a sink (a live point mass) with
/// the gas within `radius`; the sink accretes bound gas within `radius` from then on.
#[derive(Resource, serde::Serialize, serde::Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Formation {
    pub density: f64,
    pub radius: f64,
}

/// What the sinks record: their log, and the energy the gas they take carries away.
#[derive(SystemParam)]
pub struct Books<'w> {
    log: ResMut<'w, SinkLog>,
    ledger: ResMut<'w, EnergyLedger>,
    timings: ResMut<'w, Timings>,
}

impl Books<'_> {
    fn take(&mut self, mass: f64, energy: f64) {
        self.ledger.accreted += energy;
        self.log.accreted_mass += mass;
        self.log.accreted_particles += 1;
    }
}

type GasRow<'a, V> = (
    Entity,
    &'a ParticleId,
    &'a Position<V>,
    &'a Velocity<V>,
    &'a Mass,
    &'a Density,
    &'a InternalEnergy,
    &'a OpeningRates<V>,
);

type BodyRow<'a, V> = (
    &'a mut PointMass,
    &'a mut Position<V>,
    &'a mut Velocity<V>,
    &'a mut Mass,
    &'a mut OpeningRates<V>,
);

/// Bodies `(m, x, v)` merging into one: their total mass and momentum, and the angular
/// momentum about their centre of mass; and the pull `sum m a_n` their leapfrog step opened
/// with, so the merged body's closing kick corrects the momentum it carries.
#[derive(Default)]
struct Merge<V: Vector> {
    joined: Vec<(f64, V, V)>,
    pull: V,
}

impl<V: Vector> Merge<V> {
    fn add(&mut self, m: f64, x: V, v: V, opening: &OpeningRates<V>) {
        self.joined.push((m, x, v));
        self.pull += opening.a * m;
    }

    /// The merged body's opening rates: the mass-weighted mean acceleration (no `u`).
    fn opening(&self, mass: f64) -> OpeningRates<V> {
        OpeningRates {
            a: self.pull * (1.0 / mass),
            du: 0.0,
        }
    }

    /// `(mass, centre of mass, velocity, spin)`.
    fn finish(&self) -> (f64, V, V, glam::DVec3) {
        let mass: f64 = self.joined.iter().map(|j| j.0).sum();
        let (mx, mv) = self
            .joined
            .iter()
            .fold((V::ZERO, V::ZERO), |(a, b), &(m, x, v)| {
                (a + x * m, b + v * m)
            });
        let (x, v) = (mx * (1.0 / mass), mv * (1.0 / mass));
        let spin = self
            .joined
            .iter()
            .fold(glam::DVec3::ZERO, |s, &(m, xj, vj)| {
                s + V::cross3(xj - x, vj - v) * m
            });
        (mass, x, v, spin)
    }
}

#[allow(clippy::type_complexity)]
pub fn sinks<V: Vector>(
    mut commands: Commands,
    gas: Query<GasRow<V>, Without<PointMass>>,
    mut bodies: Query<BodyRow<V>>,
    (g, formation, time): (
        Res<GravitationalConstant>,
        Option<Res<Formation>>,
        Res<SimTime>,
    ),
    mut books: Books,
) {
    let start = Instant::now();
    let g = g.0;
    let mut taken = std::collections::HashSet::new();
    for (mut body, mut x, mut v, mut m, mut open) in bodies.iter_mut() {
        let Some(r_acc) = body.accretion_radius else {
            continue;
        };
        let mut merge = Merge::default();
        merge.add(m.0, x.0, v.0, &open);
        for (e, _, xi, vi, mi, _, ui, oi) in within(&gas, x.0, r_acc) {
            let r = (xi.0 - x.0).norm2().sqrt();
            if r >= r_acc || taken.contains(&e) {
                continue;
            }
            let phi = g * m.0 * potential_factor(r / body.softening) / body.softening;
            if 0.5 * (vi.0 - v.0).norm2() + phi < 0.0 {
                taken.insert(e);
                merge.add(mi.0, xi.0, vi.0, oi);
                let reduced = mi.0 * m.0 / (mi.0 + m.0);
                books.take(
                    mi.0,
                    mi.0 * ui.0 + 0.5 * reduced * (vi.0 - v.0).norm2() + mi.0 * phi,
                );
            }
        }
        let spin;
        (m.0, x.0, v.0, spin) = merge.finish();
        *open = merge.opening(m.0);
        body.spin += spin;
    }
    if let Some(rule) = formation.as_deref() {
        let densest = gas
            .iter()
            .filter(|row| !taken.contains(&row.0))
            .max_by(|a, b| a.5.0.total_cmp(&b.5.0).then(b.1.cmp(a.1)));
        if let Some((_, _, xc, _, _, rho, _, _)) = densest
            && rho.0 > rule.density
            && !bodies.iter().any(|(b, xb, _, _, _)| {
                b.accretion_radius
                    .is_some_and(|r| (xb.0 - xc.0).norm2() < r * r)
            })
        {
            let mut merge = Merge::default();
            for (e, _, xi, vi, mi, _, ui, oi) in within(&gas, xc.0, rule.radius) {
                if taken.insert(e) {
                    merge.add(mi.0, xi.0, vi.0, oi);
                    books.take(mi.0, mi.0 * ui.0);
                }
            }
            let id = bodies.iter().map(|b| b.0.id + 1).max().unwrap_or(0);
            let (mass, x, v, spin) = merge.finish();
            books.ledger.accreted += merge
                .joined
                .iter()
                .map(|&(m, _, vi)| 0.5 * m * (vi - v).norm2())
                .sum::<f64>();
            commands
                .spawn(point_mass_bundle(
                    PointMass {
                        id,
                        softening: rule.radius,
                        live: true,
                        accretion_radius: Some(rule.radius),
                        spin,
                    },
                    x,
                    v,
                    mass,
                ))
                .insert(merge.opening(mass));
            books.log.formed.push((time.t, id));
        }
    }
    for e in taken {
        commands.entity(e).despawn();
    }
    books.timings.record(NAME, start);
}

/// The gas within `radius` of `centre`, in id order, so that what is taken does not depend on
/// the table's row order.
fn within<'a, V: Vector>(
    gas: &'a Query<GasRow<V>, Without<PointMass>>,
    centre: V,
    radius: f64,
) -> Vec<GasRow<'a, V>> {
    let mut near: Vec<_> = gas
        .iter()
        .filter(|row| (row.2.0 - centre).norm2() < radius * radius)
        .collect();
    near.sort_by_key(|row| row.1.0);
    near
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{ParticleInit, spawn_particles, spawn_point_mass};
    use glam::{DVec2, DVec3};

    fn world(gas: &[(DVec2, DVec2, f64)], rule: Option<Formation>) -> World {
        let mut world = World::new();
        let init: Vec<ParticleInit<DVec2>> = gas
            .iter()
            .enumerate()
            .map(|(k, &(x, v, _))| ParticleInit {
                id: k as u64,
                x,
                v,
                m: 0.1,
                u: 2.0,
                h: 0.05,
            })
            .collect();
        spawn_particles(&mut world, &init, 1.0);
        let mut q = world.query::<(&ParticleId, &mut Density)>();
        for (id, mut rho) in q.iter_mut(&mut world) {
            rho.0 = gas[id.0 as usize].2;
        }
        world.insert_resource(GravitationalConstant(1.0));
        world.insert_resource(EnergyLedger::default());
        if let Some(rule) = rule {
            world.insert_resource(rule);
        }
        world.insert_resource(SimTime::default());
        world.insert_resource(SinkLog::default());
        world.insert_resource(Timings::default());
        world
    }

    /// Gas particle `k` opened its step with `a = (k, -1 - k)` and `du = 3`.
    fn set_openings(world: &mut World) {
        let mut q = world.query::<(&ParticleId, &mut OpeningRates<DVec2>)>();
        for (id, mut open) in q.iter_mut(world) {
            let k = id.0 as f64;
            *open = OpeningRates {
                a: DVec2::new(k, -1.0 - k),
                du: 3.0,
            };
        }
    }

    fn run(world: &mut World) {
        let mut schedule = Schedule::default();
        schedule.add_systems(sinks::<DVec2>);
        schedule.run(world);
    }

    fn totals(world: &mut World) -> (f64, DVec2, f64) {
        let mut q = world.query::<(
            &Mass,
            &Position<DVec2>,
            &Velocity<DVec2>,
            Option<&PointMass>,
        )>();
        q.iter(world)
            .fold((0.0, DVec2::ZERO, 0.0), |(m, p, l), (mi, x, v, b)| {
                let spin = b.map_or(0.0, |b| b.spin.z);
                (
                    m + mi.0,
                    p + v.0 * mi.0,
                    l + mi.0 * x.0.perp_dot(v.0) + spin,
                )
            })
    }

    #[test]
    fn bound_gas_inside_the_radius_is_accreted_conserving_mass_momentum_and_spin() {
        let gas = [
            (DVec2::new(0.05, 0.0), DVec2::new(0.0, 0.5), 1.0),
            (DVec2::new(0.0, -0.08), DVec2::new(0.3, 0.0), 1.0),
            // Inside, but fast enough to escape.
            (DVec2::new(-0.05, 0.0), DVec2::new(0.0, 30.0), 1.0),
            (DVec2::new(0.5, 0.0), DVec2::ZERO, 1.0),
        ];
        let mut w = world(&gas, None);
        let body = PointMass {
            id: 0,
            softening: 0.02,
            live: true,
            accretion_radius: Some(0.1),
            spin: DVec3::ZERO,
        };
        let b = spawn_point_mass(&mut w, body, DVec2::ZERO, DVec2::new(0.1, 0.0), 1.0);
        w.get_mut::<OpeningRates<DVec2>>(b).unwrap().a = DVec2::new(2.0, 0.0);
        set_openings(&mut w);
        let before = totals(&mut w);
        run(&mut w);
        // The body's opening pull: (1 (2, 0) + 0.1 (0, -1) + 0.1 (1, -2)) / 1.2.
        let open = *w.get::<OpeningRates<DVec2>>(b).unwrap();
        assert!(
            (open.a - DVec2::new(2.1, -0.3) / 1.2).length() < 1e-14,
            "{:?}",
            open.a
        );
        assert_eq!(open.du, 0.0);
        let after = totals(&mut w);
        let log = w.resource::<SinkLog>().clone();
        let accreted = w.resource::<EnergyLedger>().accreted;
        assert_eq!(log.accreted_particles, 2);
        assert!((log.accreted_mass - 0.2).abs() < 1e-15);
        assert!((before.0 - after.0).abs() < 1e-14);
        assert!((before.1 - after.1).length() < 1e-14);
        assert!((before.2 - after.2).abs() < 1e-14);
        // m u + mu |v - v_b|^2 / 2 + m phi_b of the two, about the body before accretion.
        let expect: f64 = gas[..2]
            .iter()
            .map(|&(x, v, _)| {
                let reduced = 0.1 * 1.0 / 1.1;
                0.1 * 2.0 + 0.5 * reduced * (v - DVec2::new(0.1, 0.0)).length_squared()
                    - 0.1 / x.length()
            })
            .sum();
        assert!((accreted - expect).abs() < 1e-14, "{accreted}");
        let mut q = w.query::<&ParticleId>();
        let mut left: Vec<u64> = q.iter(&w).map(|id| id.0).collect();
        left.sort();
        assert_eq!(left, vec![2, 3]);
    }

    #[test]
    fn the_densest_gas_above_the_threshold_becomes_a_sink() {
        let gas = [
            (DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), 50.0),
            (DVec2::new(0.03, 0.0), DVec2::new(0.0, 1.0), 40.0),
            (DVec2::new(0.3, 0.0), DVec2::ZERO, 45.0),
        ];
        let rule = Formation {
            density: 30.0,
            radius: 0.05,
        };
        let mut w = world(&gas, Some(rule));
        set_openings(&mut w);
        let before = totals(&mut w);
        run(&mut w);
        let mut q = w.query::<(&PointMass, &OpeningRates<DVec2>)>();
        let (_, open) = q.single(&w).unwrap();
        assert!(
            (open.a - DVec2::new(0.5, -1.5)).length() < 1e-14,
            "{:?}",
            open.a
        );
        let after = totals(&mut w);
        let mut q = w.query::<(&PointMass, &Mass, &Position<DVec2>)>();
        let (b, m, x) = q.single(&w).unwrap();
        assert_eq!(
            (b.live, b.accretion_radius, b.softening),
            (true, Some(0.05), 0.05)
        );
        assert!((m.0 - 0.2).abs() < 1e-15);
        assert!((x.0 - DVec2::new(0.015, 0.0)).length() < 1e-15);
        assert!((before.0 - after.0).abs() < 1e-14 && (before.1 - after.1).length() < 1e-14);
        assert!((before.2 - after.2).abs() < 1e-14);
        assert_eq!(w.query::<&ParticleId>().iter(&w).count(), 1);
        assert_eq!(w.resource::<SinkLog>().formed, vec![(0.0, 0)]);
    }
}
