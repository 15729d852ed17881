//! Tree rebuild: put the particle table's rows in Morton order and build the spatial [`Tree`]
//! over them.
//!
//! The rows are sorted by the Morton keys of their positions, ties by id
//! ([`Tree::global_order`]), starting from the current order (the last layout, so the stable
//! sort is nearly linear). With several ranks the keys are taken over the bounds of all
//! ranks' particles (`Halo::bounds`), so a rank's rows, its own and its ghosts, come in the
//! order one process gives them. When the order changed, every registered column moves with its particle
//! ([`ParticleColumns::reorder`]); then the tree is built over the sorted positions and each
//! node's largest `h` (the `h` of the last evaluation, the density iteration's start) is set.
//!
//! Within a cycle of individual time steps ([`crate::blocks`]), where an evaluation solves a
//! few per cent of the particles and the rest only drift, the tree is refit instead
//! ([`Tree::refit`]: the same nodes, their boxes and `hmax` taken afresh) while the same
//! particles are there and none has moved [`REFIT_REACH`] of its `h` since the last build:
//! the walks stay exact and the boxes stay nearly as tight. Every cycle starts with a build, so
//! a run resumed from a checkpoint (taken at a cycle's end) lays its rows out the same way.
//!
//! Reads: `Position`, `SmoothingLength`, `ParticleId`, `ParticleColumns`, `BlockClock` (`on`,
//! `synchronised`), `Halo` (`bounds`). Writes: the row order of every particle column, `Tree`
//! (nodes, `hmax`), `Halo` (its rows follow the reorder), `Layout` (several ranks with block
//! steps: each particle's key and place at the last fresh build).

use crate::blocks::BlockClock;
use crate::components::{Layout, ParticleId, Position, SmoothingLength, values};
use crate::dim::Vector;
use crate::footprint::vec_bytes;
use crate::halo::Halo;
use crate::ranks::Ranks;
use crate::resources::Timings;
use crate::table::{Gas, ParticleColumns, one_table};
use crate::tree::{Tree, bounds as bounds_of};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "tree_rebuild";

/// A particle that has moved this fraction of its `h` since the last build brings the next.
pub const REFIT_REACH: f64 = 0.5;

/// The particles at the last build, in tree order: their ids and positions.
pub struct Anchor<V: Vector> {
    ids: Vec<u64>,
    x: Vec<V>,
}

impl<V: Vector> Default for Anchor<V> {
    fn default() -> Self {
        Anchor {
            ids: Vec::new(),
            x: Vec::new(),
        }
    }
}

pub fn tree_rebuild<V: Vector>(world: &mut World, mut anchor: Local<Anchor<V>>) {
    let start = Instant::now();
    let clock = world.get_resource::<BlockClock>().copied();
    let block = clock.is_some_and(|c| c.on);
    let within_cycle = clock.is_some_and(|c| c.on && !c.synchronised);
    if block && world.contains_resource::<Halo>() {
        let kept = world.resource::<Halo>().kept_layout;
        shared_build::<V>(world, kept);
        world.resource_mut::<Timings>().record(NAME, start);
        return;
    }
    if within_cycle && refit(world, &anchor) {
        world.resource_mut::<Timings>().record(NAME, start);
        return;
    }
    let bounds = world.get_resource::<Halo>().map(|h| h.bounds);
    let (order, keys) = {
        let mut q = world.query_filtered::<(&Position<V>, &ParticleId), Gas>();
        let (x, ids) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
        let x = values(x);
        let ids = values(ids);
        let bounds = bounds.map_or_else(
            || bounds_of(x),
            |(lo, hi)| (V::from_fn(|a| lo[a]), V::from_fn(|a| hi[a])),
        );
        Tree::global_order(x, ids, bounds)
    };
    if order.iter().enumerate().any(|(i, &k)| k as usize != i) {
        world.resource_scope(|world, columns: Mut<ParticleColumns>| columns.reorder(world, &order));
        if let Some(mut halo) = world.get_resource_mut::<Halo>() {
            halo.permute(&order);
        }
    }
    world.resource_scope(|world, mut tree: Mut<Tree<V>>| {
        let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength), Gas>();
        let (x, h) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
        tree.build(values(x), &keys);
        tree.update_hmax(values(h));
    });
    if block {
        let mut q = world.query_filtered::<(&ParticleId, &Position<V>), Gas>();
        let (ids, x) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
        anchor.ids = ids.iter().map(|id| id.0).collect();
        anchor.x = values(x).to_vec();
        let held = vec_bytes(&anchor.ids) + vec_bytes(&anchor.x);
        world.resource_mut::<Timings>().hold(NAME, held);
    }
    world.resource_mut::<Timings>().record(NAME, start);
}

/// Whether a particle at `x` with smoothing length `h`, at `built` at the last build, is
/// still near enough for the tree of that build.
fn stayed<V: Vector>(x: V, built: V, h: f64) -> bool {
    let reach = REFIT_REACH * h;
    (x - built).norm2() < reach * reach
}

/// Refit the tree when the particles are those of the last build, none farther than
/// [`REFIT_REACH`] `h` from where it was; whether it was.
fn refit<V: Vector>(world: &mut World, anchor: &Anchor<V>) -> bool {
    world.resource_scope(|world, mut tree: Mut<Tree<V>>| {
        let mut q = world.query_filtered::<(&ParticleId, &Position<V>, &SmoothingLength), Gas>();
        let (ids, x, h) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[], &[]));
        let (x, h) = (values(x), values(h));
        let same = ids.len() == anchor.ids.len()
            && ids.iter().zip(&anchor.ids).all(|(a, &b)| a.0 == b)
            && (0..x.len()).all(|i| stayed(x[i], anchor.x[i], h[i]));
        if same {
            tree.refit(x);
            tree.update_hmax(h);
        }
        same
    })
}

/// Several ranks with block steps: give every gas particle its [`Layout`], a column that
/// moves with it.
pub fn add_layout<V: Vector>(world: &mut World) {
    let gas: Vec<Entity> = world.query_filtered::<Entity, Gas>().iter(world).collect();
    for e in gas {
        world.entity_mut(e).insert(Layout::<V>::default());
    }
    world.resource_scope(|world, mut columns: Mut<ParticleColumns>| {
        columns.register::<Layout<V>>(world);
    });
}

/// Several ranks with block steps: whether one process would refit, every rank's particles
/// being the `count` of the last build, none farther than [`REFIT_REACH`] `h` from its
/// [`Layout`]; and the particles of every rank (a collective operation).
pub fn layout_holds<V: Vector>(world: &mut World, count: u64) -> (bool, u64) {
    let halo = world.resource::<Halo>().clone();
    let ranks = world.resource::<Ranks>().clone();
    let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength, &Layout<V>), Gas>();
    let (x, h, built) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[], &[]));
    let (x, h) = (values(x), values(h));
    let own: Vec<usize> = (0..x.len()).filter(|&i| halo.owns(i)).collect();
    let stay = own.iter().all(|&i| stayed(x[i], built[i].x, h[i]));
    let all = ranks.gather_one((u8::from(stay), own.len() as u64));
    let total = all.iter().map(|r| r.1).sum::<u64>();
    (all.iter().all(|r| r.0 == 1) && total == count, total)
}

/// Several ranks with block steps: sort the rows, own and ghosts, in one process's order and
/// build the tree over them. Where one process would refit (`kept`), that is the order of
/// its last build, by the [`Layout`] keys; otherwise the fresh keys' order, which becomes
/// every row's layout. The tree over the rank's rows lists what one process's refit tree
/// lists, as a list's members do not depend on the tree.
fn shared_build<V: Vector>(world: &mut World, kept: bool) {
    let (lo, hi) = world.resource::<Halo>().bounds;
    let (order, keys) = {
        let mut q = world.query_filtered::<(&Position<V>, &ParticleId, &Layout<V>), Gas>();
        let (x, ids, built) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[], &[]));
        let (x, ids) = (values(x), values(ids));
        if kept {
            let mut pairs: Vec<(u64, u64, u32)> = (0..x.len())
                .map(|i| (built[i].key, ids[i], i as u32))
                .collect();
            pairs.sort_by_key(|p| (p.0, p.1));
            pairs.into_iter().map(|(k, _, i)| (i, k)).unzip()
        } else {
            let bounds = (V::from_fn(|a| lo[a]), V::from_fn(|a| hi[a]));
            Tree::global_order(x, ids, bounds)
        }
    };
    if order.iter().enumerate().any(|(i, &k)| k as usize != i) {
        world.resource_scope(|world, columns: Mut<ParticleColumns>| columns.reorder(world, &order));
        world.resource_mut::<Halo>().permute(&order);
    }
    world.resource_scope(|world, mut tree: Mut<Tree<V>>| {
        let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength, &mut Layout<V>), Gas>();
        let Some((x, h, mut built)) = one_table(q.contiguous_iter_mut(world)) else {
            tree.build(&[], &[]);
            return;
        };
        let (x, h) = (values(x), values(h));
        if !kept {
            for (i, b) in built.iter_mut().enumerate() {
                *b = Layout {
                    key: keys[i],
                    x: x[i],
                };
            }
        }
        tree.build(x, &keys);
        tree.update_hmax(h);
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::ParticleId;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn sorts_every_particle_into_tree_order() {
        let mut init = lattice_1d(100, 0.01, 1.0, 1.0);
        init.reverse();
        let mut world = world_with(&init, crate::domain::Domain::open());
        let mut schedule = Schedule::default();
        schedule.add_systems(tree_rebuild::<DVec1>);
        schedule.run(&mut world);
        let rows: Vec<(u64, f64)> = world
            .query::<(&ParticleId, &Position<DVec1>)>()
            .iter(&world)
            .map(|(id, x)| (id.0, x.0.0))
            .collect();
        // A 1D Morton order is the order along x, and the ids moved with their positions.
        assert!(rows.windows(2).all(|w| w[0].1 < w[1].1));
        for &(id, x) in &rows {
            assert_eq!(x, (id as f64 + 0.5) * 0.01);
        }
        let tree = world.resource::<Tree<DVec1>>();
        assert_eq!((tree.nodes[0].start, tree.nodes[0].end), (0, 100));
        assert!((tree.nodes[0].hmax - 1.2 * 0.01).abs() < 1e-15);
    }

    /// The ids in row order, and whether every node's box is the tight box of its particles.
    fn rows_and_boxes(world: &mut World) -> (Vec<u64>, bool) {
        let rows: Vec<(u64, f64)> = world
            .query::<(&ParticleId, &Position<DVec1>)>()
            .iter(world)
            .map(|(id, x)| (id.0, x.0.0))
            .collect();
        let x: Vec<DVec1> = rows.iter().map(|r| DVec1(r.1)).collect();
        let tree = world.resource::<Tree<DVec1>>();
        let tight = tree.nodes.iter().all(|n| {
            let (lo, hi) = crate::tree::bounds(&x[n.start as usize..n.end as usize]);
            (n.lo, n.hi) == (lo, hi)
        });
        (rows.iter().map(|r| r.0).collect(), tight)
    }

    fn shift(world: &mut World, id: u64, dx: f64) {
        for (i, mut x) in world
            .query::<(&ParticleId, &mut Position<DVec1>)>()
            .iter_mut(world)
        {
            if i.0 == id {
                x.0.0 += dx;
            }
        }
    }

    #[test]
    fn within_a_cycle_the_tree_is_refit_until_a_particle_moves_half_its_h() {
        let init = lattice_1d(100, 0.01, 1.0, 1.0);
        let mut world = world_with(&init, crate::domain::Domain::open());
        *world.resource_mut::<BlockClock>() = BlockClock::new(true);
        let mut schedule = Schedule::default();
        schedule.add_systems(tree_rebuild::<DVec1>);
        schedule.run(&mut world);
        let sorted: Vec<u64> = (0..100).collect();
        assert_eq!(rows_and_boxes(&mut world), (sorted.clone(), true));
        // Mid-cycle, particles 10 and 11 (h = 0.012) swap places by less than h / 2 each: the
        // rows stay where they are and the boxes follow them.
        world.resource_mut::<BlockClock>().synchronised = false;
        shift(&mut world, 10, 0.0055);
        shift(&mut world, 11, -0.0055);
        schedule.run(&mut world);
        assert_eq!(rows_and_boxes(&mut world), (sorted.clone(), true));
        // Farther than h / 2 from where the build found it: a build, in the new order.
        shift(&mut world, 10, 0.002);
        schedule.run(&mut world);
        let mut swapped = sorted.clone();
        swapped.swap(10, 11);
        assert_eq!(rows_and_boxes(&mut world), (swapped, true));
        // A cycle's start always builds.
        shift(&mut world, 10, -0.0075);
        world.resource_mut::<BlockClock>().synchronised = true;
        schedule.run(&mut world);
        assert_eq!(rows_and_boxes(&mut world), (sorted, true));
    }

    #[test]
    fn on_ranks_within_a_cycle_the_rows_keep_the_order_of_the_last_build() {
        use crate::kernel::CubicSpline;
        use crate::systems::exchange_domains::exchange_domains;
        let init = lattice_1d(300, 0.01, 1.0, 1.0);
        // Each rank's own ids in row order, concatenated in rank order, after each move.
        let orders: Vec<Vec<Vec<u64>>> = crate::testing::on_ranks(3, |r, ranks| {
            let mine: Vec<_> = init.iter().copied().skip(r).step_by(3).collect();
            let mut world = world_with(&mine, crate::domain::Domain::open());
            world.insert_resource(ranks);
            world.insert_resource(Halo::default());
            add_layout::<DVec1>(&mut world);
            *world.resource_mut::<BlockClock>() = BlockClock::new(true);
            let mut schedule = Schedule::default();
            schedule.add_systems(
                (
                    exchange_domains::<DVec1, CubicSpline>,
                    tree_rebuild::<DVec1>,
                )
                    .chain(),
            );
            let own = |world: &mut World, schedule: &mut Schedule| {
                schedule.run(world);
                let halo = world.resource::<Halo>().clone();
                let (ids, tight) = rows_and_boxes(world);
                assert!(tight);
                ids.into_iter()
                    .enumerate()
                    .filter(|(i, _)| halo.owns(*i))
                    .map(|(_, id)| id)
                    .collect::<Vec<u64>>()
            };
            let built = own(&mut world, &mut schedule);
            // Mid-cycle, 99 and 100 swap places across the first ranks' border by less than
            // h / 2 each: one process refits and keeps its rows, so the ranks keep theirs.
            world.resource_mut::<BlockClock>().synchronised = false;
            shift(&mut world, 99, 0.0055);
            shift(&mut world, 100, -0.0055);
            let kept = own(&mut world, &mut schedule);
            shift(&mut world, 99, 0.002);
            let rebuilt = own(&mut world, &mut schedule);
            vec![built, kept, rebuilt]
        });
        let joined = |k: usize| -> Vec<u64> { orders.iter().flat_map(|o| o[k].clone()).collect() };
        let sorted: Vec<u64> = (0..300).collect();
        let mut swapped = sorted.clone();
        swapped.swap(99, 100);
        assert_eq!(joined(0), sorted);
        assert_eq!(joined(1), sorted);
        assert_eq!(orders[0][1].last(), Some(&99));
        assert_eq!(joined(2), swapped);
        assert_eq!(orders[0][2].last(), Some(&100));
    }
}
