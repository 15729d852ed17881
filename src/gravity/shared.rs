//! The tree walk on several ranks ([`crate::ranks`]): every particle's field with the bits one
//! process gives it, from a locally essential tree (Gadget-2's scheme): each rank holds the
//! part of one process's tree that its own groups' walks reach.
//!
//! One process's tree is the binary radix tree of the particles' Morton keys in the global
//! order (split on the highest bit in which a node's first and last keys differ, until
//! [`Tree::leaf_size`] particles or equal keys). A rank owns a contiguous range of that order,
//! so every node either lies within one rank's range, a subtree that rank builds over its own
//! particles as one process builds it, or straddles ranks. The straddling nodes form the top
//! of the tree, which the ranks find together a level at a time: a node is a key
//! interval, and the counts and first and last keys in it of the ranks that hold some of it
//! settle whether and where it splits. Then:
//!
//! 1. every rank sends every other the boxes, largest `h` and moments of its subtrees' roots,
//!    and its particles in straddling leaves: every rank then holds the whole top;
//! 2. every rank names walkers, boxes that hold its target groups, each with the largest `h`
//!    and the smallest `|a_old|` of the active particles inside;
//! 3. every rank sends every other the nodes of its subtrees that some walker of the other's
//!    may open, and the particles of the leaves it may open. A node is open to a walker when
//!    its particles may be within softening reach or the acceptance test fails; a group
//!    inside the walker is no nearer, holds no larger `h` and no smaller `|a_old|`, so it
//!    accepts whatever its walker accepts, and never needs what lies below a node no walker
//!    opens;
//! 4. every rank walks its groups over the tree it holds, with the sources laid out in the
//!    global order (every leaf a contiguous range), and sums the field of its own targets: a
//!    group that straddles ranks is walked by each of them, with the whole group's box,
//!    largest `h` and `|a_old|`, for its own particles.
//!
//! The top's levels take one collective operation each, its summits one, and each walk three
//! (the top groups' `|a_old|`, the walkers, the nodes).

use super::multipole::{self, Moments};
use super::{
    FIRST_THETA, Field, GroupField, Lists, Opening, Solver, Sources, WalkStats, accept, gathered,
    groups, smallest,
};
use crate::dim::Vector;
use crate::ranks::{Bytes, Ranks, push_values, read_values};
use crate::tree::{LEAF, Node, Tree, bounds, union};
use rayon::prelude::*;
use std::ops::Range;

/// This rank's particles, in the global order, with the keys of the tree they were laid out
/// by, the smoothing lengths its nodes' `hmax` take ([`Tree::hmax_of`]), their previous
/// gravitational accelerations (empty on a first evaluation), and which of them are active
/// (all when `None`).
#[derive(Clone, Copy)]
pub struct Own<'a, V: Vector> {
    pub keys: &'a [u64],
    pub src: Sources<'a, V>,
    pub hmax_of: &'a [f64],
    pub a_old: &'a [f64],
    pub active: Option<&'a [bool]>,
}

/// Self-gravity `(a_i, phi_i)` of this rank's particles, as [`super::accelerations_of`]
/// gives them in one process over every rank's particles (a collective operation; the FMM
/// by [`super::fmm::shared`]). Inactive particles' rows are zero.
pub fn accelerations<V: Vector>(
    ranks: &Ranks,
    own: Own<V>,
    leaf_size: usize,
    params: &Solver,
) -> SharedField<V> {
    let params = Solver {
        opening: params.opening.for_dimension(V::D),
        ..*params
    };
    if let Opening::Fmm { alpha, theta } = params.opening {
        return super::fmm::shared::accelerations(ranks, own, leaf_size, &params, (theta, alpha));
    }
    let tree = SharedTree::new(ranks, own, leaf_size);
    if matches!(params.opening, Opening::Relative { .. }) {
        let first = Solver {
            opening: Opening::Geometric { theta: FIRST_THETA },
            ..params
        };
        return with_first_pass(
            ranks,
            own.a_old,
            || tree.walk(ranks, own, &first, &[]),
            |a| tree.walk(ranks, own, &params, a),
        );
    }
    tree.walk(ranks, own, &params, own.a_old)
}

/// `run(a_old)` on every rank; where no rank has a previous acceleration (a first
/// evaluation), the relative test is given those of the geometric evaluation `geometric()`
/// (a collective operation, as [`super::accelerations_of`]'s first pass is alone).
pub(super) fn with_first_pass<V: Vector>(
    ranks: &Ranks,
    a_old: &[f64],
    geometric: impl FnOnce() -> SharedField<V>,
    run: impl Fn(&[f64]) -> SharedField<V>,
) -> SharedField<V> {
    if !ranks.any(a_old.iter().any(|&a| a != 0.0)) {
        let a: Vec<f64> = geometric().0.iter().map(|a| a.norm2().sqrt()).collect();
        if ranks.any(a.iter().any(|&a| a > 0.0)) {
            return run(&a);
        }
    }
    run(a_old)
}

/// What a rank's walk took of the others' subtrees: their nodes and particles, and the
/// bytes they came in.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Imported {
    pub nodes: u64,
    pub particles: u64,
    pub bytes: u64,
}

/// Every particle's `(a, phi)`, the walk's interactions, and what it imported.
pub type SharedField<V> = (Vec<V>, Vec<f64>, WalkStats, Imported);

/// A node of the top of the tree: the key interval `lo..=hi` of its particles.
#[derive(Clone, Debug)]
pub(super) struct Top {
    /// Every rank's particles in it.
    pub(super) count: u64,
    pub(super) kind: Kind,
    /// This rank's particles in it (indices into [`Own`]).
    pub(super) mine: Range<usize>,
    /// A straddling leaf's particles on each rank (empty for other nodes).
    parts: Vec<u64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Kind {
    /// Straddles ranks and splits, into these top nodes.
    Split(usize, usize),
    /// Straddles ranks and does not split.
    Leaf,
    /// Within this rank's range: the root of a subtree it builds.
    Owned(usize),
}

/// A key interval `lo..=hi` to settle, with the top node that splits into it (and whether on
/// its right).
type Pending = (u64, u64, Option<(usize, bool)>);

/// The indices of the sorted `keys` in `lo..=hi`.
fn within(keys: &[u64], lo: u64, hi: u64) -> Range<usize> {
    keys.partition_point(|&k| k < lo)..keys.partition_point(|&k| k <= hi)
}

/// The top of the tree over every rank's sorted `keys`, parents before children (a
/// collective operation, one a level).
fn top(ranks: &Ranks, keys: &[u64], leaf_size: usize) -> Vec<Top> {
    let mut nodes: Vec<Top> = Vec::new();
    // Key intervals to settle, with the parent that splits into each (and which side).
    let mut level: Vec<Pending> = vec![(0, u64::MAX, None)];
    while !level.is_empty() {
        let ranges: Vec<Range<usize>> = level
            .iter()
            .map(|&(lo, hi, _)| within(keys, lo, hi))
            .collect();
        // Each rank tells only of the intervals it holds particles in: what a rank receives
        // grows with the top's size, not with it times the ranks.
        let mine: Vec<[u64; 4]> = ranges
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.is_empty())
            .map(|(f, r)| [f as u64, r.len() as u64, keys[r.start], keys[r.end - 1]])
            .collect();
        let mut held: Vec<Vec<(usize, [u64; 4])>> = vec![Vec::new(); level.len()];
        for (rank, stats) in ranks.gather(&mine).into_iter().enumerate() {
            for s in stats {
                held[s[0] as usize].push((rank, s));
            }
        }
        let mut next = Vec::new();
        for (&(_, _, parent), (mine, held)) in level.iter().zip(ranges.into_iter().zip(held)) {
            if held.is_empty() {
                continue;
            }
            let count: u64 = held.iter().map(|(_, s)| s[1]).sum();
            let first = held.iter().map(|(_, s)| s[2]).min().unwrap_or(0);
            let last = held.iter().map(|(_, s)| s[3]).max().unwrap_or(0);
            let me = nodes.len();
            if let Some((p, right)) = parent
                && let Kind::Split(l, r) = &mut nodes[p].kind
            {
                *(if right { r } else { l }) = me;
            }
            let kind = if held.len() == 1 {
                Kind::Owned(held[0].0)
            } else if count as usize > leaf_size && first != last {
                // The highest differing bit splits; the bits above it are shared.
                let bit = 63 - (first ^ last).leading_zeros();
                let base = first & !((1u64 << bit << 1).wrapping_sub(1));
                let half = 1u64 << bit;
                next.push((base, base | (half - 1), Some((me, false))));
                next.push((base | half, base | (half - 1) | half, Some((me, true))));
                Kind::Split(0, 0)
            } else {
                Kind::Leaf
            };
            let parts = match kind {
                Kind::Leaf => {
                    let mut parts = vec![0; ranks.size()];
                    for (rank, s) in &held {
                        parts[*rank] = s[1];
                    }
                    parts
                }
                _ => Vec::new(),
            };
            nodes.push(Top {
                count,
                kind,
                mine,
                parts,
            });
        }
        level = next;
    }
    preorder(nodes)
}

/// The top renumbered in pre-order (a node, its left part, its right part): the order the
/// subtrees travel in and the held tree lays them out in.
fn preorder(nodes: Vec<Top>) -> Vec<Top> {
    let mut order = Vec::with_capacity(nodes.len());
    let mut stack = if nodes.is_empty() { vec![] } else { vec![0] };
    while let Some(k) = stack.pop() {
        order.push(k);
        if let Kind::Split(l, r) = nodes[k].kind {
            stack.push(r);
            stack.push(l);
        }
    }
    let mut new_of = vec![0; nodes.len()];
    for (new, &old) in order.iter().enumerate() {
        new_of[old] = new;
    }
    order
        .iter()
        .map(|&old| {
            let mut t = nodes[old].clone();
            if let Kind::Split(l, r) = t.kind {
                t.kind = Kind::Split(new_of[l], new_of[r]);
            }
            t
        })
        .collect()
}

/// A subtree of this rank's: its tree over the particles from `offset` on, and the moments.
pub(super) struct Subtree<V: Vector> {
    pub(super) tree: Tree<V>,
    moments: Vec<Moments<V>>,
    pub(super) offset: usize,
}

/// A node as it travels: its box, largest `h`, moments and how much of it follows.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sent<V: Vector> {
    pub(super) lo: V,
    pub(super) hi: V,
    pub(super) hmax: f64,
    mom: Moments<V>,
    /// [`CLOSED`], [`OPEN_LEAF`] (its particles follow) or [`OPEN`] (its children follow).
    kind: u32,
    /// An open leaf's first particle (its index on its rank) and count.
    first: u32,
    count: u32,
}

/// No walker of the receiver's opens the node: nothing of it follows.
const CLOSED: u32 = 0;
const OPEN_LEAF: u32 = 1;
const OPEN: u32 = 2;

/// A particle as it travels: its index on its rank, and what the walk reads of it (in a
/// straddling leaf also the `h` of its node's `hmax`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Particle<V: Vector> {
    pub(super) index: u64,
    pub(super) x: V,
    pub(super) m: f64,
    pub(super) h: f64,
    hmax_of: f64,
}

/// A box that holds some of a rank's target groups: the groups' walks open no node that
/// this box's does not (see the module's docs).
#[derive(Clone, Copy, Debug)]
struct Walker<V: Vector> {
    node: Node<V>,
    /// The smallest and largest `|a_old|` of the active particles inside.
    a_min: f64,
    a_max: f64,
}

/// A walker holds at most `1 / WALKER_SHARE` of its rank's particles (and at least a group's).
const WALKER_SHARE: usize = 256;

/// The top of the tree, this rank's subtrees, and what every rank holds of the top.
pub(super) struct SharedTree<V: Vector> {
    pub(super) top: Vec<Top>,
    /// By top node: this rank's subtree, where it owns the node.
    pub(super) subtrees: Vec<Option<Subtree<V>>>,
    /// By top node: its box, largest `h` and moments.
    pub(super) summits: Vec<Sent<V>>,
    /// By straddling leaf (in top order): its particles, by rank.
    pub(super) straddling: Vec<Vec<Vec<Particle<V>>>>,
    /// By top node: what it is to the target groups.
    role: Vec<Role>,
}

impl<V: Vector> SharedTree<V> {
    pub(super) fn new(ranks: &Ranks, own: Own<V>, leaf_size: usize) -> Self {
        let top = top(ranks, own.keys, leaf_size);
        let me = ranks.rank();
        let subtrees = own_subtrees(&top, own, leaf_size, me);
        let roots: Vec<Sent<V>> = subtrees
            .iter()
            .flatten()
            .map(|s| sent(&s.tree.nodes[0], s.moments[0], CLOSED))
            .collect();
        let leaves: Vec<Particle<V>> = top
            .iter()
            .filter(|t| t.kind == Kind::Leaf)
            .flat_map(|t| t.mine.clone())
            .map(|i| Particle {
                hmax_of: own.hmax_of[i],
                ..particle(own.src, i)
            })
            .collect();
        let mut bytes = Bytes::new();
        push_section(&mut bytes, &roots);
        push_section(&mut bytes, &leaves);
        let all: Vec<Pieces<V>> = ranks
            .0
            .all_gather(&bytes)
            .iter()
            .map(|b| pieces(b))
            .collect();
        // Each rank's roots and straddling particles come in the top order: deal them out.
        let mut root_of: Vec<std::vec::IntoIter<Sent<V>>> =
            all.iter().map(|a| a.0.clone().into_iter()).collect();
        let mut leaf_parts: Vec<&[Particle<V>]> = all.iter().map(|a| &a.1[..]).collect();
        let mut summits: Vec<Option<Sent<V>>> = vec![None; top.len()];
        let mut straddling = Vec::new();
        for (k, t) in top.iter().enumerate() {
            match t.kind {
                Kind::Owned(r) => summits[k] = root_of[r].next(),
                Kind::Leaf => {
                    let parts: Vec<Vec<Particle<V>>> = leaf_parts
                        .iter_mut()
                        .zip(&t.parts)
                        .map(|(p, &n)| {
                            let (this, rest) = p.split_at(n as usize);
                            *p = rest;
                            this.to_vec()
                        })
                        .collect();
                    straddling.push(parts);
                }
                Kind::Split(..) => {}
            }
        }
        let summits = summits_of(&top, summits, &straddling);
        let mut role = vec![Role::Above; top.len()];
        if !top.is_empty() {
            mark_groups(&top, 0, &mut role);
        }
        SharedTree {
            top,
            subtrees,
            role,
            summits,
            straddling,
        }
    }

    /// One walk with `params` and the previous accelerations `a_old` of this rank's
    /// particles (empty for none): their field (a collective operation).
    fn walk(&self, ranks: &Ranks, own: Own<V>, params: &Solver, a_old: &[f64]) -> SharedField<V> {
        let n = own.keys.len();
        if self.top.is_empty() {
            return (
                vec![V::ZERO; n],
                vec![0.0; n],
                WalkStats::default(),
                Imported::default(),
            );
        }
        let wanted = |i: usize| own.active.is_none_or(|a| a[i]);
        // The targets' smallest `|a_old|` in each top node, over the ranks.
        let mine: Vec<f64> = self
            .top
            .iter()
            .map(|t| smallest(a_old, t.mine.clone().filter(|&i| wanted(i))))
            .collect();
        let every = ranks.gather(&mine);
        let top_a_min: Vec<f64> = (0..self.top.len())
            .map(|k| every.iter().fold(f64::INFINITY, |a, r| a.min(r[k])))
            .collect();
        let walkers = self.walkers(own, &top_a_min, a_old);
        let mut bytes = Bytes::new();
        push_section(&mut bytes, &walkers);
        let walkers_of: Vec<Vec<Walker<V>>> = ranks
            .0
            .all_gather(&bytes)
            .iter()
            .map(|b| read_section(b).0)
            .collect();
        let out: Vec<Bytes> = walkers_of
            .iter()
            .enumerate()
            .map(|(r, w)| {
                if r == ranks.rank() {
                    return Bytes::new();
                }
                self.export(own, params, w)
            })
            .collect();
        let received = ranks.0.all_to_all(out);
        let held = self.assemble(ranks.rank(), own, &received);
        let own_nodes: usize = self
            .subtrees
            .iter()
            .flatten()
            .map(|s| s.tree.nodes.len())
            .sum();
        let imported = Imported {
            nodes: (held.tree.nodes.len() - own_nodes - self.top.len()) as u64,
            particles: (held.x.len() - n) as u64,
            bytes: received.iter().map(|b| b.len() as u64).sum(),
        };
        let groups = self.groups(own, &top_a_min, a_old, &held);
        let field = Field {
            tree: &held.tree,
            moments: &held.moments,
            src: Sources {
                x: &held.x,
                m: &held.m,
                h: &held.h,
            },
            params,
            a_old: &[],
        };
        let per_group: Vec<GroupField<V>> = groups
            .par_iter()
            .with_max_len(4)
            .map_init(Lists::default, |lists, (g, members, a_min)| {
                let targets: Vec<usize> = members
                    .clone()
                    .filter(|&i| wanted(i - held.own_offset))
                    .collect();
                if targets.is_empty() {
                    return (targets, Vec::new(), WalkStats::default());
                }
                let (f, stats) = field.walk_group(*g, *a_min, &targets, lists);
                (targets, f, stats)
            })
            .collect();
        let (acc, phi, stats) = gathered(n, per_group, held.own_offset);
        (acc, phi, stats, imported)
    }

    /// This rank's walkers: the highest nodes of its subtrees with at most a
    /// [`WALKER_SHARE`] of its particles (or a group's), and its straddling groups, each
    /// where it holds an active particle.
    fn walkers(&self, own: Own<V>, top_a_min: &[f64], a_old: &[f64]) -> Vec<Walker<V>> {
        let wanted = |i: usize| own.active.is_none_or(|a| a[i]);
        let size = (own.keys.len() / WALKER_SHARE).max(super::GROUP_SIZE);
        let span = |r: Range<usize>| {
            let mut active = r.filter(|&i| wanted(i)).peekable();
            active.peek()?;
            Some(active.fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
                let a = a_old.get(i).copied().unwrap_or(0.0);
                (lo.min(a), hi.max(a))
            }))
        };
        let mut out = Vec::new();
        for (k, t) in self.top.iter().enumerate() {
            if let Some(s) = &self.subtrees[k]
                && self.role[k] == Role::Above
            {
                let mut stack = vec![0usize];
                while let Some(j) = stack.pop() {
                    let n = &s.tree.nodes[j];
                    if n.is_leaf() || (n.end - n.start) as usize <= size {
                        let r = s.offset + n.start as usize..s.offset + n.end as usize;
                        if let Some((a_min, a_max)) = span(r) {
                            out.push(Walker {
                                node: *n,
                                a_min,
                                a_max,
                            });
                        }
                    } else {
                        stack.push(n.right as usize);
                        stack.push(n.left as usize);
                    }
                }
            } else if self.role[k] == Role::Group
                && let Some((_, a_max)) = span(t.mine.clone())
            {
                out.push(Walker {
                    node: self.node_of(k),
                    a_min: top_a_min[k],
                    a_max,
                });
            }
        }
        out
    }

    /// Top node `k` as a tree node: its box and largest `h`, no children.
    fn node_of(&self, k: usize) -> Node<V> {
        let s = &self.summits[k];
        Node {
            lo: s.lo,
            hi: s.hi,
            start: 0,
            end: 0,
            left: LEAF,
            right: LEAF,
            hmax: s.hmax,
        }
    }

    /// The nodes and particles of this rank's subtrees that the `walkers` of another rank
    /// may open, in the top order and each subtree's pre-order.
    fn export(&self, own: Own<V>, params: &Solver, walkers: &[Walker<V>]) -> Bytes {
        let mut nodes = Vec::new();
        let mut parts = Vec::new();
        for s in self.subtrees.iter().flatten() {
            let all: Vec<&Walker<V>> = walkers.iter().collect();
            let mut stack = vec![(0usize, all)];
            while let Some((j, open_to)) = stack.pop() {
                let n = &s.tree.nodes[j];
                let mom = s.moments[j];
                let open: Vec<&Walker<V>> = if mom.mass == 0.0 {
                    Vec::new()
                } else {
                    open_to
                        .into_iter()
                        .filter(|w| opens(params, &mom, n, w))
                        .collect()
                };
                if open.is_empty() {
                    nodes.push(sent(n, mom, CLOSED));
                } else if n.is_leaf() {
                    let r = s.offset + n.start as usize..s.offset + n.end as usize;
                    nodes.push(Sent {
                        first: r.start as u32,
                        count: r.len() as u32,
                        ..sent(n, mom, OPEN_LEAF)
                    });
                    parts.extend(r.map(|i| particle(own.src, i)));
                } else {
                    nodes.push(sent(n, mom, OPEN));
                    stack.push((n.right as usize, open.clone()));
                    stack.push((n.left as usize, open));
                }
            }
        }
        let mut bytes = Bytes::new();
        push_section(&mut bytes, &nodes);
        push_section(&mut bytes, &parts);
        bytes
    }

    /// The tree this rank walks and its sources, from what every other rank sent it.
    fn assemble(&self, me: usize, own: Own<V>, received: &[Bytes]) -> Held<V> {
        let sent: Vec<Pieces<V>> = received.iter().map(|b| pieces(b)).collect();
        let mut held = Held {
            tree: Tree::default(),
            moments: Vec::new(),
            x: Vec::new(),
            m: Vec::new(),
            h: Vec::new(),
            own_offset: 0,
            top_at: vec![0; self.top.len()],
        };
        // The sources: every other rank's particles that arrived, with its particles in
        // straddling leaves, in its order; this rank's own in place; the ranks in order.
        let mut index_of: Vec<(usize, Vec<u64>)> = Vec::new();
        for (r, (_, parts)) in sent.iter().enumerate() {
            let base = held.x.len();
            if r == me {
                held.own_offset = base;
                held.x.extend_from_slice(own.src.x);
                held.m.extend_from_slice(own.src.m);
                held.h.extend_from_slice(own.src.h);
                index_of.push((base, Vec::new()));
                continue;
            }
            let mut all: Vec<&Particle<V>> = parts
                .iter()
                .chain(self.straddling.iter().flat_map(|l| &l[r]))
                .collect();
            all.sort_by_key(|p| p.index);
            held.x.extend(all.iter().map(|p| p.x));
            held.m.extend(all.iter().map(|p| p.m));
            held.h.extend(all.iter().map(|p| p.h));
            index_of.push((base, all.iter().map(|p| p.index).collect()));
        }
        let place = |r: usize, index: u64| -> u32 {
            let (base, indices) = &index_of[r];
            let k = if r == me {
                index as usize
            } else {
                indices.partition_point(|&i| i < index)
            };
            (base + k) as u32
        };
        let mut cursors: Vec<std::slice::Iter<Sent<V>>> = sent.iter().map(|s| s.0.iter()).collect();
        let mut leaf = 0;
        self.place_top(0, me, &mut held, &mut cursors, &mut leaf, &place);
        held
    }

    /// Append top node `k` and what lies below it to the held tree.
    fn place_top(
        &self,
        k: usize,
        me: usize,
        held: &mut Held<V>,
        cursors: &mut [std::slice::Iter<Sent<V>>],
        leaf: &mut usize,
        place: &impl Fn(usize, u64) -> u32,
    ) {
        let summit = self.summits[k];
        held.top_at[k] = match self.top[k].kind {
            Kind::Split(l, r) => {
                let at = held.push(&summit);
                self.place_top(l, me, held, cursors, leaf, place);
                self.place_top(r, me, held, cursors, leaf, place);
                held.link(at, held.top_at[l], held.top_at[r]);
                at
            }
            Kind::Leaf => {
                let parts = &self.straddling[*leaf];
                *leaf += 1;
                let (r, p) = parts
                    .iter()
                    .enumerate()
                    .find(|(_, p)| !p.is_empty())
                    .expect("a straddling leaf holds particles");
                let start = place(r, p[0].index);
                let at = held.push(&summit);
                held.range(at, start..start + self.top[k].count as u32);
                at
            }
            Kind::Owned(r) if r == me => {
                held.subtree(self.subtrees[k].as_ref().expect("this rank's subtree"))
            }
            Kind::Owned(r) => held.received(&mut cursors[r], &|index| place(r, index)),
        };
    }

    /// This rank's target groups: the held node, its members (held indices) and the group's
    /// smallest `|a_old|` over every rank.
    fn groups(
        &self,
        own: Own<V>,
        top_a_min: &[f64],
        a_old: &[f64],
        held: &Held<V>,
    ) -> Vec<(usize, Range<usize>, f64)> {
        let wanted = |i: usize| own.active.is_none_or(|a| a[i]);
        let offset = held.own_offset;
        let mut out = Vec::new();
        for (k, t) in self.top.iter().enumerate() {
            let at = held.top_at[k] as usize;
            if let Some(s) = &self.subtrees[k]
                && self.role[k] == Role::Above
            {
                for g in groups(&s.tree) {
                    let n = &s.tree.nodes[g];
                    let r = s.offset + n.start as usize..s.offset + n.end as usize;
                    let a_min = smallest(a_old, r.clone().filter(|&i| wanted(i)));
                    out.push((at + g, offset + r.start..offset + r.end, a_min));
                }
            } else if self.role[k] == Role::Group && !t.mine.is_empty() {
                let r = offset + t.mine.start..offset + t.mine.end;
                out.push((at, r, top_a_min[k]));
            }
        }
        out
    }
}

/// This rank's subtrees, by top node: built over its particles in each node it owns, as one
/// process builds them.
fn own_subtrees<V: Vector>(
    top: &[Top],
    own: Own<V>,
    leaf_size: usize,
    me: usize,
) -> Vec<Option<Subtree<V>>> {
    let Sources { x, m, .. } = own.src;
    top.iter()
        .map(|t| {
            (t.kind == Kind::Owned(me)).then(|| {
                let r = t.mine.clone();
                let mut tree = Tree {
                    leaf_size,
                    ..Tree::default()
                };
                tree.build(&x[r.clone()], &own.keys[r.clone()]);
                tree.update_hmax(&own.hmax_of[r.clone()]);
                let moments = multipole::moments(&tree, &x[r.clone()], &m[r.clone()]);
                Subtree {
                    tree,
                    moments,
                    offset: r.start,
                }
            })
        })
        .collect()
}

/// Every top node's box, largest `h` and moments, from the subtrees' roots (`summits`, set
/// where a rank owns the node) and the straddling leaves' particles.
fn summits_of<V: Vector>(
    top: &[Top],
    mut summits: Vec<Option<Sent<V>>>,
    straddling: &[Vec<Vec<Particle<V>>>],
) -> Vec<Sent<V>> {
    // Children follow parents: backwards, every child is known before its parent.
    let mut leaf = straddling.len();
    for k in (0..top.len()).rev() {
        match top[k].kind {
            Kind::Owned(_) => {}
            Kind::Leaf => {
                leaf -= 1;
                let p: Vec<&Particle<V>> = straddling[leaf].iter().flatten().collect();
                let x: Vec<V> = p.iter().map(|p| p.x).collect();
                let m: Vec<f64> = p.iter().map(|p| p.m).collect();
                let (lo, hi) = bounds(&x);
                let hmax = p.iter().fold(0.0, |a: f64, p| a.max(p.hmax_of));
                summits[k] = Some(Sent {
                    hmax,
                    ..sent_box(lo, hi, multipole::of_particles(&x, &m, lo, hi))
                });
            }
            Kind::Split(l, r) => {
                let (l, r) = (summits[l].expect("a child"), summits[r].expect("a child"));
                let (lo, hi) = union((l.lo, l.hi), (r.lo, r.hi));
                summits[k] = Some(Sent {
                    hmax: l.hmax.max(r.hmax),
                    ..sent_box(lo, hi, multipole::joined(l.mom, r.mom, lo, hi))
                });
            }
        }
    }
    summits.into_iter().map(|s| s.expect("a summit")).collect()
}

/// Mark the top nodes below top node `k` that are target groups straddling ranks (the highest
/// nodes of at most [`super::GROUP_SIZE`] particles, or leaves) as [`Role::Group`], and what
/// lies below them as [`Role::Member`].
fn mark_groups(top: &[Top], k: usize, out: &mut [Role]) {
    match top[k].kind {
        Kind::Owned(_) => {}
        Kind::Leaf => out[k] = Role::Group,
        Kind::Split(l, r) => {
            if top[k].count as usize <= super::GROUP_SIZE {
                out[k] = Role::Group;
                mark_members(top, l, out);
                mark_members(top, r, out);
            } else {
                mark_groups(top, l, out);
                mark_groups(top, r, out);
            }
        }
    }
}

fn mark_members(top: &[Top], k: usize, out: &mut [Role]) {
    out[k] = Role::Member;
    if let Kind::Split(l, r) = top[k].kind {
        mark_members(top, l, out);
        mark_members(top, r, out);
    }
}

/// What a top node is to the target groups.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    /// Above them, or a subtree of this rank's that holds its own groups.
    Above,
    /// A target group that straddles ranks.
    Group,
    /// Within one.
    Member,
}

/// Whether a node beyond which lie `n`'s particles, with moments `mom`, is open to walker
/// `w`: some group inside it may open the node.
fn opens<V: Vector>(params: &Solver, mom: &Moments<V>, n: &Node<V>, w: &Walker<V>) -> bool {
    if super::within_softening(params, n, &w.node) {
        return true;
    }
    // A walker of groups some with and some without a previous acceleration: the relative
    // test of those with one does not follow from the geometric test of those without.
    if matches!(params.opening, Opening::Relative { .. }) && w.a_min == 0.0 && w.a_max > 0.0 {
        return true;
    }
    !accept(params, mom, &w.node, w.a_min)
}

fn sent<V: Vector>(n: &Node<V>, mom: Moments<V>, kind: u32) -> Sent<V> {
    Sent {
        hmax: n.hmax,
        kind,
        ..sent_box(n.lo, n.hi, mom)
    }
}

fn sent_box<V: Vector>(lo: V, hi: V, mom: Moments<V>) -> Sent<V> {
    Sent {
        lo,
        hi,
        hmax: 0.0,
        mom,
        kind: CLOSED,
        first: 0,
        count: 0,
    }
}

fn particle<V: Vector>(src: Sources<V>, i: usize) -> Particle<V> {
    Particle {
        index: i as u64,
        x: src.x[i],
        m: src.m[i],
        h: src.h[i],
        hmax_of: 0.0,
    }
}

/// The tree a rank walks, and its sources in the global order.
struct Held<V: Vector> {
    tree: Tree<V>,
    moments: Vec<Moments<V>>,
    x: Vec<V>,
    m: Vec<f64>,
    h: Vec<f64>,
    /// Where this rank's own particles start among the sources.
    own_offset: usize,
    /// By top node: its index in the held tree.
    top_at: Vec<u32>,
}

/// The range of a node no walker of this rank's opens: it has no particles here.
const NOT_HELD: u32 = u32::MAX;

impl<V: Vector> Held<V> {
    /// Append a node without children; its index.
    fn push(&mut self, s: &Sent<V>) -> u32 {
        self.tree.nodes.push(Node {
            lo: s.lo,
            hi: s.hi,
            start: NOT_HELD,
            end: NOT_HELD,
            left: LEAF,
            right: LEAF,
            hmax: s.hmax,
        });
        self.moments.push(s.mom);
        (self.tree.nodes.len() - 1) as u32
    }

    fn link(&mut self, at: u32, left: u32, right: u32) {
        let n = &mut self.tree.nodes[at as usize];
        (n.left, n.right) = (left, right);
    }

    fn range(&mut self, at: u32, r: Range<u32>) {
        let n = &mut self.tree.nodes[at as usize];
        (n.start, n.end) = (r.start, r.end);
    }

    /// Append this rank's subtree `s`; the index of its root.
    fn subtree(&mut self, s: &Subtree<V>) -> u32 {
        let base = self.tree.nodes.len() as u32;
        let first = (self.own_offset + s.offset) as u32;
        self.tree.nodes.extend(s.tree.nodes.iter().map(|n| {
            let child = |c: u32| if c == LEAF { LEAF } else { base + c };
            Node {
                start: first + n.start,
                end: first + n.end,
                left: child(n.left),
                right: child(n.right),
                ..*n
            }
        }));
        self.moments.extend_from_slice(&s.moments);
        base
    }

    /// Append the next received node (in pre-order) and what follows of it, its particles
    /// held at `place(index on their rank)`; the node's index.
    fn received(
        &mut self,
        nodes: &mut std::slice::Iter<Sent<V>>,
        place: &impl Fn(u64) -> u32,
    ) -> u32 {
        let s = *nodes.next().expect("every subtree's root is sent");
        let at = self.push(&s);
        match s.kind {
            OPEN_LEAF => {
                let start = place(s.first as u64);
                self.range(at, start..start + s.count);
            }
            OPEN => {
                let l = self.received(nodes, place);
                let r = self.received(nodes, place);
                self.link(at, l, r);
            }
            _ => {}
        }
        at
    }
}

/// Nodes and particles as they travel.
type Pieces<V> = (Vec<Sent<V>>, Vec<Particle<V>>);

/// The nodes and particles of two [`push_section`]s (none in no bytes).
fn pieces<V: Vector>(bytes: &[std::mem::MaybeUninit<u8>]) -> Pieces<V> {
    if bytes.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let (nodes, rest) = read_section(bytes);
    (nodes, read_section(rest).0)
}

/// Append `values` with their count ahead.
pub(super) fn push_section<T: Copy>(out: &mut Bytes, values: &[T]) {
    push_values(out, &[values.len() as u64]);
    push_values(out, values);
}

/// The values of a [`push_section`], and the bytes after it.
pub(super) fn read_section<T: Copy>(
    bytes: &[std::mem::MaybeUninit<u8>],
) -> (Vec<T>, &[std::mem::MaybeUninit<u8>]) {
    let n = crate::ranks::value_at::<u64>(bytes, 0) as usize;
    let end = 8 + n * std::mem::size_of::<T>();
    (read_values(&bytes[8..end]), &bytes[end..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gravity::tests::{lcg, uniform_ball, uniform_disk};
    use crate::gravity::{Softening, accelerations_of};
    use crate::testing::on_ranks;
    use glam::{DVec2, DVec3};

    /// Particles in one process's order: sorted by key over their bounds, with their tree.
    struct Case<V: Vector> {
        keys: Vec<u64>,
        x: Vec<V>,
        m: Vec<f64>,
        h: Vec<f64>,
        tree: Tree<V>,
        moments: Vec<Moments<V>>,
    }

    fn case<V: Vector>(raw: &[V], s: &mut u64) -> Case<V> {
        let ids: Vec<u64> = (0..raw.len() as u64).collect();
        let (order, keys) = Tree::global_order(raw, &ids, bounds(raw));
        let x: Vec<V> = order.iter().map(|&i| raw[i as usize]).collect();
        let m: Vec<f64> = x.iter().map(|_| 0.5 + lcg(s)).collect();
        let h: Vec<f64> = x.iter().map(|_| 0.01 + 0.04 * lcg(s)).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        // The `hmax` of an earlier `h`, as the density's solve leaves the tree's.
        let earlier: Vec<f64> = h.iter().map(|h| h * (0.8 + 0.4 * lcg(s))).collect();
        tree.update_hmax(&earlier);
        let moments = multipole::moments(&tree, &x, &m);
        Case {
            keys,
            x,
            m,
            h,
            tree,
            moments,
        }
    }

    /// Every particle's field on `cuts.len() + 1` ranks, owning the order's pieces between
    /// the cuts, against one process's, to the bit.
    fn same_bits<V: Vector>(
        c: &Case<V>,
        cuts: &[usize],
        params: &Solver,
        a_old: &[f64],
        active: Option<&[bool]>,
    ) {
        let src = Sources {
            x: &c.x,
            m: &c.m,
            h: &c.h,
        };
        let (a, phi, stats) = accelerations_of(&c.tree, &c.moments, src, params, a_old, active);
        let mut edges = vec![0];
        edges.extend_from_slice(cuts);
        edges.push(c.x.len());
        let got = on_ranks(edges.len() - 1, |r, ranks| {
            let piece = edges[r]..edges[r + 1];
            let own = Own {
                keys: &c.keys[piece.clone()],
                src: Sources {
                    x: &c.x[piece.clone()],
                    m: &c.m[piece.clone()],
                    h: &c.h[piece.clone()],
                },
                hmax_of: &c.tree.hmax_of[piece.clone()],
                a_old: if a_old.is_empty() {
                    &[]
                } else {
                    &a_old[piece.clone()]
                },
                active: active.map(|a| &a[piece.clone()]),
            };
            accelerations(&ranks, own, c.tree.leaf_size, params)
        });
        let (mut nodes, mut pairs) = (0, 0);
        for (r, (ra, rphi, s, _)) in got.iter().enumerate() {
            for (k, i) in (edges[r]..edges[r + 1]).enumerate() {
                assert_eq!(ra[k], a[i], "a of particle {i} on rank {r} of {cuts:?}");
                assert_eq!(rphi[k].to_bits(), phi[i].to_bits(), "phi of {i}");
            }
            nodes += s.nodes;
            pairs += s.pairs;
        }
        assert_eq!((nodes, pairs), (stats.nodes, stats.pairs));
    }

    fn solver(opening: Opening, softening: Softening) -> Solver {
        Solver {
            g: 1.5,
            opening,
            quadrupole: true,
            softening,
        }
    }

    fn check<V: Vector>(c: &Case<V>, s: &mut u64) {
        let n = c.x.len();
        let a_old: Vec<f64> = (0..n).map(|_| 0.1 + lcg(s)).collect();
        let active: Vec<bool> = (0..n).map(|_| lcg(s) < 0.2).collect();
        let geometric = Opening::Geometric { theta: 0.6 };
        let relative = Opening::Relative { alpha: 0.0025 };
        let fmm = Opening::Fmm {
            alpha: 0.001,
            theta: 0.7,
        };
        for cuts in [vec![n / 2], vec![7, n / 3, n - 5], vec![1, 2, n / 2 + 13]] {
            same_bits(c, &cuts, &solver(geometric, Softening::Adaptive), &[], None);
            same_bits(
                c,
                &cuts,
                &solver(relative, Softening::Fixed(0.02)),
                &a_old,
                None,
            );
            let zero = vec![0.0; n];
            same_bits(
                c,
                &cuts,
                &solver(relative, Softening::Adaptive),
                &zero,
                None,
            );
            same_bits(
                c,
                &cuts,
                &solver(relative, Softening::Adaptive),
                &a_old,
                Some(&active),
            );
            same_bits(c, &cuts, &solver(fmm, Softening::Adaptive), &[], None);
            same_bits(c, &cuts, &solver(fmm, Softening::Fixed(0.02)), &a_old, None);
            same_bits(
                c,
                &cuts,
                &solver(fmm, Softening::Adaptive),
                &a_old,
                Some(&active),
            );
        }
    }

    #[test]
    fn on_any_ranks_the_walk_gives_one_process_bits_in_3d() {
        let mut s = 11;
        let mut raw = uniform_ball(3000, &mut s);
        // A tight clump and coincident particles, whose equal keys make an unsplit leaf.
        raw.extend((0..200).map(|_| DVec3::new(0.3, 0.2, 0.1) + uniform_ball(1, &mut s)[0] * 1e-3));
        raw.extend(std::iter::repeat_n(DVec3::new(-0.5, 0.1, 0.2), 20));
        let c = case(&raw, &mut s);
        check(&c, &mut s);
    }

    #[test]
    fn on_any_ranks_the_walk_gives_one_process_bits_in_2d() {
        let mut s = 5;
        let mut raw = uniform_disk(4000, &mut s);
        raw.extend(std::iter::repeat_n(DVec2::new(0.1, -0.3), 12));
        let c = case(&raw, &mut s);
        check(&c, &mut s);
    }
}
