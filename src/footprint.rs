//! What a run holds in memory, by structure, from the code's own accounting: the particle
//! table's columns and bevy's bookkeeping of them, the neighbour lists, the tree, the buffers
//! systems keep between calls, the snapshot rows kept between outputs. Beside them, the
//! heap the allocator counts ([`crate::heap`]: live now, its peak and the system that reached
//! it) and the resident memory's peak (`VmHWM`), so the structures' sum can be checked
//! against what the process really took.
//!
//! Every structure is counted at its capacity (what is allocated, not what is used).

use crate::dim::Vector;
use crate::halo::Halo;
use crate::io::snapshot::Row;
use crate::resources::{NeighbourList, StepLimit, Timings};
use crate::table::{Gas, ParticleColumns};
use crate::tree::Tree;
use bevy_ecs::entity::{Entity, EntityLocation};
use bevy_ecs::prelude::World;
use serde::Serialize;
use std::mem::size_of;

/// Bytes a vector has allocated.
pub fn vec_bytes<T>(v: &Vec<T>) -> u64 {
    (v.capacity() * size_of::<T>()) as u64
}

/// Bytes bevy keeps per table row and component: the added and the changed tick.
pub const TICK_BYTES: u64 = 8;

/// Bytes bevy keeps per entity beyond its columns: the table's `Entity` (8), the
/// archetype's `Entity` and table row (12), and the entity's record (its generation, its
/// location and the tick of its spawn).
pub const ENTITY_BYTES: u64 = 8 + 12 + 4 + size_of::<Option<EntityLocation>>() as u64 + 4;

/// One structure and the bytes it holds.
#[derive(Clone, Debug, Serialize)]
pub struct Part {
    pub name: String,
    pub bytes: u64,
}

/// What the run holds, and what the process took.
#[derive(Clone, Debug, Serialize)]
pub struct Memory {
    /// The gas table's rows (own particles and ghosts), and the rows it has room for.
    pub rows: usize,
    pub capacity: usize,
    pub structures: Vec<Part>,
    /// The heap the allocator counts: live at the end, and at its peak (0 when not counted).
    pub heap_bytes: u64,
    pub heap_peak_bytes: u64,
    /// The system (or the span: `setup`, `outputs`, `checkpoints`) during whose call the heap
    /// peaked.
    pub heap_peak_in: String,
    /// The heap's peak in each span outside the systems.
    pub heap_peak_by_span: Vec<Part>,
    /// Peak resident memory (`VmHWM`, 0 where `/proc` has none).
    pub rss_peak_bytes: u64,
}

impl Memory {
    /// The structures of `world`, and `kept_rows` snapshot rows the driver holds.
    pub fn of<V: Vector>(world: &mut World, kept_rows: usize) -> Memory {
        let gas_rows = world.query_filtered::<(), Gas>().iter(world).len();
        let (capacity, mut structures) = table_parts(world);
        let list = world.resource::<NeighbourList>();
        structures.push(part("neighbour lists", list_bytes(list)));
        let tree = world.resource::<Tree<V>>();
        structures.push(part(
            "tree",
            vec_bytes(&tree.nodes) + vec_bytes(&tree.hmax_of),
        ));
        let limits = vec_bytes(&world.resource::<StepLimit>().rows);
        structures.push(part("step limits", limits));
        if let Some(halo) = world.get_resource::<Halo>() {
            let lists: u64 = halo.send.iter().chain(&halo.recv).map(vec_bytes).sum();
            structures.push(part("halo", vec_bytes(&halo.owned) + lists));
        }
        let timings = world.resource::<Timings>();
        for s in timings.systems.iter().filter(|s| s.held > 0) {
            structures.push(part(&format!("kept by {}", s.name), s.held));
        }
        let kept = (kept_rows * size_of::<Row<V>>()) as u64;
        structures.push(part("snapshot rows kept", kept));
        let peak = timings
            .systems
            .iter()
            .map(|s| (s.heap_peak, s.name))
            .chain(timings.heap_marks.iter().map(|&(name, m)| (m, name)))
            .max();
        let heap = crate::heap::counters();
        Memory {
            rows: gas_rows,
            capacity,
            structures,
            heap_bytes: heap.live() as u64,
            heap_peak_bytes: heap.peak() as u64,
            heap_peak_in: peak.map_or(String::new(), |(_, name)| name.to_string()),
            heap_peak_by_span: timings
                .heap_marks
                .iter()
                .map(|&(name, m)| part(name, m))
                .collect(),
            rss_peak_bytes: rss_peak(),
        }
    }

    /// The structures' sum.
    pub fn accounted(&self) -> u64 {
        self.structures.iter().map(|p| p.bytes).sum()
    }

    /// The lines of the end-of-run summary: bytes per row by structure, against the heap and
    /// the resident memory.
    pub fn text(&self) -> String {
        let n = self.rows.max(1) as f64;
        let per = |b: u64| b as f64 / n;
        let mut parts: Vec<String> = self
            .structures
            .iter()
            .filter(|p| p.bytes > 0)
            .map(|p| format!("{} {:.0}", p.name, per(p.bytes)))
            .collect();
        parts.insert(0, format!("accounted {:.0}", per(self.accounted())));
        let mut s = format!("  memory, bytes per particle: {}", parts.join(", "));
        if self.heap_peak_bytes > 0 {
            s += &format!(
                "; heap {:.0} at the end, {:.0} at its peak (in {})",
                per(self.heap_bytes),
                per(self.heap_peak_bytes),
                self.heap_peak_in
            );
        }
        if self.rss_peak_bytes > 0 {
            s += &format!("; peak resident {:.0}", per(self.rss_peak_bytes));
        }
        s
    }
}

/// Bytes the neighbour lists hold, at capacity.
fn list_bytes(list: &NeighbourList) -> u64 {
    vec_bytes(&list.offsets)
        + vec_bytes(&list.entries)
        + vec_bytes(&list.reach_h)
        + list.rows.as_ref().map_or(0, vec_bytes)
        + vec_bytes(&list.listed_rows)
        + vec_bytes(&list.reached)
        + vec_bytes(&list.seen)
}

fn part(name: &str, bytes: u64) -> Part {
    Part {
        name: name.to_string(),
        bytes,
    }
}

/// The gas table's capacity, and its columns, their ticks and the entities' records at it.
fn table_parts(world: &mut World) -> (usize, Vec<Part>) {
    let first = world
        .query_filtered::<Entity, Gas>()
        .iter(world)
        .next()
        .map(|e| world.entity(e).location());
    let Some(at) = first else {
        return (0, Vec::new());
    };
    let table = world
        .storages()
        .tables
        .get(at.table_id)
        .expect("the entity's table");
    let (capacity, columns) = (
        table.entity_capacity() as u64,
        table.component_count() as u64,
    );
    let row = world.resource::<ParticleColumns>().row_bytes() as u64;
    let parts = vec![
        part("columns", row * capacity),
        part("change ticks", TICK_BYTES * columns * capacity),
        part("entity records", ENTITY_BYTES * capacity),
    ];
    (capacity as usize, parts)
}

/// This process's peak resident memory in bytes, from `/proc/self/status` (0 without it).
pub fn rss_peak() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
            line.split_whitespace().nth(1)?.parse::<u64>().ok()
        })
        .map_or(0, |kb| kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::testing::{lattice_2d, world_with};
    use glam::DVec2;

    fn bytes(m: &Memory, name: &str) -> u64 {
        m.structures.iter().find(|p| p.name == name).unwrap().bytes
    }

    #[test]
    fn the_table_is_counted_at_its_capacity_with_rk2_state_under_rk2_only() {
        let init = lattice_2d(10, 0.1, 1.0, 1.0, |_| DVec2::ZERO);
        let mut w = world_with(&init, Domain::open());
        let m = Memory::of::<DVec2>(&mut w, 0);
        let cap = m.capacity as u64;
        // spawn_batch sizes the table to the batch.
        assert_eq!((m.rows, cap), (100, 100));
        // 2D, RK2: 23 core columns of 248 bytes, and the saved state (x0, v0, u0) of 40.
        assert_eq!(bytes(&m, "columns"), cap * (248 + 40));
        assert_eq!(bytes(&m, "change ticks"), cap * 24 * 8);
        assert_eq!(bytes(&m, "entity records"), cap * ENTITY_BYTES);
        let mut w = World::new();
        let leapfrog = crate::integrator::Integrator::default();
        assert!(!leapfrog.is_rk2());
        crate::components::spawn_particles(&mut w, &init, 1.0, &leapfrog);
        let columns = ParticleColumns::core::<DVec2>(&mut w, &leapfrog);
        assert!(columns.check(&mut w).is_empty());
        w.insert_resource(columns);
        w.insert_resource(NeighbourList::default());
        w.insert_resource(Tree::<DVec2>::default());
        w.insert_resource(StepLimit::default());
        w.insert_resource(Timings::default());
        let m = Memory::of::<DVec2>(&mut w, 0);
        assert_eq!(bytes(&m, "columns"), 100 * 248);
        assert_eq!(bytes(&m, "change ticks"), 100 * 23 * 8);
    }

    #[test]
    fn lists_tree_and_kept_rows_are_counted_at_capacity_and_summed() {
        let init = lattice_2d(4, 0.1, 1.0, 1.0, |_| DVec2::ZERO);
        let mut w = world_with(&init, Domain::open());
        {
            let mut list = w.resource_mut::<NeighbourList>();
            list.offsets = Vec::with_capacity(17);
            list.entries = Vec::with_capacity(100);
            list.reach_h = vec![0.0; 16];
        }
        w.resource_mut::<Timings>().hold("hydro_forces", 640);
        let m = Memory::of::<DVec2>(&mut w, 16);
        assert_eq!(bytes(&m, "neighbour lists"), 17 * 4 + 100 * 4 + 16 * 8);
        assert_eq!(bytes(&m, "kept by hydro_forces"), 640);
        assert_eq!(bytes(&m, "snapshot rows kept"), 16 * 80);
        assert_eq!(
            m.accounted(),
            m.structures.iter().map(|p| p.bytes).sum::<u64>()
        );
        let text = m.text();
        assert!(text.contains("kept by hydro_forces 40"), "{text}");
        assert!(text.contains("snapshot rows kept 80"), "{text}");
    }
}
