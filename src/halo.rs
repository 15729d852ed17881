//! A rank's share of the particles when several processes run one scenario ([`crate::ranks`]).
//!
//! Each rank owns the particles of one contiguous range of the global order, `(Morton key,
//! id)` with the keys taken over the bounds of all particles, and holds, as further rows of
//! its table, ghosts of the other ranks' particles within reach of its own. The rows of both
//! are sorted together in the global order, so every owned particle's neighbour list names
//! the same particles in the same order as in one process, and every per-particle sum comes
//! out with the same bits. [`Halo`] says which rows are ghosts and where each ghost's owner
//! keeps it.

use crate::pairs::par_sums;
use crate::ranks::{Bytes, Ranks, push_values, read_values, value_at};
use crate::resources::{Health, SimTime, Unphysical};
use crate::sum::ExactSum;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use std::mem::MaybeUninit;

/// This rank's rows: its own particles and the ghosts of the others'.
#[derive(Resource, Clone, Debug, Default)]
pub struct Halo {
    /// By row: the particle is this rank's (false: a ghost of another rank's).
    pub owned: Vec<bool>,
    /// The bounds of every rank's particles, `(lo, hi)` by axis: the Morton keys' box.
    pub bounds: ([f64; 3], [f64; 3]),
    /// By rank: the rows of this rank's particles that rank holds ghosts of, in its order.
    pub send: Vec<Vec<u32>>,
    /// By rank: the rows of the ghosts of that rank's particles, in the order it sends them.
    pub recv: Vec<Vec<u32>>,
    /// Block steps within a cycle where one process refits its tree: the order is that of
    /// the last build, by the particles' [`Layout`](crate::components::Layout) keys.
    pub kept_layout: bool,
}

impl Halo {
    /// Whether row `i` is this rank's own particle.
    pub fn owns(&self, i: usize) -> bool {
        self.owned.get(i).copied().unwrap_or(true)
    }

    /// How many rows are ghosts.
    pub fn ghosts(&self) -> usize {
        self.owned.iter().filter(|o| !**o).count()
    }

    /// Follow a reorder of the rows: row `i` now holds what row `order[i]` held.
    pub fn permute(&mut self, order: &[u32]) {
        let mut new_of_old = vec![0u32; order.len()];
        for (i, &k) in order.iter().enumerate() {
            new_of_old[k as usize] = i as u32;
        }
        if self.owned.len() == order.len() {
            self.owned = order.iter().map(|&k| self.owned[k as usize]).collect();
        }
        for rows in self.send.iter_mut().chain(self.recv.iter_mut()) {
            for r in rows.iter_mut() {
                *r = new_of_old[*r as usize];
            }
        }
    }
}

/// How deep the domain exchange imports ghosts, as a factor on the neighbour search's reach
/// `s_K (1 + margin) max(h_j, h_max)` at the `h` of the exchange.
///
/// A density evaluation may grow `h` up to [`WIDE`] times (its bound), but seldom grows it by
/// more than a few per cent, so the exchange imports at [`NARROW`]. When some particle on some
/// rank grew by more, its list may miss particles no rank imported: the density then changes
/// nothing and marks `outgrown`, the evaluation's later systems stand aside, and the evaluation
/// runs again from its start with the ghosts at [`WIDE`] ([`crate::schedule::evaluate`]),
/// which gives every particle what one process gives it.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct HaloReach {
    pub factor: f64,
    /// The density found an `h` grown past `factor` (agreed by every rank).
    pub outgrown: bool,
    /// Evaluations run again at [`WIDE`].
    pub widened: u64,
}

/// The import of most evaluations.
pub const NARROW: f64 = 1.25;
/// The import that covers any `h` one density evaluation may reach.
pub const WIDE: f64 = crate::hydro::density::H_GROWTH;

impl Default for HaloReach {
    fn default() -> Self {
        HaloReach {
            factor: NARROW,
            outgrown: false,
            widened: 0,
        }
    }
}

impl HaloReach {
    /// Whether this evaluation is the one run again at [`WIDE`].
    pub fn again(&self) -> bool {
        self.factor > NARROW
    }
}

/// Whether the halo covers the evaluation's `h` (no run condition holds without ranks).
pub fn halo_covers(reach: Option<Res<HaloReach>>) -> bool {
    reach.is_none_or(|r| !r.outgrown)
}

/// One halo exchange (a collective operation): every ghost row takes what its owner's rank
/// packs of it, `pack(ctx, rows)` of each list of [`Halo::send`] and `unpack(ctx, rows,
/// bytes)` into the matching rows of [`Halo::recv`]. With `changed` only the rows it marks
/// travel, named by their places in the list ahead of their values (the sender chooses);
/// otherwise every row, which the receiver knows.
pub fn exchange<C>(
    ctx: &mut C,
    ranks: &Ranks,
    halo: &Halo,
    changed: Option<&[bool]>,
    pack: impl Fn(&mut C, &[u32]) -> Bytes,
    unpack: impl Fn(&mut C, &[u32], &[MaybeUninit<u8>]),
) {
    let out: Vec<Bytes> = halo
        .send
        .iter()
        .map(|rows| match changed {
            Some(c) => {
                let places: Vec<u32> = (0..rows.len() as u32)
                    .filter(|&k| c[rows[k as usize] as usize])
                    .collect();
                let mut bytes = Bytes::new();
                push_values(&mut bytes, &[places.len() as u64]);
                push_values(&mut bytes, &places);
                bytes.extend(pack(ctx, &at_places(rows, &places)));
                bytes
            }
            None => pack(ctx, rows),
        })
        .collect();
    for (rows, bytes) in halo.recv.iter().zip(ranks.0.all_to_all(out)) {
        if changed.is_some() {
            let n = value_at::<u64>(&bytes, 0) as usize;
            let places: Vec<u32> = read_values(&bytes[8..8 + 4 * n]);
            unpack(ctx, &at_places(rows, &places), &bytes[8 + 4 * n..]);
        } else {
            unpack(ctx, rows, &bytes);
        }
    }
}

/// Mark on its owner's rank every ghost row marked in `rows` (a collective operation, the
/// reverse of [`exchange`]): the owner's row of a marked ghost is marked too.
pub fn mark_owners(ranks: &Ranks, halo: &Halo, rows: &mut [bool]) {
    let out: Vec<Bytes> = halo
        .recv
        .iter()
        .map(|ghosts| {
            let marks: Vec<u8> = ghosts.iter().map(|&g| u8::from(rows[g as usize])).collect();
            let mut bytes = Bytes::new();
            push_values(&mut bytes, &marks);
            bytes
        })
        .collect();
    for (own, bytes) in halo.send.iter().zip(ranks.0.all_to_all(out)) {
        for (&row, mark) in own.iter().zip(read_values::<u8>(&bytes)) {
            rows[row as usize] |= mark != 0;
        }
    }
}

/// The rows at `places` of a list.
fn at_places(rows: &[u32], places: &[u32]) -> Vec<u32> {
    places.iter().map(|&k| rows[k as usize]).collect()
}

/// Give every ghost row of `values` its owner's value, as [`exchange`] does.
pub fn exchange_values<T: Copy>(
    ranks: &Ranks,
    halo: &Halo,
    values: &mut [T],
    changed: Option<&[bool]>,
) {
    let pack = |v: &mut &mut [T], rows: &[u32]| {
        let mut bytes = Bytes::new();
        let picked: Vec<T> = rows.iter().map(|&r| v[r as usize]).collect();
        push_values(&mut bytes, &picked);
        bytes
    };
    let unpack = |v: &mut &mut [T], rows: &[u32], bytes: &[MaybeUninit<u8>]| {
        for (&r, x) in rows.iter().zip(read_values::<T>(bytes)) {
            v[r as usize] = x;
        }
    };
    let mut values = values;
    exchange(&mut values, ranks, halo, changed, pack, unpack);
}

/// What a system knows of the ranks: who they are, and which rows are this rank's own.
#[derive(SystemParam)]
pub struct Share<'w> {
    pub ranks: Res<'w, Ranks>,
    halo: Option<Res<'w, Halo>>,
}

impl Share<'_> {
    /// Whether row `i` is this rank's own particle (every row is, alone).
    pub fn owns(&self, i: usize) -> bool {
        self.halo.as_ref().is_none_or(|h| h.owns(i))
    }

    /// The rows' owners, when some rows are ghosts.
    pub fn halo(&self) -> Option<&Halo> {
        self.halo.as_deref()
    }

    /// `K` exact sums over every rank's own rows of `n` (`terms(i, sums)` adds row `i`'s
    /// terms), joined over the ranks (a collective operation): the same bits on every rank,
    /// however the rows are split between threads and ranks.
    pub fn own_sums<const K: usize>(
        &self,
        n: usize,
        terms: impl Fn(usize, &mut [ExactSum; K]) + Sync + Send,
    ) -> [ExactSum; K] {
        let halo = self.halo();
        let mut sums = par_sums(n, |i, s| {
            if halo.is_none_or(|h| h.owns(i)) {
                terms(i, s);
            }
        });
        self.ranks.exact_sums(&mut sums);
        sums
    }
}

/// The values of this rank's own rows among `rows` (one per row, in row order).
pub fn own<T>(world: &World, rows: impl Iterator<Item = T>) -> Vec<T> {
    let Some(halo) = world.get_resource::<Halo>() else {
        return rows.collect();
    };
    rows.enumerate()
        .filter(|(i, _)| halo.owns(*i))
        .map(|(_, r)| r)
        .collect()
}

/// The owned rows' mask, when some rows are ghosts.
pub fn owned_mask(halo: Option<&Halo>) -> Option<&[bool]> {
    halo.map(|h| &h.owned[..]).filter(|m| !m.is_empty())
}

/// Make every rank's `Health` agree: when some rank has failed, every other one records that
/// rank's failure too, so all of them skip the same systems and stop at the same step.
/// Whether the run is healthy. Every rank must call it at the same point.
pub fn agree_health(world: &mut World) -> bool {
    let ranks = world.resource::<Ranks>().clone();
    let mine = world.resource::<Health>().0.clone();
    if !ranks.shared() {
        return mine.is_none();
    }
    let text = mine
        .as_ref()
        .map(|f| format!("{}\u{1}{}\u{1}{}", u8::from(f.limit), f.particle, f.what));
    let Some((rank, text)) = ranks.first_text(text.as_deref()) else {
        return true;
    };
    if mine.is_none() {
        let mut parts = text.splitn(3, '\u{1}');
        let limit = parts.next() == Some("1");
        let particle = parts.next().and_then(|p| p.parse().ok()).unwrap_or(0);
        let what = parts.next().unwrap_or("").to_string();
        let time = world.resource::<SimTime>().t;
        world.resource_mut::<Health>().fail(Unphysical {
            system: "ranks",
            particle,
            time,
            what: format!("rank {rank} stopped: {what}"),
            limit,
        });
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::ParticleId;
    use crate::domain::Domain;
    use crate::table::Gas;
    use crate::testing::{lattice_2d, with_ghosts_on_three_ranks};
    use glam::DVec2;

    #[test]
    fn a_mark_on_a_ghost_reaches_its_owner_and_no_other_particle() {
        let init = lattice_2d(20, 0.05, 1.0, 1.0, |_| DVec2::ZERO);
        // Every rank marks its ghosts whose id is a multiple of 3.
        let marked = with_ghosts_on_three_ranks(&init, Domain::open(), |world| {
            let halo = world.resource::<Halo>().clone();
            let ranks = world.resource::<Ranks>().clone();
            let mut q = world.query_filtered::<&ParticleId, Gas>();
            let ids: Vec<u64> = q.iter(world).map(|id| id.0).collect();
            let mut rows: Vec<bool> = (0..ids.len())
                .map(|i| !halo.owns(i) && ids[i].is_multiple_of(3))
                .collect();
            let ghosts: Vec<u64> = (0..ids.len())
                .filter(|&i| rows[i])
                .map(|i| ids[i])
                .collect();
            mark_owners(&ranks, &halo, &mut rows);
            let owned: Vec<u64> = (0..ids.len())
                .filter(|&i| halo.owns(i) && rows[i])
                .map(|i| ids[i])
                .collect();
            (ghosts, owned)
        });
        let mut sent: Vec<u64> = marked.iter().flat_map(|m| m.0.clone()).collect();
        let mut got: Vec<u64> = marked.iter().flat_map(|m| m.1.clone()).collect();
        sent.sort();
        sent.dedup();
        got.sort();
        assert!(!got.is_empty());
        assert_eq!(got, sent, "the owners' marks are the ghosts' ids");
    }
}
