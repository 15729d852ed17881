//! Self-gravity by the symmetric fast multipole method (Dehnen 2000, 2002: falcON's
//! dual tree walk), on the neighbour-search tree, with Cartesian expansions to total order
//! [`ORDER`] ([`super::expansion`]).
//!
//! Every node gets the multipole of its particles about its centre of mass `z` and the
//! radius `r` of the ball about `z` that holds them. One walk over pairs of nodes, starting
//! from the root with itself, decides each interaction once:
//!
//! * two nodes with no pair within softening reach, `r_A + r_B < theta |z_A - z_B|` and,
//!   on both ends, the truncation `G M_B rho^p / (R - rho)^(p+2)`, `rho = r_A + r_B`, `p` =
//!   [`ORDER`] (the order of the force's first missing term), within `alpha |a_old|` of the
//!   end's smallest previous acceleration (a relative criterion after Dehnen 2002), interact
//!   through their expansions: one `D_n(z_A - z_B)` gives both local expansions (the
//!   symmetric M2L);
//! * with `alpha > 0`, each end's local expansion must also converge over its own particles
//!   against the mass around the other end: `G M_B* r_A^p / (R - rho)^(p+2)` within
//!   `COHERENT_SHARE` `alpha |a_old|`, with `B*` the smallest node over `B` as large as
//!   `A` (`Walk::coherent`). A leaf that fails only this takes `B` particle by particle:
//!   each particle is a cell of radius 0 in a symmetric M2L with `B`, accepted when `B` is
//!   within `theta` and the tolerance from every particle;
//! * two leaves (or a leaf with itself) are summed pair by pair with the softened kernel;
//! * otherwise the node with the larger `r` is split (a node with itself: its two children
//!   with themselves and with each other).
//!
//! The walk only lists the interactions (the halves of large nodes in parallel, appended in
//! order). The M2Ls then run [`LANES`] at a time in vector registers and in parallel, their
//! terms added in list order (a leaf's particles with a node: `LANES` particles at a time);
//! the local expansions are carried down the tree (L2L) and evaluated at the particles
//! (L2P). Each listed pair of leaves is summed once for both
//! ([`super::lanes::mutual_field`]: every pair of particles evaluated once, `i`'s pull on
//! `j` the negative of `j`'s on `i`), the pairs grouped by their first leaf, the groups in
//! parallel and their terms added in list order. The result does not depend on the thread
//! count. The cost is `O(N)`: the number of interactions per particle does not grow with
//! `N`. Nodes of at most [`LEAF_SIZE`] particles are the multipole tree's leaves.
//!
//! The forces between two nodes, or a particle and a node, are equal and opposite to
//! round-off (the same truncation on both ends, expansions about the centres of mass), and
//! the pairs' to the bit, so the total momentum is conserved to round-off as well (Dehnen
//! 2002). With individual time steps only interactions that reach an active particle are
//! listed and evaluated.
//!
//! On several ranks [`shared`] runs the same walk, each rank listing the pairs that reach its
//! particles, to the same bits.

use super::expansion::{self, Coefficients, ORDER, TERMS};
use super::lanes::{self, padded};
use super::{Solver, Sources, WalkStats, within_softening};
use crate::dim::Vector;
use crate::lanes::{LANES, with_avx};
use crate::tree::Tree;
use rayon::prelude::*;
use std::borrow::Cow;

pub mod shared;

/// The expansion of every node.
struct Cells {
    centre: Vec<[f64; 3]>,
    radius: Vec<f64>,
    mass: Vec<f64>,
    multipole: Vec<Coefficients>,
}

fn norm(r: [f64; 3]) -> f64 {
    (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt()
}

/// One node's expansion: its multipole about its centre of mass, and the radius of the ball
/// about that centre that holds its particles.
#[derive(Clone, Copy, Debug)]
struct Cell {
    centre: [f64; 3],
    radius: f64,
    mass: f64,
    multipole: Coefficients,
}

impl Cells {
    fn with_len(n: usize) -> Self {
        Cells {
            centre: vec![[0.0; 3]; n],
            radius: vec![0.0; n],
            mass: vec![0.0; n],
            multipole: vec![[0.0; TERMS]; n],
        }
    }

    fn get(&self, k: usize) -> Cell {
        Cell {
            centre: self.centre[k],
            radius: self.radius[k],
            mass: self.mass[k],
            multipole: self.multipole[k],
        }
    }

    fn set(&mut self, k: usize, c: &Cell) {
        self.centre[k] = c.centre;
        self.radius[k] = c.radius;
        self.mass[k] = c.mass;
        self.multipole[k] = c.multipole;
    }

    fn push(&mut self, c: &Cell) {
        self.centre.push(c.centre);
        self.radius.push(c.radius);
        self.mass.push(c.mass);
        self.multipole.push(c.multipole);
    }
}

/// The expansion of a leaf's particles `x`, `m` in the box `lo..hi` (P2M).
fn leaf_cell<V: Vector>(x: &[V], m: &[f64], (lo, hi): (V, V)) -> Cell {
    let box_centre = padded((lo + hi) * 0.5);
    let mut mass = 0.0;
    let mut mx = [0.0; 3];
    for (x, &m) in x.iter().zip(m) {
        let x = padded(*x);
        mass += m;
        for a in 0..3 {
            mx[a] += m * x[a];
        }
    }
    let z = if mass > 0.0 {
        mx.map(|v| v / mass)
    } else {
        box_centre
    };
    let mut multipole = [0.0; TERMS];
    let mut radius: f64 = 0.0;
    for (x, &m) in x.iter().zip(m) {
        let x = padded(*x);
        expansion::add_point(&mut multipole, m, x, z);
        radius = radius.max(norm(expansion::sub(x, z)));
    }
    Cell {
        centre: z,
        radius,
        mass,
        multipole,
    }
}

/// The expansion of a node in the box `lo..hi` from its children's (M2M).
fn parent_cell<V: Vector>(l: &Cell, r: &Cell, (lo, hi): (V, V)) -> Cell {
    let mass = l.mass + r.mass;
    let z = if mass > 0.0 {
        std::array::from_fn(|a| (l.mass * l.centre[a] + r.mass * r.centre[a]) / mass)
    } else {
        padded((lo + hi) * 0.5)
    };
    let mut multipole = [0.0; TERMS];
    let mut radius: f64 = 0.0;
    for child in [l, r] {
        let t = expansion::sub(child.centre, z);
        expansion::add_shifted_multipole(&mut multipole, &child.multipole, t);
        radius = radius.max(norm(t) + child.radius);
    }
    // The ball about z through the box's farthest corner holds the particles too.
    let corner = padded(V::from_fn(|a| (z[a] - lo.get(a)).max(hi.get(a) - z[a])));
    Cell {
        centre: z,
        radius: radius.min(norm(corner)),
        mass,
        multipole,
    }
}

/// The multipoles of every node, children before parents (P2M at the leaves, M2M above).
fn cells<V: Vector>(tree: &Tree<V>, src: Sources<V>) -> Cells {
    let n = tree.nodes.len();
    let mut c = Cells::with_len(n);
    for k in (0..n).rev() {
        let node = &tree.nodes[k];
        let cell = if node.is_leaf() {
            let range = node.start as usize..node.end as usize;
            leaf_cell(&src.x[range.clone()], &src.m[range], (node.lo, node.hi))
        } else {
            let (l, r) = (c.get(node.left as usize), c.get(node.right as usize));
            parent_cell(&l, &r, (node.lo, node.hi))
        };
        c.set(k, &cell);
    }
    c
}

/// Nodes of the neighbour tree with at most this many particles are the multipole tree's
/// leaves: summing two of them pair by pair costs about what their M2L would.
pub const LEAF_SIZE: usize = 16;

/// Nodes of more particles than this list their halves' interactions in parallel.
const PARALLEL_NODE: usize = 4096;

/// M2Ls computed in parallel before their terms are added (about 2 MB of terms).
const M2L_STRETCH: usize = 4096;

/// The share of the tolerance `alpha` left to the coherent remainder of a local expansion
/// ([`Walk::coherent`]): remainders that add up in one direction, not at random. At 0.1 a
/// Plummer sphere's p99 meets 1e-3 with `alpha = 0.05`, for 1.1x the uniform ball's cost.
const COHERENT_SHARE: f64 = 0.1;

/// The interactions the walk decided on.
#[derive(Default)]
struct Lists {
    /// Pairs of nodes that interact through their expansions.
    far: Vec<(u32, u32)>,
    /// Pairs of leaves (a live leaf with itself, or two leaves once) summed particle by
    /// particle.
    near: Vec<(u32, u32)>,
    /// A leaf whose particles each interact with a node's expansion: the symmetric M2L of
    /// every particle (a cell of radius 0) with the node.
    points: Vec<(u32, u32)>,
    /// On several ranks, while the walk finds what it needs: the nodes whose children or
    /// particles it lacks (`true` for particles), and the pairs it left for when they come.
    needs: Vec<(u32, bool)>,
    deferred: Vec<(u32, u32)>,
}

impl Lists {
    fn append(&mut self, other: &mut Lists) {
        self.far.append(&mut other.far);
        self.near.append(&mut other.near);
        self.points.append(&mut other.points);
        self.needs.append(&mut other.needs);
        self.deferred.append(&mut other.deferred);
    }
}

/// What a rank holds of one process's tree ([`shared`]), by node: whether it holds some of
/// this rank's particles, whether it is a leaf of the multipole tree (whose children it may
/// not hold), and whether all its particles are held.
struct Held<'a> {
    mine: &'a [bool],
    leaf: &'a [bool],
    parts: &'a [bool],
}

/// What the walk holds of the tree: all of it in one process ([`Whole`]), a rank's part
/// on several ([`Held`]).
trait Holds<V: Vector>: Sync {
    /// Whether node `k` is a leaf of the multipole tree.
    fn leaf(&self, tree: &Tree<V>, k: usize) -> bool;
    /// Whether node `k` holds particles whose field this process sums.
    fn overlaps(&self, k: usize) -> bool;
    /// Whether node `k`'s particles (`particles`) or children are not held.
    fn lacks(&self, tree: &Tree<V>, k: usize, particles: bool) -> bool;
}

/// One process's tree, all of it held.
struct Whole;

impl<V: Vector> Holds<V> for Whole {
    #[inline(always)]
    fn leaf(&self, tree: &Tree<V>, k: usize) -> bool {
        is_leaf(tree, k)
    }
    #[inline(always)]
    fn overlaps(&self, _: usize) -> bool {
        true
    }
    #[inline(always)]
    fn lacks(&self, _: &Tree<V>, _: usize, _: bool) -> bool {
        false
    }
}

impl<V: Vector> Holds<V> for Held<'_> {
    fn leaf(&self, _: &Tree<V>, k: usize) -> bool {
        self.leaf[k]
    }
    fn overlaps(&self, k: usize) -> bool {
        self.mine[k]
    }
    fn lacks(&self, tree: &Tree<V>, k: usize, particles: bool) -> bool {
        if particles {
            !self.parts[k]
        } else {
            tree.nodes[k].is_leaf()
        }
    }
}

/// The acceptance test's settings, and what it reads of each node.
struct Walk<'a, V: Vector, H: Holds<V> = Whole> {
    tree: &'a Tree<V>,
    params: &'a Solver,
    cells: &'a Cells,
    theta: f64,
    alpha: f64,
    /// The smallest previous acceleration in each node (with `alpha > 0`).
    a_min: Cow<'a, [f64]>,
    /// How many active particles each node holds.
    live: Cow<'a, [u32]>,
    /// Each node's parent (the root's is itself).
    parent: Cow<'a, [u32]>,
    /// What this process holds of the tree. On several ranks the tree's nodes span the
    /// particles' indices in the global order, of which the rank holds only some.
    held: H,
}

/// What the acceptance test found for a pair of disjoint nodes.
enum Verdict {
    /// The two expansions stand for the nodes.
    Far,
    /// Within the tolerance, except that the far field's local expansion would not converge
    /// over the particles of `a` (the first) or `b` (the second), see [`Walk::coherent`].
    Spread(bool, bool),
    Open,
}

/// Each node's parent; the root's is itself.
fn parents<V: Vector>(tree: &Tree<V>) -> Vec<u32> {
    let mut parent = vec![0; tree.nodes.len()];
    for (k, node) in tree.nodes.iter().enumerate() {
        if !node.is_leaf() {
            parent[node.left as usize] = k as u32;
            parent[node.right as usize] = k as u32;
        }
    }
    parent
}

/// Whether node `k` is a leaf of the multipole tree.
fn is_leaf<V: Vector>(tree: &Tree<V>, k: usize) -> bool {
    let n = &tree.nodes[k];
    n.is_leaf() || ((n.end - n.start) as usize) <= LEAF_SIZE
}

impl<'a, V: Vector> Walk<'a, V> {
    /// The walk's view of the nodes: `a_old` read only with `alpha > 0`.
    fn new(
        tree: &'a Tree<V>,
        params: &'a Solver,
        cells: &'a Cells,
        (theta, alpha): (f64, f64),
        a_old: &[f64],
        wanted: &impl Fn(usize) -> bool,
    ) -> Self {
        Walk {
            tree,
            params,
            cells,
            theta,
            alpha,
            a_min: Cow::Owned(if alpha > 0.0 {
                tree.fold_up(
                    f64::INFINITY,
                    |r| a_old[r].iter().fold(f64::INFINITY, |x, &y| x.min(y)),
                    f64::min,
                )
            } else {
                Vec::new()
            }),
            live: Cow::Owned(tree.fold_up(
                0,
                |r| r.filter(|&i| wanted(i)).count() as u32,
                |x, y| x + y,
            )),
            parent: Cow::Owned(parents(tree)),
            held: Whole,
        }
    }
}

impl<V: Vector, H: Holds<V>> Walk<'_, V, H> {
    #[inline(always)]
    fn leaf(&self, k: usize) -> bool {
        self.held.leaf(self.tree, k)
    }

    #[inline(always)]
    fn overlaps(&self, k: usize) -> bool {
        self.held.overlaps(k)
    }

    /// Whether this process lacks node `k`'s particles (`particles`) or children; if so,
    /// they are listed as needed.
    #[inline(always)]
    fn lacks(&self, k: usize, particles: bool, lists: &mut Lists) -> bool {
        let lacking = self.held.lacks(self.tree, k, particles);
        if lacking {
            lists.needs.push((k as u32, particles));
        }
        lacking
    }

    /// Node `a` with itself, listed into `lists`. Large nodes list their two halves in
    /// parallel and append them in order, so the lists do not depend on the thread count.
    fn own(&self, a: usize, lists: &mut Lists) {
        if self.live[a] == 0 || !self.overlaps(a) {
            return;
        }
        let node = &self.tree.nodes[a];
        if self.leaf(a) {
            if self.lacks(a, true, lists) {
                lists.deferred.push((a as u32, a as u32));
            } else {
                lists.near.push((a as u32, a as u32));
            }
            return;
        }
        let (l, r) = (node.left as usize, node.right as usize);
        if (node.end - node.start) as usize > PARALLEL_NODE {
            let half = |k: usize| {
                let mut out = Lists::default();
                self.own(k, &mut out);
                out
            };
            let (mut left, mut right) = rayon::join(|| half(l), || half(r));
            lists.append(&mut left);
            lists.append(&mut right);
        } else {
            self.own(l, lists);
            self.own(r, lists);
        }
        self.mutual(l, r, lists);
    }

    /// Whether the disjoint nodes `a` and `b` may interact through their expansions.
    fn verdict(&self, a: usize, b: usize) -> Verdict {
        let c = self.cells;
        let d = expansion::sub(c.centre[a], c.centre[b]);
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let rr = c.radius[a] + c.radius[b];
        if rr * rr >= self.theta * self.theta * d2 {
            return Verdict::Open;
        }
        let gap = d2.sqrt() - rr;
        if self.alpha > 0.0 {
            // The remainder of the expansions, at the particles nearest the other end.
            let truncation = self.remainder(rr, gap);
            let (ta, tb) = (truncation * c.mass[b], truncation * c.mass[a]);
            if ta > self.alpha * self.a_min[a] || tb > self.alpha * self.a_min[b] {
                return Verdict::Open;
            }
        }
        if within_softening(self.params, &self.tree.nodes[a], &self.tree.nodes[b]) {
            return Verdict::Open;
        }
        if self.alpha > 0.0 {
            let spread = |x: usize, y: usize| {
                self.coherent(x, y, gap) > COHERENT_SHARE * self.alpha * self.a_min[x]
            };
            let (sa, sb) = (spread(a, b), spread(b, a));
            if sa || sb {
                return Verdict::Spread(sa, sb);
            }
        }
        Verdict::Far
    }

    /// The remainder of the local expansion at `a` over its particles from the mass around
    /// `b`, `G M_b* r_a^p / gap^(p+2)`, with `b*` the smallest node over `b` as large as `a`
    /// (not holding `a`). A leaf of a sparse halo takes the field of a concentrated core as
    /// many small nodes, each within the tolerance, whose remainders all point the same way:
    /// their sum is the remainder of the core's field as one node at the leaf's size.
    fn coherent(&self, a: usize, b: usize, gap: f64) -> f64 {
        let (c, nodes) = (self.cells, &self.tree.nodes);
        let holds_a = |k: usize| nodes[k].start <= nodes[a].start && nodes[a].end <= nodes[k].end;
        let mut star = b;
        while c.radius[star] < c.radius[a] {
            let up = self.parent[star] as usize;
            if up == star || holds_a(up) {
                break;
            }
            star = up;
        }
        self.remainder(c.radius[a], gap) * c.mass[star]
    }

    /// `G rho^p / gap^(p+2)`: per unit mass, the remainder of an expansion over `rho` at `gap`
    /// from the other end's particles.
    fn remainder(&self, rho: f64, gap: f64) -> f64 {
        self.params.g * rho.powi(ORDER as i32) / gap.powi(ORDER as i32 + 2)
    }

    /// Whether each particle of the leaf `x` may interact with `y`'s expansion: `y` seen
    /// within `theta` from every particle of `x`, the truncation of `y`'s multipole within
    /// the tolerance at `x`, and of `y`'s local expansion of the particles at `y`.
    fn points_accept(&self, x: usize, y: usize) -> bool {
        let c = self.cells;
        let dist = norm(expansion::sub(c.centre[x], c.centre[y]));
        let gap = dist - c.radius[x] - c.radius[y];
        if gap <= 0.0 || c.radius[y] >= self.theta * (dist - c.radius[x]) {
            return false;
        }
        let truncation = self.remainder(c.radius[y], gap);
        truncation * c.mass[y] <= self.alpha * self.a_min[x]
            && truncation * c.mass[x] <= self.alpha * self.a_min[y]
            && self.coherent(y, x, gap) <= COHERENT_SHARE * self.alpha * self.a_min[y]
    }

    /// The disjoint nodes `a` and `b` with each other.
    fn mutual(&self, a: usize, b: usize, lists: &mut Lists) {
        let c = self.cells;
        if c.mass[a] == 0.0 || c.mass[b] == 0.0 || self.live[a] + self.live[b] == 0 {
            return;
        }
        if !self.overlaps(a) && !self.overlaps(b) {
            return;
        }
        let verdict = self.verdict(a, b);
        if let Verdict::Far = verdict {
            lists.far.push((a as u32, b as u32));
            return;
        }
        let pair = (a as u32, b as u32);
        let (la, lb) = (self.leaf(a), self.leaf(b));
        if la && lb {
            if self.lacks(a, true, lists) | self.lacks(b, true, lists) {
                lists.deferred.push(pair);
            } else {
                lists.near.push(pair);
            }
            return;
        }
        // A leaf whose local expansion would not converge takes the other node particle by
        // particle.
        if let Verdict::Spread(sa, sb) = verdict {
            for (x, y, sx, sy, lx) in [(a, b, sa, sb, la), (b, a, sb, sa, lb)] {
                if sx && !sy && lx && self.points_accept(x, y) {
                    if self.lacks(x, true, lists) {
                        lists.deferred.push(pair);
                    } else {
                        lists.points.push((x as u32, y as u32));
                    }
                    return;
                }
            }
        }
        let split_a = !la && (lb || c.radius[a] >= c.radius[b]);
        let split = if split_a { a } else { b };
        if self.lacks(split, false, lists) {
            lists.deferred.push(pair);
            return;
        }
        let node = &self.tree.nodes[split];
        for child in [node.left as usize, node.right as usize] {
            if split_a {
                self.mutual(child, b, lists);
            } else {
                self.mutual(a, child, lists);
            }
        }
    }
}

/// The two ends' terms of [`LANES`] listed M2Ls (a short block repeats its last pair).
type M2lBlock = ([Coefficients; LANES], [Coefficients; LANES]);

#[inline(always)]
fn m2l_block(cells: &Cells, block: &[(u32, u32)], out: &mut M2lBlock) {
    let pair = |l: usize| block[l.min(block.len() - 1)];
    let r = std::array::from_fn(|l| {
        let (a, b) = pair(l);
        expansion::sub(cells.centre[a as usize], cells.centre[b as usize])
    });
    let ma = std::array::from_fn(|l| &cells.multipole[pair(l).0 as usize]);
    let mb = std::array::from_fn(|l| &cells.multipole[pair(l).1 as usize]);
    expansion::m2l_lanes(r, ma, mb, &mut out.0, &mut out.1);
}

/// The local expansion of every node from the listed M2Ls: the terms [`LANES`] at a time
/// in vector registers, a stretch of the list in parallel (into one buffer, reused), then
/// added in list order, as one M2L after another would (whatever the thread count), each
/// thread adding those of its own stretch of nodes.
fn far_field(cells: &Cells, far: &[(u32, u32)], local: &mut [Coefficients]) {
    let blocks = M2L_STRETCH.min(far.len()).div_ceil(LANES);
    let mut terms: Vec<M2lBlock> = vec![([[0.0; TERMS]; LANES], [[0.0; TERMS]; LANES]); blocks];
    for stretch in far.chunks(M2L_STRETCH) {
        terms
            .par_iter_mut()
            .zip(stretch.par_chunks(LANES))
            .with_min_len(64)
            .for_each(|(out, block)| {
                with_avx(
                    #[inline(always)]
                    || m2l_block(cells, block, out),
                )
            });
        // Each thread adds the terms of its own stretch of nodes, in list order.
        let per = local.len().div_ceil(rayon::current_num_threads()).max(1);
        local
            .par_chunks_mut(per)
            .enumerate()
            .for_each(|(part, mine)| {
                let (first, len) = (part * per, mine.len());
                let slot = |k: u32| (k as usize).checked_sub(first).filter(|&k| k < len);
                for (block, (fa, fb)) in stretch.chunks(LANES).zip(&terms) {
                    for (l, &(a, b)) in block.iter().enumerate() {
                        if let Some(k) = slot(a) {
                            expansion::add(&mut mine[k], &fa[l]);
                        }
                        if let Some(k) = slot(b) {
                            expansion::add(&mut mine[k], &fb[l]);
                        }
                    }
                }
            });
    }
}

/// Listed leaves whose particles' M2Ls are computed in parallel before their terms are added.
const POINT_STRETCH: usize = 1024;

/// The particles of the listed leaves with the listed nodes' expansions: each particle's
/// `(a_i, phi_i) / G` added into `acc` and `phi` (the `wanted` ones), and each node's local
/// expansion of the particles into `local`, in list order whatever the thread count.
fn point_field<V: Vector>(
    cells: &Cells,
    tree: &Tree<V>,
    src: Sources<V>,
    points: &[(u32, u32)],
    wanted: &(impl Fn(usize) -> bool + Sync),
    local: &mut [Coefficients],
    (acc, phi): (&mut [V], &mut [f64]),
) {
    for stretch in points.chunks(POINT_STRETCH) {
        let terms: Vec<(Vec<(V, f64)>, Coefficients)> = stretch
            .par_iter()
            .map(|&(x, y)| {
                with_avx(
                    #[inline(always)]
                    || point_pair(cells, tree, src, x as usize, y as usize),
                )
            })
            .collect();
        for (&(x, y), (field, reaction)) in stretch.iter().zip(&terms) {
            expansion::add(&mut local[y as usize], reaction);
            let node = &tree.nodes[x as usize];
            for (i, &(a, p)) in (node.start as usize..node.end as usize).zip(field) {
                if wanted(i) {
                    acc[i] += a;
                    phi[i] += p;
                }
            }
        }
    }
}

/// The symmetric M2Ls of each particle of the leaf `x` (a point mass: a cell of radius 0)
/// with node `y`, [`LANES`] particles at a time, their terms that are not zero
/// ([`expansion::point_m2l_lanes`]): the particles' `(a_i, phi_i) / G` in order, and `y`'s
/// local expansion of them all.
#[inline(always)]
fn point_pair<V: Vector>(
    cells: &Cells,
    tree: &Tree<V>,
    src: Sources<V>,
    x: usize,
    y: usize,
) -> (Vec<(V, f64)>, Coefficients) {
    let (start, end) = (tree.nodes[x].start as usize, tree.nodes[x].end as usize);
    let mut field = Vec::with_capacity(end - start);
    let mut reaction = [0.0; TERMS];
    let (mut fa, mut fb) = ([([0.0; 3], 0.0); LANES], [[0.0; TERMS]; LANES]);
    let mut i = start;
    while i < end {
        let k = (end - i).min(LANES);
        // A short block repeats its last particle, massless.
        let j = |l: usize| i + l.min(k - 1);
        let m = std::array::from_fn(|l| if l < k { src.m[j(l)] } else { 0.0 });
        let r = std::array::from_fn(|l| expansion::sub(padded(src.x[j(l)]), cells.centre[y]));
        expansion::point_m2l_lanes(r, m, &cells.multipole[y], &mut fa, &mut fb);
        for l in 0..k {
            let (a, p) = fa[l];
            field.push((V::from_fn(|axis| a[axis]), p));
            expansion::add(&mut reaction, &fb[l]);
        }
        i += k;
    }
    (field, reaction)
}

/// Leaves whose pair sums are computed in parallel before their terms are added (a few MB).
const NEAR_STRETCH: usize = 128;

/// `(a_i, phi_i) / G` from the listed leaf pairs, added into `acc` and `phi` of the `wanted`
/// particles. The pairs are grouped by their first leaf (in walk order), and each group is
/// summed by [`lanes::mutual_field`]: every pair of particles once, for both. A stretch of
/// groups runs in parallel, then its terms are added in list order (each thread those of its
/// own stretch of particles), so the sums do not depend on the thread count, and a particle's
/// terms are those of a full evaluation whichever others are wanted.
fn near_field<V: Vector>(
    tree: &Tree<V>,
    src: Sources<V>,
    params: &Solver,
    near: &mut [(u32, u32)],
    wanted: &(impl Fn(usize) -> bool + Sync),
    (acc, phi): (&mut [V], &mut [f64]),
) {
    // By the first leaf's place in the order: its index in one process's tree.
    near.sort_by_key(|p| tree.nodes[p.0 as usize].start);
    let groups: Vec<&[(u32, u32)]> = near.chunk_by(|p, q| p.0 == q.0).collect();
    let range = |k: u32| {
        let node = &tree.nodes[k as usize];
        node.start as usize..node.end as usize
    };
    for stretch in groups.chunks(NEAR_STRETCH) {
        let terms: Vec<Vec<(V, f64)>> = stretch
            .par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(partners, lanes), pairs| {
                    let t = pairs[0].0;
                    let leaf = &tree.nodes[t as usize];
                    partners.clear();
                    partners.extend(pairs.iter().filter(|p| p.1 != t).map(|&(_, s)| {
                        let node = &tree.nodes[s as usize];
                        (node.start, node.end, within_softening(params, node, leaf))
                    }));
                    let g = lanes::Mutual {
                        src,
                        softening: params.softening,
                        own: (leaf.start, leaf.end),
                        with_itself: pairs.iter().any(|p| p.1 == t),
                        partners,
                    };
                    let rows = partners.iter().map(|&(s, e, _)| e - s).sum::<u32>();
                    let mut out = Vec::with_capacity((rows + leaf.end - leaf.start) as usize);
                    lanes::mutual_field(&g, lanes, &mut out);
                    out
                },
            )
            .collect();
        // Each thread adds the terms of its own stretch of particles, in list order.
        let per = acc.len().div_ceil(rayon::current_num_threads()).max(1);
        acc.par_chunks_mut(per)
            .zip(phi.par_chunks_mut(per))
            .enumerate()
            .for_each(|(part, (acc, phi))| {
                let mine = part * per..part * per + acc.len();
                for (pairs, terms) in stretch.iter().zip(&terms) {
                    let t = pairs[0].0;
                    let others = pairs.iter().map(|p| p.1).filter(|&s| s != t);
                    let mut row = 0;
                    for end in std::iter::once(t).chain(others) {
                        let r = range(end);
                        let len = r.len();
                        let lo = r.start.max(mine.start);
                        let hi = r.end.min(mine.end);
                        for i in (lo..hi).filter(|&i| wanted(i)) {
                            let (a, p) = terms[row + i - r.start];
                            acc[i - mine.start] += a;
                            phi[i - mine.start] += p;
                        }
                        row += len;
                    }
                }
            });
    }
}

/// Self-gravity `(a_i, phi_i)` of the `active` particles (all when `None`; in tree order,
/// the others' rows zero) by the fast multipole method. `alpha = 0` leaves out the relative
/// test (and `a_old`, the previous accelerations' magnitudes, is not read).
pub fn accelerations<V: Vector>(
    tree: &Tree<V>,
    src: Sources<V>,
    params: &Solver,
    (theta, alpha): (f64, f64),
    a_old: &[f64],
    active: Option<&[bool]>,
) -> (Vec<V>, Vec<f64>, WalkStats) {
    let n = src.x.len();
    if tree.nodes.is_empty() {
        return (vec![V::ZERO; n], vec![0.0; n], WalkStats::default());
    }
    let cells = cells(tree, src);
    let wanted = |i: usize| active.is_none_or(|a| a[i]);
    let walk = Walk::new(tree, params, &cells, (theta, alpha), a_old, &wanted);
    let mut lists = Lists::default();
    walk.own(0, &mut lists);
    let down = |k: usize| !is_leaf(tree, k);
    let stats = stats(tree, &walk.live, &lists, |_, _| true);
    let (acc, phi) = field(&cells, tree, src, params, &mut lists, &wanted, &down);
    (acc, phi, stats)
}

/// `(a_i, phi_i)` of the `wanted` particles from the listed interactions: the M2Ls, the
/// particles' with nodes, the local expansions carried down through the nodes `down` lets
/// by (parents before children), and the leaves' pairs and local expansions.
fn field<V: Vector>(
    cells: &Cells,
    tree: &Tree<V>,
    src: Sources<V>,
    params: &Solver,
    lists: &mut Lists,
    wanted: &(impl Fn(usize) -> bool + Sync),
    down: &impl Fn(usize) -> bool,
) -> (Vec<V>, Vec<f64>) {
    let n = src.x.len();
    let (mut acc, mut phi) = (vec![V::ZERO; n], vec![0.0; n]);
    let mut local = vec![[0.0; TERMS]; tree.nodes.len()];
    far_field(cells, &lists.far, &mut local);
    point_field(
        cells,
        tree,
        src,
        &lists.points,
        wanted,
        &mut local,
        (&mut acc, &mut phi),
    );
    for k in (0..tree.nodes.len()).filter(|&k| down(k)) {
        let node = &tree.nodes[k];
        let parent = local[k];
        for child in [node.left as usize, node.right as usize] {
            let t = expansion::sub(cells.centre[child], cells.centre[k]);
            expansion::add_shifted_local(&mut local[child], &parent, t);
        }
    }
    near_field(
        tree,
        src,
        params,
        &mut lists.near,
        wanted,
        (&mut acc, &mut phi),
    );
    // Each live leaf is listed with itself once: its local expansion at its particles.
    for &(a, _) in lists.near.iter().filter(|(a, b)| a == b) {
        let leaf = &tree.nodes[a as usize];
        for i in (leaf.start as usize..leaf.end as usize).filter(|&i| wanted(i)) {
            let s = expansion::sub(padded(src.x[i]), cells.centre[a as usize]);
            let (fa, fp) = expansion::evaluate(&local[a as usize], s);
            acc[i] = (acc[i] + V::from_fn(|axis| fa[axis])) * params.g;
            phi[i] = (phi[i] + fp) * params.g;
        }
    }
    (acc, phi)
}

/// The interactions of the listed pairs that `counted` keeps, from the nodes' particles and
/// `live` ones.
fn stats<V: Vector>(
    tree: &Tree<V>,
    live: &[u32],
    lists: &Lists,
    counted: impl Fn(u32, u32) -> bool,
) -> WalkStats {
    let count = |k: u32| {
        let node = &tree.nodes[k as usize];
        (live[k as usize] as u64, (node.end - node.start) as u64)
    };
    let far = lists.far.iter().filter(|&&(a, b)| counted(a, b)).count() as u64;
    let points: u64 = lists
        .points
        .iter()
        .filter(|&&(x, y)| counted(x, y))
        .map(|&(x, _)| count(x).1)
        .sum();
    let mut stats = WalkStats {
        nodes: 2 * (far + points),
        pairs: 0,
    };
    for &(a, b) in lists.near.iter().filter(|&&(a, b)| counted(a, b)) {
        let ((live_a, n_a), (live_b, n_b)) = (count(a), count(b));
        stats.pairs += if a == b {
            live_a * n_a
        } else {
            live_a * n_b + live_b * n_a
        };
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gravity::tests::{Setup, lcg, setup, uniform_ball, uniform_disk};
    use crate::gravity::{Opening, Softening, direct, quantile, relative_errors};
    use glam::DVec3;

    fn params(softening: Softening) -> Solver {
        Solver {
            g: 1.0,
            opening: Opening::Fmm {
                alpha: 0.001,
                theta: 0.7,
            },
            quadrupole: true,
            softening,
        }
    }

    /// `n` points of a Plummer sphere of scale radius 1 cut at 10, drawn with `lcg(s)`: a
    /// dense core in a sparse halo.
    fn plummer(n: usize, s: &mut u64) -> Vec<DVec3> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let r = 1.0 / (lcg(s).max(1e-12).powf(-2.0 / 3.0) - 1.0).sqrt();
            let (z, phi) = (2.0 * lcg(s) - 1.0, std::f64::consts::TAU * lcg(s));
            let q = (1.0 - z * z).sqrt();
            if r <= 10.0 {
                out.push(DVec3::new(q * phi.cos(), q * phi.sin(), z) * r);
            }
        }
        out
    }

    /// The exact field's magnitudes, as a run's previous accelerations.
    fn exact_magnitudes<V: Vector>(set: &Setup<V>, p: &Solver) -> Vec<f64> {
        direct(set.src(), p)
            .0
            .iter()
            .map(|a| a.norm2().sqrt())
            .collect()
    }

    /// p99 of the relative error against the direct sum, with `a_old` the exact field.
    fn p99<V: Vector>(set: &Setup<V>, p: &Solver, opening: (f64, f64)) -> f64 {
        let (exact, _) = direct(set.src(), p);
        let a_old: Vec<f64> = exact.iter().map(|a| a.norm2().sqrt()).collect();
        let (acc, _, _) = accelerations(&set.tree, set.src(), p, opening, &a_old, None);
        quantile(&relative_errors(&acc, &exact), 0.99)
    }

    #[test]
    fn without_accepted_nodes_the_method_is_the_direct_sum() {
        let set = setup(&uniform_ball(2000, &mut 3), 1.0 / 2000.0, 0.05);
        let p = params(Softening::Adaptive);
        let (exact, exact_phi) = direct(set.src(), &p);
        let (acc, phi, stats) = accelerations(&set.tree, set.src(), &p, (0.0, 0.0), &[], None);
        assert_eq!(stats.nodes, 0);
        assert_eq!(stats.pairs, 2000 * 2000);
        for i in 0..acc.len() {
            assert!((acc[i] - exact[i]).length() < 1e-12 * exact[i].length());
            assert!((phi[i] - exact_phi[i]).abs() < 1e-12 * exact_phi[i].abs());
        }
    }

    #[test]
    fn the_error_falls_with_the_opening_angle_and_the_tolerance() {
        let set = setup(&uniform_ball(4000, &mut 9), 1.0 / 4000.0, 0.02);
        let p = params(Softening::Fixed(0.02));
        let geometric: Vec<f64> = [0.7, 0.5, 0.3].map(|t| p99(&set, &p, (t, 0.0))).to_vec();
        assert!(geometric[0] > geometric[1] && geometric[1] > geometric[2]);
        assert!(geometric[2] < 1e-3, "{geometric:?}");
        let relative: Vec<f64> = [0.01, 0.001].map(|a| p99(&set, &p, (0.7, a))).to_vec();
        assert!(
            relative[1] < relative[0] && relative[0] < geometric[0],
            "{relative:?}"
        );
        assert!(relative[1] < 1e-3, "{relative:?}");
    }

    #[test]
    fn a_thin_sheet_with_adaptive_softening_meets_the_tolerance() {
        let disk = uniform_disk(4000, &mut 21);
        let set = setup(&disk, 1.0 / 4000.0, 0.03);
        let e = p99(&set, &params(Softening::Adaptive), (0.7, 0.001));
        assert!(e < 1e-3, "{e}");
    }

    #[test]
    fn a_sparse_halo_meets_the_tolerance_against_a_dense_core() {
        // The halo's large leaves see the core as many small nodes, each within the
        // tolerance on its own; their remainders add up unless the leaf takes them particle by
        // particle.
        let set = setup(&plummer(10_000, &mut 31), 1e-4, 0.01);
        let p = params(Softening::Fixed(0.01));
        let (exact, _) = direct(set.src(), &p);
        let a_old: Vec<f64> = exact.iter().map(|a| a.norm2().sqrt()).collect();
        let (acc, _, _) = accelerations(&set.tree, set.src(), &p, (0.7, 0.05), &a_old, None);
        let e = relative_errors(&acc, &exact);
        assert!(quantile(&e, 0.99) < 1e-3, "{}", quantile(&e, 0.99));
        assert!(quantile(&e, 1.0) < 1e-2, "{}", quantile(&e, 1.0));
        let cells = cells(&set.tree, set.src());
        let walk = Walk::new(&set.tree, &p, &cells, (0.7, 0.05), &a_old, &|_| true);
        let mut lists = Lists::default();
        walk.own(0, &mut lists);
        assert!(lists.points.len() > 100, "{}", lists.points.len());
    }

    #[test]
    fn particles_with_a_node_get_its_field_and_balance_its_reaction() {
        let mut set = setup(&plummer(3000, &mut 32), 1.0, 0.01);
        let mut s = 33;
        for m in &mut set.m {
            *m = 0.5 + lcg(&mut s);
        }
        let (tree, src) = (&set.tree, set.src());
        let cells = cells(tree, src);
        let range = |k: usize| tree.nodes[k].start as usize..tree.nodes[k].end as usize;
        // The outermost leaf, and the largest node seen from it within a third of its gap.
        let x = (0..tree.nodes.len())
            .filter(|&k| is_leaf(tree, k) && range(k).len() > LANES)
            .max_by(|&a, &b| cells.radius[a].total_cmp(&cells.radius[b]))
            .expect("a leaf");
        let apart = |k: usize| {
            let d = norm(expansion::sub(cells.centre[x], cells.centre[k]));
            let disjoint = range(k).start >= range(x).end || range(k).end <= range(x).start;
            disjoint && cells.radius[k] < (d - cells.radius[x]) / 3.0
        };
        let y = (0..tree.nodes.len())
            .filter(|&k| apart(k))
            .max_by_key(|&k| range(k).len())
            .expect("a node apart");
        assert!(range(y).len() > 100);
        let (field, reaction) = point_pair(&cells, tree, src, x, y);
        assert_eq!(field.len(), range(x).len());
        let mut total = DVec3::ZERO;
        let mut scale = 0.0;
        for (i, &(a, _)) in range(x).zip(&field) {
            let exact: DVec3 = range(y)
                .map(|j| (set.x[j] - set.x[i]) * set.m[j] / (set.x[j] - set.x[i]).length().powi(3))
                .sum();
            assert!((a - exact).length() < 1e-3 * exact.length());
            total += a * set.m[i];
            scale += a.length() * set.m[i];
        }
        for j in range(y) {
            let (a, _) =
                expansion::evaluate(&reaction, expansion::sub(padded(set.x[j]), cells.centre[y]));
            total += DVec3::from(a) * set.m[j];
        }
        assert!(total.length() < 1e-13 * scale, "{}", total.length() / scale);
    }

    #[test]
    fn forces_between_nodes_are_equal_and_opposite() {
        // Unequal masses, so that no symmetry of the set hides an error.
        let mut set = setup(&uniform_ball(3000, &mut 4), 1.0, 0.02);
        let mut s = 5;
        for m in &mut set.m {
            *m = 0.5 + lcg(&mut s);
        }
        let p = params(Softening::Fixed(0.02));
        let net = |set: &Setup<DVec3>, opening: (f64, f64), a_old: &[f64]| {
            let (acc, _, stats) = accelerations(&set.tree, set.src(), &p, opening, a_old, None);
            assert!(stats.nodes > 0);
            let total = acc
                .iter()
                .zip(&set.m)
                .fold(DVec3::ZERO, |t, (a, m)| t + *a * *m);
            let scale: f64 = acc.iter().zip(&set.m).map(|(a, m)| a.length() * m).sum();
            total.length() / scale
        };
        assert!(net(&set, (0.7, 0.0), &[]) < 1e-13);
        // With the tolerance, a sparse halo's leaves take the core particle by particle.
        let mut halo = setup(&plummer(3000, &mut 34), 1.0, 0.02);
        for m in &mut halo.m {
            *m = 0.5 + lcg(&mut s);
        }
        let a_old = exact_magnitudes(&halo, &p);
        assert!(net(&halo, (0.7, 0.05), &a_old) < 1e-13);
    }

    #[test]
    fn active_particles_get_the_field_of_a_full_evaluation() {
        let ball = setup(&uniform_ball(3000, &mut 6), 1.0 / 3000.0, 0.02);
        let halo = setup(&plummer(3000, &mut 7), 1.0 / 3000.0, 0.02);
        let p = params(Softening::Adaptive);
        // Geometric on the ball; on the halo with the tolerance, some leaves taking nodes
        // particle by particle.
        for (set, alpha) in [(ball, 0.0), (halo, 0.05)] {
            let a_old = exact_magnitudes(&set, &p);
            let opening = (0.7, alpha);
            let (full, full_phi, all) =
                accelerations(&set.tree, set.src(), &p, opening, &a_old, None);
            let mut s = 8;
            let active: Vec<bool> = (0..3000).map(|_| lcg(&mut s) < 0.05).collect();
            let (acc, phi, some) =
                accelerations(&set.tree, set.src(), &p, opening, &a_old, Some(&active));
            for i in 0..3000 {
                if active[i] {
                    assert_eq!((acc[i], phi[i]), (full[i], full_phi[i]));
                } else {
                    assert_eq!((acc[i], phi[i]), (DVec3::ZERO, 0.0));
                }
            }
            assert!(some.pairs < all.pairs / 5 && some.nodes < all.nodes);
        }
    }

    #[test]
    fn the_field_does_not_depend_on_the_thread_count() {
        // Large enough for the walk to split its lists, the M2Ls to run in stretches and the
        // halo's leaves to take nodes particle by particle in more than one stretch.
        let ball = setup(&uniform_ball(20_000, &mut 12), 1.0 / 20_000.0, 0.01);
        let halo = setup(&plummer(20_000, &mut 13), 1.0 / 20_000.0, 0.01);
        let p = params(Softening::Adaptive);
        let a_old = exact_magnitudes(&halo, &p);
        let cells = cells(&halo.tree, halo.src());
        let mut lists = Lists::default();
        Walk::new(&halo.tree, &p, &cells, (0.7, 0.05), &a_old, &|_| true).own(0, &mut lists);
        assert!(lists.points.len() > POINT_STRETCH, "{}", lists.points.len());
        for (set, alpha) in [(ball, 0.0), (halo, 0.05)] {
            let a_old = exact_magnitudes(&set, &p);
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("a pool");
                let opening = (0.7, alpha);
                pool.install(|| accelerations(&set.tree, set.src(), &p, opening, &a_old, None))
            };
            let (one, two) = (run(1), run(2));
            assert!(one.2.nodes > 2 * M2L_STRETCH as u64);
            assert_eq!((one.0, one.1), (two.0, two.1));
        }
    }
}
