//! The fast multipole method on several ranks ([`crate::ranks`]): every particle's field with
//! the bits one process gives it.
//!
//! The ranks share one process's tree as the walk does ([`crate::gravity::shared`]): its top,
//! the nodes that straddle ranks, held by every rank, and below it the subtrees each rank
//! builds over its own particles. The dual walk of one process lists every interaction in
//! one order; a rank's local expansions and particles take terms only from the pairs in
//! which one end holds some of its particles, and every ancestor pair of such a pair has an
//! end that holds them too. So each rank walks from the root as one process does, leaving
//! out the pairs of which neither end holds its particles: what it lists is one process's
//! list with the others' pairs taken out, in the same order, and every sum it makes adds the
//! same terms in the same order.
//!
//! What a rank's walk reads of the others' subtrees it finds as it goes. It starts with the
//! top, each node's expansion (the roots' from their ranks, the rest by P2M and M2M as one
//! process forms them) and the straddling leaves' particles; where it would split a node of
//! which it holds no children, or sum a leaf whose particles it does not hold, it leaves the
//! pair for later and asks the node's rank. The rank sends the node's subtree [`DEPTH`]
//! levels down (the multipole leaves' children never), or the node's particles; the pairs
//! left go on from there, until no rank lacks anything (one collective exchange a round).
//! Then the rank walks afresh from the root over all it holds, so that its lists come in one
//! process's order, and sums its particles' fields.
//!
//! A pair of nodes is counted in the interactions by the lowest rank holding particles of
//! either: the ranks' counts add up to one process's.

use super::{Cell, Cells, Held, LEAF_SIZE, Lists, Walk, cells, field, is_leaf, leaf_cell};
use super::{parent_cell, stats};
use crate::dim::Vector;
use crate::gravity::shared::{
    Imported, Kind, Own, SharedField, SharedTree, push_section, read_section, with_first_pass,
};
use crate::gravity::{FIRST_THETA, Solver, Sources, WalkStats, smallest};
use crate::ranks::{Bytes, Ranks};
use crate::tree::{LEAF, Node, Tree};
use std::borrow::Cow;
use std::collections::HashMap;

/// A node asked for is sent with its subtree this many levels down.
const DEPTH: usize = 3;

/// A node as it travels from the rank that owns it: which of its subtrees it lies in (by top
/// node) and where, its parent there, and what the walk reads of it. Its `node`'s particle
/// range is in the global order; its children are indices in the same subtree.
#[derive(Clone, Copy, Debug)]
struct Sent<V: Vector> {
    top: u32,
    at: u32,
    parent: u32,
    node: Node<V>,
    cell: Cell,
    a_min: f64,
    live: u32,
    leaf: u32,
}

/// A particle as it travels: its index in the global order and what the sums read.
#[derive(Clone, Copy, Debug)]
struct Piece<V: Vector> {
    index: u64,
    x: V,
    m: f64,
    h: f64,
}

/// A node asked of its rank: by top node and place in that subtree, its children (`0`) or
/// particles (`1`).
type Ask = [u32; 3];

/// Where a held node comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Origin {
    Top,
    Mine,
    /// A node of another rank's subtree: the rank, the top node and the place in it.
    Remote(u32, u32, u32),
}

/// The field of this rank's particles by the FMM with `(theta, alpha)` over every rank's
/// particles, as [`super::accelerations`] gives them in one process (a collective
/// operation). Inactive particles' rows are zero.
pub fn accelerations<V: Vector>(
    ranks: &Ranks,
    own: Own<V>,
    leaf_size: usize,
    params: &Solver,
    (theta, alpha): (f64, f64),
) -> SharedField<V> {
    let shared = SharedTree::new(ranks, own, leaf_size);
    let base = Base::new(ranks, own, &shared);
    with_first_pass(
        ranks,
        own.a_old,
        || base.field(ranks, own, &shared, params, (FIRST_THETA, 0.0), &[]),
        |a| base.field(ranks, own, &shared, params, (theta, alpha), a),
    )
}

/// What the passes share: where the ranks' particles start in the global order, and the
/// expansions of this rank's subtrees and of the top.
struct Base {
    first: Vec<u64>,
    /// By top node: this rank's subtree's expansions and multipole leaves, where it owns the
    /// node.
    mine: Vec<Option<(Cells, Vec<bool>)>>,
    /// By top node: its expansion, its first particle in the global order, and whether it is
    /// a multipole leaf.
    top: Vec<(Cell, u64, bool)>,
}

impl Base {
    fn new<V: Vector>(ranks: &Ranks, own: Own<V>, shared: &SharedTree<V>) -> Self {
        let counts = ranks.gather_one(own.keys.len() as u64);
        let mut first = vec![0];
        for c in counts {
            first.push(first.last().copied().unwrap_or(0) + c);
        }
        let mine: Vec<Option<(Cells, Vec<bool>)>> = shared
            .subtrees
            .iter()
            .zip(&shared.top)
            .map(|(s, t)| {
                s.as_ref().map(|s| {
                    let n = s.tree.nodes.len();
                    let r = t.mine.clone();
                    let src = Sources {
                        x: &own.src.x[r.clone()],
                        m: &own.src.m[r.clone()],
                        h: &own.src.h[r],
                    };
                    let leaf = (0..n).map(|j| is_leaf(&s.tree, j)).collect();
                    (cells(&s.tree, src), leaf)
                })
            })
            .collect();
        let roots: Vec<(Cell, u32)> = mine
            .iter()
            .flatten()
            .map(|(c, leaf)| (c.get(0), leaf[0] as u32))
            .collect();
        // The roots arrive in the top's order.
        let every = ranks.gather(&roots);
        let mut next = vec![0; ranks.size()];
        let top_of = &shared.top;
        let mut start = vec![0u64; top_of.len()];
        let mut root = vec![None; top_of.len()];
        for (k, t) in top_of.iter().enumerate() {
            match t.kind {
                Kind::Split(l, r) => {
                    start[l] = start[k];
                    start[r] = start[k] + top_of[l].count;
                }
                Kind::Owned(r) => {
                    root[k] = Some(every[r][next[r]]);
                    next[r] += 1;
                }
                Kind::Leaf => {}
            }
        }
        let mut top: Vec<Option<(Cell, u64, bool)>> = vec![None; top_of.len()];
        let mut leaf = shared.straddling.len();
        for (k, t) in top_of.iter().enumerate().rev() {
            let s = &shared.summits[k];
            let bounds = (s.lo, s.hi);
            top[k] = Some(match t.kind {
                Kind::Owned(_) => {
                    let (cell, leaf) = root[k].expect("a root");
                    (cell, start[k], leaf != 0)
                }
                Kind::Leaf => {
                    leaf -= 1;
                    let p: Vec<_> = shared.straddling[leaf].iter().flatten().collect();
                    let x: Vec<V> = p.iter().map(|p| p.x).collect();
                    let m: Vec<f64> = p.iter().map(|p| p.m).collect();
                    (leaf_cell(&x, &m, bounds), start[k], true)
                }
                Kind::Split(l, r) => {
                    let (l, r) = (top[l].expect("a child").0, top[r].expect("a child").0);
                    let small = t.count as usize <= LEAF_SIZE;
                    (parent_cell(&l, &r, bounds), start[k], small)
                }
            });
        }
        Base {
            first,
            mine,
            top: top.into_iter().map(|t| t.expect("a top node")).collect(),
        }
    }

    /// One evaluation with `(theta, alpha)` and this rank's previous accelerations `a_old`
    /// (empty for none).
    fn field<V: Vector>(
        &self,
        ranks: &Ranks,
        own: Own<V>,
        shared: &SharedTree<V>,
        params: &Solver,
        opening: (f64, f64),
        a_old: &[f64],
    ) -> SharedField<V> {
        let n = own.keys.len();
        if shared.top.is_empty() {
            let none = (WalkStats::default(), Imported::default());
            return (vec![V::ZERO; n], vec![0.0; n], none.0, none.1);
        }
        let mut held = Holding::new(ranks, own, shared, self, a_old);
        let mut bytes = 0;
        let mut lists = Lists::default();
        held.walk(params, opening).own(0, &mut lists);
        loop {
            let asks = held.asks(ranks.size(), &lists.needs);
            if !ranks.any(asks.iter().any(|a| !a.is_empty())) {
                break;
            }
            let out = asks
                .iter()
                .map(|a| {
                    let mut b = Bytes::new();
                    push_section(&mut b, a);
                    b
                })
                .collect();
            let asked = ranks.0.all_to_all(out);
            let answers = asked
                .iter()
                .map(|b| self.answer(ranks.rank(), own, shared, &held, &read_section(b).0))
                .collect();
            let received = ranks.0.all_to_all(answers);
            bytes += received.iter().map(|b| b.len() as u64).sum::<u64>();
            for (r, b) in received.iter().enumerate() {
                held.take(r as u32, b);
            }
            let pending = std::mem::take(&mut lists.deferred);
            lists = Lists::default();
            let walk = held.walk(params, opening);
            for (a, b) in pending {
                if a == b {
                    walk.own(a as usize, &mut lists);
                } else {
                    walk.mutual(a as usize, b as usize, &mut lists);
                }
            }
        }
        let mut lists = Lists::default();
        let walk = held.walk(params, opening);
        walk.own(0, &mut lists);
        assert!(
            lists.needs.is_empty(),
            "the FMM on ranks lacks {} nodes",
            lists.needs.len()
        );
        let me = ranks.rank() as u64;
        let rank_of = |k: u32| {
            let start = held.tree.nodes[k as usize].start as u64;
            self.first.partition_point(|&f| f <= start) as u64 - 1
        };
        let stats = stats(&held.tree, &walk.live, &lists, |a, b| {
            rank_of(a).min(rank_of(b)) == me
        });
        let (a, phi, imported) = held.sums(self, params, &mut lists, own, ranks.rank());
        (a, phi, stats, Imported { bytes, ..imported })
    }

    /// What this rank sends for `asks`: the nodes asked for with their subtrees [`DEPTH`]
    /// levels down, and the particles asked for.
    fn answer<V: Vector>(
        &self,
        me: usize,
        own: Own<V>,
        shared: &SharedTree<V>,
        held: &Holding<V>,
        asks: &[Ask],
    ) -> Bytes {
        let first = self.first[me];
        let mut nodes: Vec<Sent<V>> = Vec::new();
        let mut heads: Vec<[u32; 3]> = Vec::new();
        let mut pieces: Vec<Piece<V>> = Vec::new();
        for &[k, at, what] in asks {
            let s = shared.subtrees[k as usize]
                .as_ref()
                .expect("a subtree of this rank");
            let (cells, leaf) = self.mine[k as usize].as_ref().expect("its expansions");
            let root = held.roots[k as usize] as usize;
            let nodes_of = &s.tree.nodes;
            if what == 1 {
                let n = &nodes_of[at as usize];
                let r = s.offset + n.start as usize..s.offset + n.end as usize;
                heads.push([k, at, r.len() as u32]);
                pieces.extend(r.map(|i| Piece {
                    index: first + i as u64,
                    x: own.src.x[i],
                    m: own.src.m[i],
                    h: own.src.h[i],
                }));
                continue;
            }
            let mut stack = vec![(at, 0, at)];
            while let Some((j, depth, parent)) = stack.pop() {
                let n = &nodes_of[j as usize];
                if j != at {
                    let r = s.offset + n.start as usize..s.offset + n.end as usize;
                    nodes.push(Sent {
                        top: k,
                        at: j,
                        parent,
                        node: Node {
                            start: (first + r.start as u64) as u32,
                            end: (first + r.end as u64) as u32,
                            ..*n
                        },
                        cell: cells.get(j as usize),
                        a_min: held.a_min[root + j as usize],
                        live: held.live[root + j as usize],
                        leaf: leaf[j as usize] as u32,
                    });
                }
                if depth < DEPTH && !leaf[j as usize] {
                    stack.push((n.right, depth + 1, j));
                    stack.push((n.left, depth + 1, j));
                }
            }
        }
        let mut bytes = Bytes::new();
        push_section(&mut bytes, &nodes);
        push_section(&mut bytes, &heads);
        push_section(&mut bytes, &pieces);
        bytes
    }
}

/// What a rank holds of one process's tree: the nodes in the order they came, parents
/// before children, their particle ranges in the global order, and what the walk reads of
/// each.
struct Holding<V: Vector> {
    tree: Tree<V>,
    cells: Cells,
    a_min: Vec<f64>,
    live: Vec<u32>,
    parent: Vec<u32>,
    mine: Vec<bool>,
    leaf: Vec<bool>,
    parts: Vec<bool>,
    origin: Vec<Origin>,
    /// The held nodes of the others' subtrees, by rank, top node and place.
    remote: HashMap<(u32, u32, u32), u32>,
    /// The others' particles held.
    pieces: Vec<Piece<V>>,
    /// The top nodes that split, parents before children.
    splits: Vec<u32>,
    /// By top node: the held index of this rank's subtree there, its nodes in order from it.
    roots: Vec<u32>,
}

/// What [`Holding::new`] lays the top and this rank's subtrees out from.
struct Place<'a, V: Vector> {
    shared: &'a SharedTree<V>,
    base: &'a Base,
    own: Own<'a, V>,
    a_old: &'a [f64],
    me: usize,
    /// By top node: the smallest `|a_old|` and the live particles, over the ranks.
    top_stats: Vec<(f64, u32)>,
}

impl<V: Vector> Place<'_, V> {
    /// Append top node `k` and what this rank holds below it; its held index.
    fn top(&self, k: usize, held: &mut Holding<V>) -> u32 {
        let t = &self.shared.top[k];
        let (cell, start, leaf) = self.base.top[k];
        let s = &self.shared.summits[k];
        let node = Node {
            lo: s.lo,
            hi: s.hi,
            hmax: s.hmax,
            start: start as u32,
            end: (start + t.count) as u32,
            left: LEAF,
            right: LEAF,
        };
        let (lo, hi) = (self.base.first[self.me], self.base.first[self.me + 1]);
        let overlaps = start < hi && start + t.count > lo;
        let at = match t.kind {
            Kind::Owned(r) if r == self.me => return self.subtree(k, held),
            Kind::Owned(r) => {
                let origin = Origin::Remote(r as u32, k as u32, 0);
                let at = held.push(node, &cell, self.top_stats[k], origin);
                held.remote.insert((r as u32, k as u32, 0), at);
                at
            }
            Kind::Leaf => {
                let at = held.push(node, &cell, self.top_stats[k], Origin::Top);
                held.parts[at as usize] = true;
                at
            }
            Kind::Split(l, r) => {
                let at = held.push(node, &cell, self.top_stats[k], Origin::Top);
                held.splits.push(at);
                let (l, r) = (self.top(l, held), self.top(r, held));
                held.link(at, l, r);
                at
            }
        };
        held.leaf[at as usize] = leaf;
        held.mine[at as usize] = overlaps;
        at
    }

    /// Append this rank's subtree at top node `k`; its root's held index.
    fn subtree(&self, k: usize, held: &mut Holding<V>) -> u32 {
        let s = self.shared.subtrees[k]
            .as_ref()
            .expect("this rank's subtree");
        let (cells, leaf) = self.base.mine[k].as_ref().expect("its expansions");
        let first = self.base.first[self.me] + s.offset as u64;
        let wanted = |i: usize| self.own.active.is_none_or(|a| a[i]);
        let off = s.offset;
        let a_min = s.tree.fold_up(
            f64::INFINITY,
            |r| smallest(self.a_old, off + r.start..off + r.end),
            f64::min,
        );
        let live = s.tree.fold_up(
            0,
            |r| (off + r.start..off + r.end).filter(|&i| wanted(i)).count() as u32,
            |x, y| x + y,
        );
        let base = held.tree.nodes.len() as u32;
        held.roots[k] = base;
        for (j, n) in s.tree.nodes.iter().enumerate() {
            let node = Node {
                start: (first + n.start as u64) as u32,
                end: (first + n.end as u64) as u32,
                ..*n
            };
            let at = held.push(node, &cells.get(j), (a_min[j], live[j]), Origin::Mine);
            held.leaf[at as usize] = leaf[j];
            held.mine[at as usize] = true;
            held.parts[at as usize] = true;
        }
        for (j, n) in s.tree.nodes.iter().enumerate() {
            if !n.is_leaf() {
                held.link(base + j as u32, base + n.left, base + n.right);
            }
        }
        base
    }
}

impl<V: Vector> Holding<V> {
    fn new(ranks: &Ranks, own: Own<V>, shared: &SharedTree<V>, base: &Base, a_old: &[f64]) -> Self {
        let me = ranks.rank();
        let wanted = |i: usize| own.active.is_none_or(|a| a[i]);
        let mine: Vec<(f64, u64)> = shared
            .top
            .iter()
            .map(|t| {
                let live = t.mine.clone().filter(|&i| wanted(i)).count() as u64;
                (smallest(a_old, t.mine.clone()), live)
            })
            .collect();
        let every = ranks.gather(&mine);
        let top_stats: Vec<(f64, u32)> = (0..shared.top.len())
            .map(|k| {
                every.iter().fold((f64::INFINITY, 0), |(a, l), r| {
                    (a.min(r[k].0), l + r[k].1 as u32)
                })
            })
            .collect();
        let mut held = Holding {
            tree: Tree::default(),
            cells: Cells::with_len(0),
            a_min: Vec::new(),
            live: Vec::new(),
            parent: Vec::new(),
            mine: Vec::new(),
            leaf: Vec::new(),
            parts: Vec::new(),
            origin: Vec::new(),
            remote: HashMap::new(),
            pieces: Vec::new(),
            splits: Vec::new(),
            roots: vec![0; shared.top.len()],
        };
        for leaf in &shared.straddling {
            for (r, parts) in leaf.iter().enumerate().filter(|&(r, _)| r != me) {
                held.pieces.extend(parts.iter().map(|p| Piece {
                    index: base.first[r] + p.index,
                    x: p.x,
                    m: p.m,
                    h: p.h,
                }));
            }
        }
        let place = Place {
            shared,
            base,
            own,
            a_old,
            me,
            top_stats,
        };
        place.top(0, &mut held);
        held.top_parts();
        held
    }

    fn push(
        &mut self,
        node: Node<V>,
        cell: &Cell,
        (a_min, live): (f64, u32),
        origin: Origin,
    ) -> u32 {
        let at = self.tree.nodes.len() as u32;
        self.tree.nodes.push(Node {
            left: LEAF,
            right: LEAF,
            ..node
        });
        self.cells.push(cell);
        self.a_min.push(a_min);
        self.live.push(live);
        self.parent.push(at);
        self.mine.push(false);
        self.leaf.push(false);
        self.parts.push(false);
        self.origin.push(origin);
        at
    }

    fn link(&mut self, at: u32, left: u32, right: u32) {
        let n = &mut self.tree.nodes[at as usize];
        (n.left, n.right) = (left, right);
        self.parent[left as usize] = at;
        self.parent[right as usize] = at;
    }

    /// A top node that splits holds all its particles where both its children do.
    fn top_parts(&mut self) {
        for &k in self.splits.iter().rev() {
            let n = self.tree.nodes[k as usize];
            self.parts[k as usize] = self.parts[n.left as usize] && self.parts[n.right as usize];
        }
    }

    fn walk<'a>(&'a self, params: &'a Solver, (theta, alpha): (f64, f64)) -> Walk<'a, V, Held<'a>> {
        Walk {
            tree: &self.tree,
            params,
            cells: &self.cells,
            theta,
            alpha,
            a_min: Cow::Borrowed(&self.a_min),
            live: Cow::Borrowed(&self.live),
            parent: Cow::Borrowed(&self.parent),
            held: Held {
                mine: &self.mine,
                leaf: &self.leaf,
                parts: &self.parts,
            },
        }
    }

    /// What to ask of each rank for what the walk `needs`: a node's children of its rank,
    /// a node's particles of the ranks whose subtrees below it lack them.
    fn asks(&self, ranks: usize, needs: &[(u32, bool)]) -> Vec<Vec<Ask>> {
        let mut out: Vec<Vec<Ask>> = vec![Vec::new(); ranks];
        for &(k, particles) in needs {
            let mut stack = vec![k];
            while let Some(k) = stack.pop() {
                if particles && self.parts[k as usize] {
                    continue;
                }
                match self.origin[k as usize] {
                    Origin::Remote(r, t, at) => out[r as usize].push([t, at, particles as u32]),
                    _ => {
                        let n = &self.tree.nodes[k as usize];
                        stack.push(n.left);
                        stack.push(n.right);
                    }
                }
            }
        }
        for a in &mut out {
            a.sort_unstable();
            a.dedup();
        }
        out
    }

    /// Take in what `rank` sent: subtrees below nodes held without children, and particles.
    fn take(&mut self, rank: u32, bytes: &Bytes) {
        if bytes.is_empty() {
            return;
        }
        let (nodes, rest): (Vec<Sent<V>>, _) = read_section(bytes);
        let (heads, rest): (Vec<[u32; 3]>, _) = read_section(rest);
        let pieces: Vec<Piece<V>> = read_section(rest).0;
        // In pre-order: a node's left child comes before its right one.
        let mut children: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        for s in &nodes {
            let origin = Origin::Remote(rank, s.top, s.at);
            let at = self.push(s.node, &s.cell, (s.a_min, s.live), origin);
            self.leaf[at as usize] = s.leaf != 0;
            self.remote.insert((rank, s.top, s.at), at);
            children.entry((s.top, s.parent)).or_default().push(at);
        }
        for ((top, parent), c) in children {
            let p = self.remote[&(rank, top, parent)];
            self.link(p, c[0], c[1]);
        }
        let mut k = 0;
        for [t, at, count] in heads {
            self.pieces
                .extend_from_slice(&pieces[k..k + count as usize]);
            k += count as usize;
            self.parts[self.remote[&(rank, t, at)] as usize] = true;
        }
        // Parents come before their children: a node whose particles are held has its
        // children's.
        for j in 0..self.tree.nodes.len() {
            let n = self.tree.nodes[j];
            if self.parts[j] && !n.is_leaf() {
                self.parts[n.left as usize] = true;
                self.parts[n.right as usize] = true;
            }
        }
        self.top_parts();
    }

    /// The field of this rank's particles from the walk's `lists`, and what it took of the
    /// others' (the bytes not counted).
    fn sums(
        &self,
        base: &Base,
        params: &Solver,
        lists: &mut Lists,
        own: Own<V>,
        me: usize,
    ) -> (Vec<V>, Vec<f64>, Imported) {
        let mut pieces = self.pieces.clone();
        pieces.sort_by_key(|p| p.index);
        pieces.dedup_by_key(|p| p.index);
        let n = own.keys.len();
        let split = pieces.partition_point(|p| p.index < base.first[me]);
        let others = pieces.len() as u64;
        let (first, rest) = pieces.split_at(split);
        let index: Vec<u64> = first
            .iter()
            .map(|p| p.index)
            .chain(base.first[me]..base.first[me + 1])
            .chain(rest.iter().map(|p| p.index))
            .collect();
        let pick = |f: fn(&Piece<V>) -> f64, mine: &[f64]| -> Vec<f64> {
            first
                .iter()
                .map(f)
                .chain(mine.iter().copied())
                .chain(rest.iter().map(f))
                .collect()
        };
        let x: Vec<V> = first
            .iter()
            .map(|p| p.x)
            .chain(own.src.x.iter().copied())
            .chain(rest.iter().map(|p| p.x))
            .collect();
        let (m, h) = (pick(|p| p.m, own.src.m), pick(|p| p.h, own.src.h));
        let mut tree = self.tree.clone();
        for (node, &held) in tree.nodes.iter_mut().zip(&self.parts) {
            let at = |g: u32| index.partition_point(|&i| i < g as u64) as u32;
            (node.start, node.end) = if held {
                (at(node.start), at(node.end))
            } else {
                (0, 0)
            };
        }
        let wanted =
            |i: usize| (split..split + n).contains(&i) && own.active.is_none_or(|a| a[i - split]);
        let down = |k: usize| self.mine[k] && !self.leaf[k];
        let src = Sources {
            x: &x,
            m: &m,
            h: &h,
        };
        let (a, phi) = field(&self.cells, &tree, src, params, lists, &wanted, &down);
        let nodes = self
            .origin
            .iter()
            .filter(|o| matches!(o, Origin::Remote(..)))
            .count() as u64;
        (
            a[split..split + n].to_vec(),
            phi[split..split + n].to_vec(),
            Imported {
                nodes,
                particles: others,
                bytes: 0,
            },
        )
    }
}
