//! Tree rebuild: gather the particles into [`Particles`] in Morton order and build the
//! spatial [`Tree`] over them.
//!
//! Reads: `ParticleId, Position, Velocity, Mass, InternalEnergy, SmoothingLength` (the `h`
//! of the previous evaluation is the starting guess of the density iteration), `Settings`.
//! Writes: `Particles` (all gathered arrays, `slot_of_row`, and `div_v` carried over to the new
//! layout), `Tree` (nodes, `hmax`).

use crate::components::{InternalEnergy, Mass, ParticleId, Position, SmoothingLength, Velocity};
use crate::dim::Vector;
use crate::particles::Particles;
use crate::resources::{Settings, Timings};
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "tree_rebuild";

type Gathered<'a, V> = (
    Entity,
    &'a ParticleId,
    &'a Position<V>,
    &'a Velocity<V>,
    &'a Mass,
    &'a InternalEnergy,
    &'a SmoothingLength,
);

pub fn tree_rebuild<V: Vector>(
    query: Query<Gathered<V>>,
    settings: Res<Settings>,
    mut particles: ResMut<Particles<V>>,
    mut tree: ResMut<Tree<V>>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let rows: Vec<_> = query.iter().collect();
    let raw_x: Vec<V> = rows.iter().map(|r| r.2.0).collect();
    let p = &mut *particles;
    // The last layout, as rows in slot order, is where the sort starts.
    let previous = (p.slot_of_row.len() == rows.len()).then(|| {
        let mut row_of_slot = vec![0u32; rows.len()];
        for (row, &slot) in p.slot_of_row.iter().enumerate() {
            row_of_slot[slot as usize] = row as u32;
        }
        row_of_slot
    });
    let (order, keys) = Tree::sort_order(&raw_x, previous.as_deref());
    // The last velocity divergence follows its particle into the new layout: the density
    // iteration starts from it.
    let div_v: Vec<f64> = if previous.is_some() && p.div_v.len() == rows.len() {
        order
            .iter()
            .map(|&row| p.div_v[p.slot_of_row[row as usize] as usize])
            .collect()
    } else {
        vec![0.0; rows.len()]
    };

    p.slot_of_row.resize(rows.len(), 0);
    p.entity.clear();
    p.id.clear();
    p.x.clear();
    p.v.clear();
    p.m.clear();
    p.u.clear();
    p.h.clear();
    for (slot, &row) in order.iter().enumerate() {
        let (entity, id, x, v, m, u, h) = rows[row as usize];
        p.slot_of_row[row as usize] = slot as u32;
        p.entity.push(entity);
        p.id.push(id.0);
        p.x.push(x.0);
        p.v.push(v.0);
        p.m.push(m.0);
        p.u.push(u.0);
        p.h.push(h.0);
    }
    p.resize_derived();
    p.div_v = div_v;

    tree.leaf_size = settings.leaf_size;
    tree.build(&p.x, &keys);
    tree.update_hmax(&p.h);
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::systems::testing::{lattice_1d, world_with};

    #[test]
    fn gathers_every_particle_in_tree_order() {
        let mut init = lattice_1d(100, 0.01, 1.0, 1.0);
        init.reverse();
        let mut world = world_with(&init, crate::domain::Domain::open());
        let mut schedule = Schedule::default();
        schedule.add_systems(tree_rebuild::<DVec1>);
        schedule.run(&mut world);
        let p = world.resource::<Particles<DVec1>>();
        assert_eq!(p.len(), 100);
        // A 1D Morton order is the order along x.
        assert!(p.x.windows(2).all(|w| w[0].0 < w[1].0));
        let mut ids = p.id.clone();
        ids.sort();
        assert_eq!(ids, (0..100).collect::<Vec<u64>>());
        let tree = world.resource::<Tree<DVec1>>();
        assert_eq!((tree.nodes[0].start, tree.nodes[0].end), (0, 100));
        assert!((tree.nodes[0].hmax - 1.2 * 0.01).abs() < 1e-15);
    }
}
