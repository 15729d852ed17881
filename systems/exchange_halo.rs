//! Halo exchange (several ranks only): every ghost row takes its owner's values of every
//! registered column, so what the next systems read of a neighbour is what one process
//! reads. It runs after the density (the force loop reads the neighbours' `rho`, `h`,
//! `Omega`, ...) and after the viscosity switch (the Cullen-Dehnen switch reads its
//! neighbours'; the others are the same on a ghost as on its owner), and with block steps
//! before the step's bins (a starter's limiter and wakes read its neighbours' forces and
//! kicked state, [`crate::systems::block_timestep`]). With block steps only the active
//! particles' rows travel: the others have not changed since the domain exchange gave their
//! ghosts the drifted state.
//!
//! After the density it also takes the density's second neighbour search, when a particle on
//! any rank outgrew its list ([`NeighbourList::outgrown`]): one process searches again for
//! every particle then, so every rank does, with the ghosts' new `h`.
//!
//! Reads: every registered column of the rows `Halo::send` names, `BlockStep` and
//! `BlockClock` (which rows are active), `Ranks`, `NeighbourList`
//! (`outgrown`), `Position`, `SmoothingLength`, `Domain`, `Hydro`. Writes: every column of the
//! ghost rows, `NeighbourList` and `Tree` (`hmax`) when searching again, `Health` (agreed).

use crate::blocks::{BlockClock, BlockStep};
use crate::components::{Position, SmoothingLength, values};
use crate::dim::Vector;
use crate::domain::Domain;
use crate::halo::{Halo, agree_health, exchange};
use crate::hydro::settings::Hydro;
use crate::kernel::Kernel;
use crate::ranks::Ranks;
use crate::resources::{NeighbourList, Timings};
use crate::systems::neighbours;
use crate::table::{Gas, ParticleColumns, one_table};
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "exchange_halo";

pub fn exchange_halo<V: Vector, K: Kernel>(world: &mut World) {
    let start = Instant::now();
    if !agree_health(world) {
        return;
    }
    let ranks = world.resource::<Ranks>().clone();
    let columns = world.resource::<ParticleColumns>().clone();
    let halo = world.resource::<Halo>().clone();
    let changed = changed_rows(world);
    exchange(
        world,
        &ranks,
        &halo,
        changed.as_deref(),
        |world, rows| columns.pack(world, rows),
        |world, rows, bytes| columns.unpack(world, rows, bytes),
    );
    let outgrown = std::mem::take(&mut world.resource_mut::<NeighbourList>().outgrown);
    if ranks.any(outgrown) {
        search_again::<V, K>(world);
    }
    world.resource_mut::<Timings>().record(NAME, start);
}

/// The rows whose columns may have changed since the ghosts took them, `None` for every row.
/// With block steps, the active ones and the others whose density was solved (`limiter: 0`,
/// the lists' rows): the domain exchange gives every ghost its owner's drifted state, and
/// after it only those are solved and kicked (the equation of state, which runs over every
/// row, gives a ghost what it gives its owner). The sender chooses, and names the rows it
/// sends.
fn changed_rows(world: &mut World) -> Option<Vec<bool>> {
    let clock = *world.get_resource::<BlockClock>()?;
    let mut q = world.query_filtered::<&BlockStep, Gas>();
    let steps = one_table(q.contiguous_iter(world))?;
    let active = clock.active_rows(steps)?;
    let listed = world.resource::<NeighbourList>().rows.as_ref();
    Some(match listed.filter(|l| l.len() == active.len()) {
        Some(listed) => active.iter().zip(listed).map(|(a, l)| a | l).collect(),
        None => active,
    })
}

fn search_again<V: Vector, K: Kernel>(world: &mut World) {
    let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength), Gas>();
    let (x, h) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
    let (x, h) = (values(x).to_vec(), values(h).to_vec());
    let domain = world.resource::<Domain<V>>().clone();
    let margin = world.resource::<Hydro>().neighbour_margin;
    world.resource_scope(|world, mut tree: Mut<Tree<V>>| {
        let mut list = world.resource_mut::<NeighbourList>();
        neighbours::search_again::<V, K>((&x, &h), &mut tree, &domain, margin, &mut list);
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Acceleration, Density, EnergyRate, ParticleId, ParticleInit};
    use crate::domain::AxisBoundary;
    use crate::kernel::CubicSpline;
    use crate::systems::exchange_domains::exchange_domains;
    use crate::systems::{density, eos, hydro_forces, tree_rebuild, viscosity_switch};
    use crate::testing::{on_ranks, world_with};
    use glam::DVec2;

    /// A jittered 20 x 20 lattice, periodic in x, moving in a shear.
    fn particles() -> Vec<ParticleInit<DVec2>> {
        let mut s = 7u64;
        let mut next = move || crate::testing::lcg(&mut s);
        let dx = 0.05;
        let mut out = Vec::new();
        for a in 0..20 {
            for b in 0..20 {
                let x = DVec2::new(
                    (a as f64 + 0.5 + 0.3 * (next() - 0.5)) * dx,
                    (b as f64 + 0.5 + 0.3 * (next() - 0.5)) * dx,
                );
                out.push(ParticleInit {
                    id: out.len() as u64,
                    x,
                    v: DVec2::new((6.0 * x.y).sin(), 0.2 * next()),
                    m: dx * dx * (1.0 + x.x),
                    u: 1.0 + next(),
                    h: 1.2 * dx,
                });
            }
        }
        out
    }

    fn domain() -> Domain<DVec2> {
        Domain::new([
            AxisBoundary::Periodic { min: 0.0, max: 1.0 },
            AxisBoundary::Open,
            AxisBoundary::Open,
        ])
    }

    /// Each particle's id, density and forces after one evaluation, sorted by id.
    fn evaluate(world: &mut World, shared: bool) -> Vec<(u64, u64, [u64; 2], u64)> {
        let mut s = Schedule::default();
        if shared {
            s.add_systems(
                (
                    exchange_domains::<DVec2, CubicSpline>,
                    tree_rebuild::tree_rebuild::<DVec2>,
                    neighbours::neighbours::<DVec2, CubicSpline>,
                    density::density::<DVec2, CubicSpline>,
                    exchange_halo::<DVec2, CubicSpline>,
                    eos::eos,
                    viscosity_switch::viscosity_switch,
                    exchange_halo::<DVec2, CubicSpline>,
                    hydro_forces::hydro_forces::<DVec2, CubicSpline>,
                )
                    .chain(),
            );
        } else {
            s.add_systems(
                (
                    tree_rebuild::tree_rebuild::<DVec2>,
                    neighbours::neighbours::<DVec2, CubicSpline>,
                    density::density::<DVec2, CubicSpline>,
                    eos::eos,
                    viscosity_switch::viscosity_switch,
                    hydro_forces::hydro_forces::<DVec2, CubicSpline>,
                )
                    .chain(),
            );
        }
        s.run(world);
        let halo = world.get_resource::<Halo>().cloned().unwrap_or_default();
        let mut out: Vec<_> = world
            .query::<(&ParticleId, &Density, &Acceleration<DVec2>, &EnergyRate)>()
            .iter(world)
            .enumerate()
            .filter(|(i, _)| halo.owns(*i))
            .map(|(_, (id, rho, a, du))| {
                (
                    id.0,
                    rho.0.to_bits(),
                    [a.0.x.to_bits(), a.0.y.to_bits()],
                    du.0.to_bits(),
                )
            })
            .collect();
        out.sort();
        out
    }

    #[test]
    fn on_three_ranks_every_particle_sums_to_the_bits_of_one_process() {
        let init = particles();
        let alone = evaluate(&mut world_with(&init, domain()), false);
        let shared: Vec<_> = on_ranks(3, |r, ranks| {
            let mine: Vec<_> = init[r * 400 / 3..(r + 1) * 400 / 3].to_vec();
            let mut world = world_with(&mine, domain());
            world.insert_resource(ranks);
            world.insert_resource(Halo::default());
            evaluate(&mut world, true)
        })
        .concat();
        let mut shared = shared;
        shared.sort();
        assert_eq!(shared.len(), 400);
        assert!(alone == shared, "a particle's sums differ on three ranks");
    }

    /// On two ranks: each rank marks its own particles' density with its rank and id, and
    /// every other row with -1; the ghosts' `(id, rho)` after one halo exchange, with the
    /// particles of even id active when `clock` runs block steps.
    fn ghosts_after_exchange(clock: Option<BlockClock>) -> Vec<Vec<(u64, f64)>> {
        let init = particles();
        on_ranks(2, |r, ranks| {
            let mine: Vec<_> = init[r * 200..(r + 1) * 200].to_vec();
            let mut world = world_with(&mine, domain());
            world.insert_resource(ranks);
            world.insert_resource(Halo::default());
            let mut s = Schedule::default();
            s.add_systems(
                (
                    exchange_domains::<DVec2, CubicSpline>,
                    tree_rebuild::tree_rebuild::<DVec2>,
                )
                    .chain(),
            );
            s.run(&mut world);
            if let Some(clock) = clock {
                world.insert_resource(clock);
            }
            let halo = world.resource::<Halo>().clone();
            for (i, (id, mut rho, mut step)) in world
                .query::<(&ParticleId, &mut Density, &mut BlockStep)>()
                .iter_mut(&mut world)
                .enumerate()
            {
                rho.0 = if halo.owns(i) {
                    1000.0 * r as f64 + id.0 as f64
                } else {
                    -1.0
                };
                step.end = if id.0 % 2 == 0 { 8 } else { 16 };
            }
            let mut s = Schedule::default();
            s.add_systems(exchange_halo::<DVec2, CubicSpline>);
            s.run(&mut world);
            world
                .query::<(&ParticleId, &Density)>()
                .iter(&world)
                .enumerate()
                .filter(|(i, _)| !halo.owns(*i))
                .map(|(_, (id, rho))| (id.0, rho.0))
                .collect()
        })
    }

    #[test]
    fn a_ghost_takes_every_column_of_its_owner() {
        for (r, ghosts) in ghosts_after_exchange(None).iter().enumerate() {
            assert!(!ghosts.is_empty());
            let other = 1 - r;
            for &(id, rho) in ghosts {
                assert_eq!(
                    rho,
                    1000.0 * other as f64 + id as f64,
                    "ghost {id} on rank {r}"
                );
            }
        }
    }

    #[test]
    fn with_block_steps_only_the_active_particles_ghosts_are_sent() {
        let clock = BlockClock {
            tick: 8,
            synchronised: false,
            ..BlockClock::new(true)
        };
        for (r, ghosts) in ghosts_after_exchange(Some(clock)).iter().enumerate() {
            let other = 1 - r;
            assert!(ghosts.iter().any(|g| g.0 % 2 == 1));
            for &(id, rho) in ghosts {
                let want = if id % 2 == 0 {
                    1000.0 * other as f64 + id as f64
                } else {
                    -1.0
                };
                assert_eq!(rho, want, "ghost {id} on rank {r}");
            }
        }
    }
}
