//! Tree rebuild: put the particle table's rows in Morton order and build the spatial [`Tree`]
//! over them.
//!
//! The rows are sorted by the Morton keys of their positions, starting from the current order
//! (the last layout, so the stable sort is nearly linear; ties keep their order, so the layout
//! is deterministic). When the order changed, every registered column moves with its particle
//! ([`ParticleColumns::reorder`]); then the tree is built over the sorted positions and each
//! node's largest `h` (the `h` of the last evaluation, the density iteration's start) is set.
//!
//! Reads: `Position`, `SmoothingLength`, `ParticleColumns`. Writes: the row order of every
//! particle column, `Tree` (nodes, `hmax`).

use crate::components::{Position, SmoothingLength, values};
use crate::dim::Vector;
use crate::resources::Timings;
use crate::table::{Gas, ParticleColumns, one_table};
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "tree_rebuild";

pub fn tree_rebuild<V: Vector>(world: &mut World) {
    let start = Instant::now();
    let (order, keys) = {
        let mut q = world.query_filtered::<&Position<V>, Gas>();
        let x = one_table(q.contiguous_iter(world)).unwrap_or(&[]);
        Tree::sort_order(values(x), None)
    };
    if order.iter().enumerate().any(|(i, &k)| k as usize != i) {
        world.resource_scope(|world, columns: Mut<ParticleColumns>| columns.reorder(world, &order));
    }
    world.resource_scope(|world, mut tree: Mut<Tree<V>>| {
        let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength), Gas>();
        let (x, h) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[]));
        tree.build(values(x), &keys);
        tree.update_hmax(values(h));
    });
    world.resource_mut::<Timings>().record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::ParticleId;
    use crate::dim::DVec1;
    use crate::systems::testing::{lattice_1d, world_with};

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
}
