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
//! Gas is merged in id order, so the result does not depend on the table's row order. On
//! several ranks every body is on every rank: each rank offers its own gas near a body (or the
//! densest), every rank takes the same from the gathered offers in id order and moves its
//! bodies alike, and each particle taken is removed by its own rank; a particle near a domain
//! boundary is taken once, by the first body that binds it, as alone. Runs
//! once per step, after the corrector (RK2) or the drift (leapfrog, whose velocities are then
//! the predicted ones): a merged body's `OpeningRates` become the members' mass-weighted mean
//! acceleration, so the closing kick `(a_n+1 - a_n) dt/2` corrects the momentum they brought.
//! Reads: `ParticleId, Position, Velocity, Mass, Density, InternalEnergy, OpeningRates` of the
//! gas, `GravitationalConstant`, `Formation`, `Ranks` and `Halo` (several ranks). Writes: the
//! bodies' `PointMass, Position, Velocity, Mass, OpeningRates`, `SinkLog`, `EnergyLedger`
//! (`accreted`: the gas taken's `m u + mu |v - v_b|^2 / 2 + m phi_b`, `mu` the reduced mass; a
//! new sink's gas counts with its internal and kinetic energy about the sink's centre of
//! mass); despawns accreted gas and spawns sinks (commands); on several ranks, when gas is
//! taken, despawns the ghosts and clears `Halo` until the next domain exchange.

use crate::components::{
    Density, InternalEnergy, Mass, OpeningRates, ParticleId, PointMass, Position, Velocity,
    point_mass_bundle,
};
use crate::dim::Vector;
use crate::gravity::softening::potential_factor;
use crate::halo::Halo;
use crate::ranks::Ranks;
use crate::resources::{EnergyLedger, GravitationalConstant, SimTime, Timings};
use crate::table::Gas;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use std::collections::HashSet;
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

/// What a sink reads of a gas particle that it may take: the same values on every rank.
#[derive(Clone, Copy)]
struct Candidate<V: Vector> {
    id: u64,
    x: V,
    v: V,
    m: f64,
    rho: f64,
    u: f64,
    a: V,
}

/// The gas the sinks may take, and the ranks they share it with.
#[derive(SystemParam)]
pub struct Pool<'w, 's, V: Vector> {
    gas: Query<'w, 's, GasRow<'static, V>, Gas>,
    ranks: Res<'w, Ranks>,
    halo: Option<ResMut<'w, Halo>>,
}

impl<V: Vector> Pool<'_, '_, V> {
    /// Whether row `i` is this rank's own particle.
    fn owns(&self, i: usize) -> bool {
        self.halo.as_ref().is_none_or(|h| h.owns(i))
    }

    /// Every rank's own gas within `radius` of `centre` not yet `taken`, in id order (a
    /// collective operation on several ranks), so that what is taken depends on neither the
    /// rows' order nor the ranks'.
    fn within(&self, centre: V, radius: f64, taken: &HashSet<u64>) -> Vec<Candidate<V>> {
        let mine: Vec<Candidate<V>> = self
            .gas
            .iter()
            .enumerate()
            .filter(|(i, row)| {
                self.owns(*i)
                    && (row.2.0 - centre).norm2() < radius * radius
                    && !taken.contains(&row.1.0)
            })
            .map(|(_, row)| candidate(row))
            .collect();
        let mut near = self.ranks.gather_all(&mine);
        near.sort_by_key(|c| c.id);
        near
    }

    /// The densest gas particle not yet `taken` over every rank, the lowest id of equals.
    fn densest(&self, taken: &HashSet<u64>) -> Option<Candidate<V>> {
        let denser =
            |a: &Candidate<V>, b: &Candidate<V>| a.rho.total_cmp(&b.rho).then(b.id.cmp(&a.id));
        let mine: Vec<Candidate<V>> = self
            .gas
            .iter()
            .enumerate()
            .filter(|(i, row)| self.owns(*i) && !taken.contains(&row.1.0))
            .map(|(_, row)| candidate(row))
            .max_by(denser)
            .into_iter()
            .collect();
        self.ranks.gather_all(&mine).into_iter().max_by(denser)
    }

    /// Remove the `taken` gas, each particle by its own rank. On several ranks the ghosts go
    /// too (their rows would no longer be the halo's): every rank's particles are its own
    /// until the next domain exchange imports them again.
    fn remove(&mut self, taken: &HashSet<u64>, commands: &mut Commands) {
        if taken.is_empty() {
            return;
        }
        for (i, row) in self.gas.iter().enumerate() {
            if !self.owns(i) || taken.contains(&row.1.0) {
                commands.entity(row.0).despawn();
            }
        }
        if let Some(halo) = self.halo.as_mut() {
            **halo = Halo::default();
        }
    }
}

fn candidate<V: Vector>((_, id, x, v, m, rho, u, a): GasRow<V>) -> Candidate<V> {
    Candidate {
        id: id.0,
        x: x.0,
        v: v.0,
        m: m.0,
        rho: rho.0,
        u: u.0,
        a: a.a,
    }
}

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
    fn add(&mut self, m: f64, x: V, v: V, a: V) {
        self.joined.push((m, x, v));
        self.pull += a * m;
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

pub fn sinks<V: Vector>(
    mut commands: Commands,
    mut pool: Pool<V>,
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
    let mut taken = HashSet::new();
    for (mut body, mut x, mut v, mut m, mut open) in bodies.iter_mut() {
        let Some(r_acc) = body.accretion_radius else {
            continue;
        };
        let mut merge = Merge::default();
        merge.add(m.0, x.0, v.0, open.a);
        for c in pool.within(x.0, r_acc, &taken) {
            let r = (c.x - x.0).norm2().sqrt();
            let phi = g * m.0 * potential_factor(r / body.softening) / body.softening;
            if 0.5 * (c.v - v.0).norm2() + phi < 0.0 {
                taken.insert(c.id);
                merge.add(c.m, c.x, c.v, c.a);
                let reduced = c.m * m.0 / (c.m + m.0);
                books.take(
                    c.m,
                    c.m * c.u + 0.5 * reduced * (c.v - v.0).norm2() + c.m * phi,
                );
            }
        }
        let spin;
        (m.0, x.0, v.0, spin) = merge.finish();
        *open = merge.opening(m.0);
        body.spin += spin;
    }
    if let Some(rule) = formation.as_deref()
        && let Some(densest) = pool.densest(&taken)
        && densest.rho > rule.density
        && !bodies.iter().any(|(b, xb, _, _, _)| {
            b.accretion_radius
                .is_some_and(|r| (xb.0 - densest.x).norm2() < r * r)
        })
    {
        let mut merge = Merge::default();
        for c in pool.within(densest.x, rule.radius, &taken) {
            taken.insert(c.id);
            merge.add(c.m, c.x, c.v, c.a);
            books.take(c.m, c.m * c.u);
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
    pool.remove(&taken, &mut commands);
    books.timings.record(NAME, start);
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
        spawn_particles(
            &mut world,
            &init,
            1.0,
            &crate::integrator::Integrator::paper(),
        );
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
        world.init_resource::<Ranks>();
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

    /// A jittered 20 x 20 lattice in rotation about the origin, denser about (0.3, 0.2).
    fn cloud() -> Vec<ParticleInit<DVec2>> {
        let mut s = 11u64;
        let mut next = move || crate::testing::lcg(&mut s) - 0.5;
        let dx = 0.05;
        let mut out = Vec::new();
        for a in 0..20 {
            for b in 0..20 {
                let x = DVec2::new(
                    (a as f64 - 9.5 + 0.3 * next()) * dx,
                    (b as f64 - 9.5 + 0.3 * next()) * dx,
                );
                out.push(ParticleInit {
                    id: out.len() as u64,
                    x,
                    v: x.perp() * 0.5 + DVec2::new(next(), next()) * 0.1,
                    m: 0.01 * (1.0 + next()),
                    u: 1.0 + next(),
                    h: 1.2 * dx,
                });
            }
        }
        out
    }

    /// The sinks' step on `world` with a body at the origin: the ids of the gas left on this
    /// rank, every body's mass, position, velocity and spin, and the energy and mass taken, as
    /// bits.
    fn sunk(world: &mut World) -> (Vec<u64>, Vec<[u64; 6]>, [u64; 2]) {
        use crate::halo::Halo;
        let mut q = world.query::<(&Position<DVec2>, &mut Density)>();
        for (x, mut rho) in q.iter_mut(world) {
            rho.0 = 1.0 + 10.0 * (-(x.0 - DVec2::new(0.3, 0.2)).length_squared() / 0.005).exp();
        }
        set_openings(world);
        world.insert_resource(Formation {
            density: 5.0,
            radius: 0.08,
        });
        world.init_resource::<SinkLog>();
        let body = PointMass {
            id: 0,
            softening: 0.05,
            live: true,
            accretion_radius: Some(0.15),
            spin: DVec3::ZERO,
        };
        spawn_point_mass(world, body, DVec2::ZERO, DVec2::new(0.1, 0.0), 1.0);
        run(world);
        let halo = world.get_resource::<Halo>().cloned().unwrap_or_default();
        let mut q = world.query_filtered::<&ParticleId, Gas>();
        let left: Vec<u64> = q
            .iter(world)
            .enumerate()
            .filter(|(i, _)| halo.owns(*i))
            .map(|(_, id)| id.0)
            .collect();
        let mut q = world.query::<(&PointMass, &Mass, &Position<DVec2>, &Velocity<DVec2>)>();
        let mut bodies: Vec<(u64, [u64; 6])> = q
            .iter(world)
            .map(|(b, m, x, v)| {
                let bits = [m.0, x.0.x, x.0.y, v.0.x, v.0.y, b.spin.z].map(f64::to_bits);
                (b.id, bits)
            })
            .collect();
        bodies.sort();
        let taken = [
            world.resource::<EnergyLedger>().accreted.to_bits(),
            world.resource::<SinkLog>().accreted_mass.to_bits(),
        ];
        (left, bodies.into_iter().map(|b| b.1).collect(), taken)
    }

    #[test]
    fn on_three_ranks_the_sinks_take_the_same_gas_to_the_bit() {
        use crate::domain::Domain;
        use crate::halo::Halo;
        use crate::testing::{with_ghosts_on_three_ranks, world_with};
        let init = cloud();
        let (mut left, bodies, taken) = sunk(&mut world_with(&init, Domain::open()));
        assert!(bodies.len() == 2 && left.len() < 380, "{} left", left.len());
        let shared = with_ghosts_on_three_ranks(&init, Domain::open(), |world| {
            let out = sunk(world);
            let ghosts = world.resource::<Halo>().ghosts();
            (out, ghosts)
        });
        let mut all_left: Vec<u64> = Vec::new();
        for ((l, b, t), ghosts) in shared {
            assert!(b == bodies && t == taken, "the bodies or the books differ");
            assert_eq!(ghosts, 0, "the ghosts go with the gas taken");
            all_left.extend(l);
        }
        all_left.sort();
        left.sort();
        assert_eq!(all_left, left);
    }
}
