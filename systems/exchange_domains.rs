//! Domain exchange (several ranks only): every particle goes to the rank whose range of the
//! global order `(Morton key, id)` holds it, and every rank imports, as ghost rows, the other
//! ranks' particles its own may have as neighbours ([`crate::halo`]).
//!
//! * The keys are taken over the bounds of all ranks' particles, as one process takes them
//!   over its own, so the global order is one process's row order.
//! * The ranges split the order into equal counts, from [`SAMPLES`] keys of each rank.
//! * A particle moves with every registered column ([`ParticleColumns::pack`]), plug-ins'
//!   included, and keeps its id.
//! * Each rank tells the others the box and largest `h` of every run of [`GROUP`] of its
//!   particles in the global order. Rank `r` gets a ghost of particle `j` when `j` lies within
//!   `f s_K (1 + margin) max(h_j, h_max,g)` of the box of one of `r`'s groups `g` (periodic
//!   images included): the neighbour search's reach times the [`HaloReach`] factor `f`, which
//!   covers the `h` the density may grow to ([`crate::halo::NARROW`], or twice when an
//!   evaluation runs again). A mirror image is never nearer than its particle, so the walls
//!   need nothing more.
//!
//! Reads: `Position`, `SmoothingLength`, `ParticleId` and every registered column, `Halo`
//! (`owned`), `Domain`, `Hydro` (`neighbour_margin`), `Ranks`, `BlockClock` and `Layout`
//! (block steps: whether the layout holds, and its keys), `HaloReach` (`factor`). Writes: the gas table's rows
//! (leavers and old ghosts out, arrivals and new ghosts in), `Halo` (all of it), `Health`
//! (agreed between the ranks).

use crate::blocks::BlockClock;
use crate::components::{Layout, ParticleId, Position, SmoothingLength, values};
use crate::dim::Vector;
use crate::domain::Domain;
use crate::halo::{Halo, HaloReach, agree_health};
use crate::hydro::settings::Hydro;
use crate::kernel::Kernel;
use crate::ranks::{Bytes, Ranks};
use crate::resources::Timings;
use crate::systems::tree_rebuild::layout_holds;
use crate::table::{Gas, ParticleColumns, one_table};
use crate::tree::{Reach, Tree, morton_keys};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "exchange_domains";

/// Keys each rank contributes to the choice of the ranges.
pub const SAMPLES: usize = 256;

/// The positions, smoothing lengths and ids of the table, in row order.
fn table<V: Vector>(world: &mut World) -> (Vec<V>, Vec<f64>, Vec<u64>) {
    let mut q = world.query_filtered::<(&Position<V>, &SmoothingLength, &ParticleId), Gas>();
    let (x, h, id) = one_table(q.contiguous_iter(world)).unwrap_or((&[], &[], &[]));
    (
        values(x).to_vec(),
        values(h).to_vec(),
        id.iter().map(|i| i.0).collect(),
    )
}

fn entities(world: &mut World) -> Vec<Entity> {
    world.query_filtered::<Entity, Gas>().iter(world).collect()
}

/// A vector's components, zero beyond its dimension.
fn three<V: Vector>(v: V) -> [f64; 3] {
    std::array::from_fn(|a| if a < V::D { v.get(a) } else { 0.0 })
}

/// The bounds of every rank's points.
fn global_bounds<V: Vector>(ranks: &Ranks, x: &[V]) -> (V, V) {
    let (lo, hi) = crate::tree::bounds(x);
    let all = ranks.gather_one((three(lo), three(hi)));
    let lo = V::from_fn(|a| all.iter().fold(f64::INFINITY, |m, b| m.min(b.0[a])));
    let hi = V::from_fn(|a| all.iter().fold(f64::NEG_INFINITY, |m, b| m.max(b.1[a])));
    (lo, hi)
}

/// The first `(key, id)` of every rank but the first: equal shares of the global order, from
/// evenly spaced samples of each rank's sorted order, each standing for the particles up to
/// the next.
pub fn splitters(ranks: &Ranks, sorted: &[(u64, u64)]) -> Vec<(u64, u64)> {
    let n = sorted.len();
    let m = SAMPLES.min(n);
    let at = |s: usize| s * n / m.max(1);
    let mine: Vec<(u64, u64, u64)> = (0..m)
        .map(|s| {
            let (key, id) = sorted[at(s)];
            (key, id, (at(s + 1) - at(s)) as u64)
        })
        .collect();
    let mut all = ranks.gather_all(&mine);
    all.sort_unstable();
    let total: u64 = all.iter().map(|s| s.2).sum();
    let size = ranks.size() as u64;
    let mut out = Vec::with_capacity(ranks.size() - 1);
    let mut before = 0u64;
    let mut next = 1u64;
    for &(key, id, w) in &all {
        while next < size && before * size >= next * total {
            out.push((key, id));
            next += 1;
        }
        before += w;
    }
    while out.len() + 1 < ranks.size() {
        out.push((u64::MAX, u64::MAX));
    }
    out
}

/// Own particles per group, in the global order, that a rank tells the others of.
pub const GROUP: usize = 64;

/// A group of a rank's own particles: its box `(lo, hi)` (by axis) and its largest `h`.
type Group = ([f64; 3], [f64; 3], f64);

/// This rank's own particles in the global order, with a tree over them: whom another rank's
/// particles may have as neighbours.
struct Near<V: Vector> {
    /// The table rows, in the order.
    rows: Vec<u32>,
    x: Vec<V>,
    h: Vec<f64>,
    tree: Tree<V>,
}

impl<V: Vector> Near<V> {
    fn of(own: &[usize], (x, h, id): (&[V], &[f64], &[u64]), (lo, hi): (V, V)) -> Self {
        let own_x: Vec<V> = own.iter().map(|&i| x[i]).collect();
        let own_id: Vec<u64> = own.iter().map(|&i| id[i]).collect();
        let (order, keys) = Tree::global_order(&own_x, &own_id, (lo, hi));
        let rows: Vec<u32> = order.iter().map(|&k| own[k as usize] as u32).collect();
        let x: Vec<V> = rows.iter().map(|&r| x[r as usize]).collect();
        let h: Vec<f64> = rows.iter().map(|&r| h[r as usize]).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        tree.update_hmax(&h);
        Near { rows, x, h, tree }
    }

    /// Each run of [`GROUP`] particles' box and largest `h`.
    fn groups(&self) -> Vec<Group> {
        (0..self.x.len())
            .step_by(GROUP)
            .map(|s| {
                let e = (s + GROUP).min(self.x.len());
                let (lo, hi) = crate::tree::bounds(&self.x[s..e]);
                let hmax = self.h[s..e].iter().fold(0.0f64, |m, &h| m.max(h));
                (three(lo), three(hi), hmax)
            })
            .collect()
    }

    /// The rows of the particles within `scale max(h_j, h_max)` of some group's box, or of
    /// its periodic images: every particle a particle of those groups may list, after its
    /// `h` doubled. A mirror image is never nearer than its particle, so walls add nothing.
    fn within(&self, groups: &[Group], domain: &Domain<V>, scale: f64) -> Vec<u32> {
        let mut wanted = vec![false; self.x.len()];
        let mut points = Vec::new();
        let hmax = self.tree.nodes.first().map_or(0.0, |n| n.hmax);
        for (lo, hi, group_hmax) in groups {
            let lo = V::from_fn(|a| lo[a]);
            let hi = V::from_fn(|a| hi[a]);
            let centre = (lo + hi) * 0.5;
            let half = (hi - lo) * 0.5;
            let radius = scale * group_hmax;
            domain.query_points(
                centre,
                half.norm2().sqrt() + radius.max(scale * hmax),
                &mut points,
            );
            for &(q, _) in points.iter().filter(|p| p.1 == 0) {
                let at = Reach { radius, scale };
                self.tree
                    .walk_box((&self.x, &self.h), (q - half, q + half), at, |j| {
                        wanted[j] = true
                    });
            }
        }
        (0..self.x.len())
            .filter(|&j| wanted[j])
            .map(|j| self.rows[j])
            .collect()
    }
}

/// Rows into which `count` arrivals go: free ones first, then new rows cloned from a row.
fn take_rows(world: &mut World, free: &mut Vec<Entity>, count: usize) -> Vec<Entity> {
    let reused = count.min(free.len());
    let mut rows: Vec<Entity> = free.drain(..reused).collect();
    if rows.len() < count {
        let template = entities(world)
            .first()
            .copied()
            .expect("a rank keeps a row to clone");
        for _ in rows.len()..count {
            rows.push(world.entity_mut(template).clone_and_spawn());
        }
    }
    rows
}

fn row_of(world: &World, e: Entity) -> u32 {
    world
        .entities()
        .get(e)
        .ok()
        .flatten()
        .expect("a live row")
        .table_row
        .index_u32()
}

/// Write what `from` sent into new rows; the rows' entities, by sending rank.
fn receive(
    world: &mut World,
    columns: &ParticleColumns,
    from: Vec<Bytes>,
    free: &mut Vec<Entity>,
) -> Vec<Vec<Entity>> {
    let per_row = columns.row_bytes();
    from.into_iter()
        .map(|bytes| {
            let count = bytes.len() / per_row;
            let rows = take_rows(world, free, count);
            let at: Vec<u32> = rows.iter().map(|&e| row_of(world, e)).collect();
            columns.unpack(world, &at, &bytes);
            rows
        })
        .collect()
}

/// The global count at the last layout (block steps: [`layout_holds`]), and whether the last
/// exchange kept it, which an evaluation run again keeps.
#[derive(Default)]
pub struct Built(u64, bool);

pub fn exchange_domains<V: Vector, K: Kernel>(world: &mut World, mut built: Local<Built>) {
    let start = Instant::now();
    if !agree_health(world) {
        return;
    }
    let reach = world
        .get_resource::<HaloReach>()
        .copied()
        .unwrap_or_default();
    let kept = layout_kept::<V>(world, &mut built, reach);
    let ranks = world.resource::<Ranks>().clone();
    let (me, size) = (ranks.rank(), ranks.size());
    let columns = world.resource::<ParticleColumns>().clone();
    let (x, _, id) = table::<V>(world);
    let rows = entities(world);
    let owned: Vec<bool> = {
        let halo = world.resource::<Halo>();
        (0..x.len()).map(|i| halo.owns(i)).collect()
    };
    let mine: Vec<usize> = (0..x.len()).filter(|&i| owned[i]).collect();
    let mine_x: Vec<V> = mine.iter().map(|&i| x[i]).collect();
    let (lo, hi) = global_bounds(&ranks, &mine_x);
    let keys = if kept {
        layout_keys::<V>(world, &mine)
    } else {
        morton_keys(&mine_x, lo, hi)
    };
    let mut order: Vec<(u64, u64)> = mine.iter().zip(&keys).map(|(&i, &k)| (k, id[i])).collect();
    order.sort_unstable();
    let split = splitters(&ranks, &order);

    // Migration: the leavers' and the old ghosts' rows are free for the arrivals.
    let mut free: Vec<Entity> = (0..x.len())
        .filter(|&i| !owned[i])
        .map(|i| rows[i])
        .collect();
    let mut leaving: Vec<Vec<u32>> = vec![Vec::new(); size];
    for (&i, &k) in mine.iter().zip(&keys) {
        let to = split.partition_point(|s| *s <= (k, id[i]));
        if to != me {
            leaving[to].push(i as u32);
            free.push(rows[i]);
        }
    }
    let out: Vec<Bytes> = leaving.iter().map(|r| columns.pack(world, r)).collect();
    let arrived = ranks.0.all_to_all(out);
    receive(world, &columns, arrived, &mut free);

    // The halo: this rank's particles near another's go there as ghosts.
    let (x, h, id) = table::<V>(world);
    let rows = entities(world);
    let mut is_own = vec![true; x.len()];
    for &e in &free {
        is_own[row_of(world, e) as usize] = false;
    }
    let own: Vec<usize> = (0..x.len()).filter(|&i| is_own[i]).collect();
    let margin = world.resource::<Hydro>().neighbour_margin;
    let scale = reach.factor * K::support(V::D) * (1.0 + margin);
    let domain = world.resource::<Domain<V>>().clone();
    let near = Near::of(&own, (&x, &h, &id), (lo, hi));
    let groups = ranks.gather(&near.groups());
    let send: Vec<Vec<u32>> = (0..size)
        .map(|r| {
            if r == me {
                return Vec::new();
            }
            near.within(&groups[r], &domain, scale)
        })
        .collect();
    let send_rows: Vec<Vec<Entity>> = send
        .iter()
        .map(|r| r.iter().map(|&i| rows[i as usize]).collect())
        .collect();
    let out: Vec<Bytes> = send.iter().map(|r| columns.pack(world, r)).collect();
    let ghosts = receive(world, &columns, ranks.0.all_to_all(out), &mut free);
    for e in free {
        world.despawn(e);
    }

    let n = entities(world).len();
    let halo = Halo {
        bounds: (three(lo), three(hi)),
        kept_layout: kept,
        ..rows_of(world, n, &ghosts, &send_rows)
    };
    *world.resource_mut::<Halo>() = halo;
    world.resource_mut::<Timings>().record(NAME, start);
}

/// The halo's rows after the exchange, of `n` gas rows: the ghosts' rows by sending rank, the
/// rows sent to each rank, and which rows are owned.
fn rows_of(world: &World, n: usize, ghosts: &[Vec<Entity>], sent: &[Vec<Entity>]) -> Halo {
    let rows = |lists: &[Vec<Entity>]| -> Vec<Vec<u32>> {
        lists
            .iter()
            .map(|l| l.iter().map(|&e| row_of(world, e)).collect())
            .collect()
    };
    let recv = rows(ghosts);
    let mut owned = vec![true; n];
    for &r in recv.iter().flatten() {
        owned[r as usize] = false;
    }
    Halo {
        owned,
        send: rows(sent),
        recv,
        ..Halo::default()
    }
}

/// With block steps within a cycle, whether one process would keep its layout (refit its
/// tree) this step; the global count is remembered for the next. An evaluation run again
/// keeps the first run's answer.
fn layout_kept<V: Vector>(world: &mut World, built: &mut Built, reach: HaloReach) -> bool {
    if reach.again() {
        return built.1;
    }
    built.1 = match world.get_resource::<BlockClock>().copied().filter(|c| c.on) {
        Some(clock) => {
            let (holds, total) = layout_holds::<V>(world, built.0);
            built.0 = total;
            holds && !clock.synchronised
        }
        None => false,
    };
    built.1
}

/// The [`Layout`] keys of `rows`.
fn layout_keys<V: Vector>(world: &mut World, rows: &[usize]) -> Vec<u64> {
    let mut q = world.query_filtered::<&Layout<V>, Gas>();
    let built = one_table(q.contiguous_iter(world)).unwrap_or(&[]);
    rows.iter().map(|&i| built[i].key).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::halo::Halo;
    use crate::kernel::CubicSpline;
    use crate::systems::tree_rebuild::tree_rebuild;
    use crate::testing::{lattice_1d, on_ranks, world_with};

    /// Three ranks, each starting with every third particle of a 1D lattice of 300.
    fn exchanged() -> Vec<(Vec<u64>, Vec<u64>)> {
        let init = lattice_1d(300, 0.01, 1.0, 1.0);
        on_ranks(3, |r, ranks| {
            let mine: Vec<_> = init.iter().copied().skip(r).step_by(3).collect();
            let mut world = world_with(&mine, Domain::<DVec1>::open());
            world.insert_resource(ranks);
            world.insert_resource(Halo::default());
            let mut s = Schedule::default();
            s.add_systems(
                (
                    exchange_domains::<DVec1, CubicSpline>,
                    tree_rebuild::<DVec1>,
                )
                    .chain(),
            );
            s.run(&mut world);
            let halo = world.resource::<Halo>().clone();
            let ids: Vec<u64> = world
                .query::<&ParticleId>()
                .iter(&world)
                .map(|i| i.0)
                .collect();
            let owned = (0..ids.len()).filter(|&i| halo.owned[i]).map(|i| ids[i]);
            let ghosts = (0..ids.len()).filter(|&i| !halo.owned[i]).map(|i| ids[i]);
            (owned.collect(), ghosts.collect())
        })
    }

    #[test]
    fn every_particle_goes_to_one_rank_of_a_contiguous_range_and_its_neighbours_come_as_ghosts() {
        let ranks = exchanged();
        let mut all: Vec<u64> = ranks.iter().flat_map(|r| r.0.clone()).collect();
        all.sort();
        assert_eq!(all, (0..300).collect::<Vec<u64>>());
        // On a 1D lattice the global order is the order along x, so the id order: each rank
        // holds one unbroken run of about a third, in order.
        let mut next = 0;
        for (owned, ghosts) in &ranks {
            assert!(owned.windows(2).all(|w| w[1] == w[0] + 1), "{owned:?}");
            assert_eq!(owned[0], next);
            assert!((owned.len() as i64 - 100).abs() <= 2, "{}", owned.len());
            next = owned.last().unwrap() + 1;
            // The ghosts: every particle of another rank within 1.25 x 2 x 1.1 x 1.2 dx = 3.3
            // spacings of the rank's first or last, none farther.
            let (lo, hi) = (owned[0] as i64, *owned.last().unwrap() as i64);
            let mut want: Vec<u64> = (0..300i64)
                .filter(|&j| (j < lo && lo - j <= 3) || (j > hi && j - hi <= 3))
                .map(|j| j as u64)
                .collect();
            want.sort();
            let mut got = ghosts.clone();
            got.sort();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn the_ranges_split_the_sampled_order_into_equal_counts() {
        let got = on_ranks(4, |r, ranks| {
            // Rank r holds keys r, r + 4, ...: 1000 in all.
            let mine: Vec<(u64, u64)> = (0..250).map(|k| ((4 * k + r) as u64, 0)).collect();
            splitters(&ranks, &mine)
        });
        for s in &got {
            assert_eq!(s, &got[0]);
        }
        let keys: Vec<u64> = got[0].iter().map(|s| s.0).collect();
        for (k, want) in keys.iter().zip([250u64, 500, 750]) {
            assert!(k.abs_diff(want) <= 8, "{keys:?}");
        }
    }
}
