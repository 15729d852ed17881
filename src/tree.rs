//! The spatial tree shared by the neighbour search and gravity.
//!
//! Particles are sorted along a Morton (Z-order) curve of their positions inside the bounding
//! box, and the tree is the binary radix tree of those keys: each node holds a contiguous range
//! of the sorted particles, splitting on the next key bit (so the axes alternate). Particles
//! laid out in this order are neighbours in memory as well as in space, which is what makes the
//! pair loops fast. Each node keeps its tight bounding box and the largest `h` inside, so
//! one walk finds the symmetric neighbours `|r_ij| < 2 max(h_i, h_j)`. Between builds the tree
//! may be refit ([`Tree::refit`]): the same nodes over the moved particles, with boxes that
//! still bound them.

use crate::dim::Vector;
use bevy_ecs::prelude::Resource;
use rayon::prelude::*;

/// Index meaning "no child": the node is a leaf.
pub const LEAF: u32 = u32::MAX;

#[derive(Clone, Copy, Debug)]
pub struct Node<V: Vector> {
    pub lo: V,
    pub hi: V,
    pub start: u32,
    pub end: u32,
    pub left: u32,
    pub right: u32,
    pub hmax: f64,
}

impl<V: Vector> Node<V> {
    pub fn is_leaf(&self) -> bool {
        self.left == LEAF
    }
}

/// Squared distance between the boxes `[a_lo, a_hi]` and `[b_lo, b_hi]` (0 if they overlap).
#[inline(always)]
pub fn box_dist2<V: Vector>(a_lo: V, a_hi: V, b_lo: V, b_hi: V) -> f64 {
    let mut d2 = 0.0;
    for axis in 0..V::D {
        let d = (b_lo.get(axis) - a_hi.get(axis))
            .max(a_lo.get(axis) - b_hi.get(axis))
            .max(0.0);
        d2 += d * d;
    }
    d2
}

/// The tree over particles in tree order (node 0 is the root; children follow parents).
#[derive(Resource, Clone, Debug)]
pub struct Tree<V: Vector> {
    pub nodes: Vec<Node<V>>,
    pub leaf_size: usize,
    /// The smoothing lengths (in tree order) the nodes' `hmax` were last taken from: on
    /// several ranks, the gravity tree's nodes take theirs from the same values.
    pub hmax_of: Vec<f64>,
}

impl<V: Vector> Default for Tree<V> {
    fn default() -> Self {
        Tree {
            nodes: Vec::new(),
            leaf_size: 8,
            hmax_of: Vec::new(),
        }
    }
}

/// Bits of the Morton key per axis.
fn bits_per_axis(d: usize) -> u32 {
    63 / d as u32
}

/// Spread the bits of `v` (at most `bits_per_axis(d)` of them) so that consecutive bits land
/// `d` apart, by the usual shift-and-mask steps.
fn spread(v: u64, d: usize) -> u64 {
    match d {
        1 => v,
        2 => {
            let mut x = v & 0x7fff_ffff;
            x = (x | (x << 16)) & 0x0000_ffff_0000_ffff;
            x = (x | (x << 8)) & 0x00ff_00ff_00ff_00ff;
            x = (x | (x << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
            x = (x | (x << 2)) & 0x3333_3333_3333_3333;
            (x | (x << 1)) & 0x5555_5555_5555_5555
        }
        _ => {
            let mut x = v & 0x1f_ffff;
            x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
            x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
            x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
            x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
            (x | (x << 2)) & 0x1249_2492_4924_9249
        }
    }
}

/// Morton keys of `x` inside the box `[lo, hi]`.
pub fn morton_keys<V: Vector>(x: &[V], lo: V, hi: V) -> Vec<u64> {
    let bits = bits_per_axis(V::D);
    let cells = (1u64 << bits) as f64;
    let scale: Vec<f64> = (0..V::D)
        .map(|a| {
            let ext = hi.get(a) - lo.get(a);
            if ext > 0.0 { cells / ext } else { 0.0 }
        })
        .collect();
    x.par_iter()
        .with_min_len(1024)
        .map(|p| {
            let mut key = 0u64;
            for (axis, s) in scale.iter().enumerate() {
                let c = ((p.get(axis) - lo.get(axis)) * s).clamp(0.0, cells - 1.0) as u64;
                key |= spread(c, V::D) << (V::D - 1 - axis);
            }
            key
        })
        .collect()
}

/// The box `(lo, hi)` that holds the boxes `a` and `b`.
pub fn union<V: Vector>(a: (V, V), b: (V, V)) -> (V, V) {
    (
        V::from_fn(|k| a.0.get(k).min(b.0.get(k))),
        V::from_fn(|k| a.1.get(k).max(b.1.get(k))),
    )
}

/// Bounding box of a set of points.
pub fn bounds<V: Vector>(x: &[V]) -> (V, V) {
    let mut lo = V::from_fn(|_| f64::INFINITY);
    let mut hi = V::from_fn(|_| f64::NEG_INFINITY);
    for p in x {
        for axis in 0..V::D {
            lo.set(axis, lo.get(axis).min(p.get(axis)));
            hi.set(axis, hi.get(axis).max(p.get(axis)));
        }
    }
    (lo, hi)
}

/// How far [`Tree::walk_box`] reaches from its box for particle `j`: `max(radius, scale * h_j)`.
/// `scale = 0` is a plain gather search; `scale = 2` (times a margin) also finds the particles
/// whose own kernel reaches the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub radius: f64,
    pub scale: f64,
}

impl<V: Vector> Tree<V> {
    /// The order in which to lay out `x`: `order[slot]` is the index into `x` of the particle
    /// that goes to `slot`, with the sorted keys. `previous` (a permutation of the indices, such
    /// as the last layout) is the starting order: the particles move little between
    /// evaluations, so it is nearly sorted already and the stable sort takes linear time. Ties
    /// keep their order in `previous`, so the layout is deterministic.
    pub fn sort_order(x: &[V], previous: Option<&[u32]>) -> (Vec<u32>, Vec<u64>) {
        let (lo, hi) = bounds(x);
        let keys = morton_keys(x, lo, hi);
        let mut pairs: Vec<(u64, u32)> = match previous {
            Some(order) if order.len() == x.len() => {
                order.iter().map(|&i| (keys[i as usize], i)).collect()
            }
            _ => (0..x.len() as u32).map(|i| (keys[i as usize], i)).collect(),
        };
        // Sequential: the stable sort finds the runs of nearly sorted input in linear time,
        // which the parallel merge sort does not.
        pairs.sort_by_key(|p| p.0);
        pairs.into_iter().map(|(k, i)| (i, k)).unzip()
    }

    /// The order of `x` by `(Morton key in the box (lo, hi), id)`: `order[slot]` is the index
    /// into `x` of the particle that goes to `slot`, with the sorted keys. The ids break ties,
    /// so the order is a function of the particles alone, whichever rows they start in (and
    /// whichever of them a rank holds, given the bounds of all). Starting from the last
    /// layout, the input is nearly sorted and the stable sort takes linear time.
    pub fn global_order(x: &[V], ids: &[u64], (lo, hi): (V, V)) -> (Vec<u32>, Vec<u64>) {
        let keys = morton_keys(x, lo, hi);
        let mut pairs: Vec<(u64, u64, u32)> =
            (0..x.len()).map(|i| (keys[i], ids[i], i as u32)).collect();
        pairs.sort_by_key(|p| (p.0, p.1));
        pairs.into_iter().map(|(k, _, i)| (i, k)).unzip()
    }

    /// Build the tree over positions already in sort order, with their sorted keys.
    pub fn build(&mut self, x: &[V], keys: &[u64]) {
        self.nodes.clear();
        if x.is_empty() {
            return;
        }
        self.split(x, keys, 0, x.len());
    }

    fn split(&mut self, x: &[V], keys: &[u64], start: usize, end: usize) -> usize {
        let me = self.nodes.len();
        self.nodes.push(Node {
            lo: V::ZERO,
            hi: V::ZERO,
            start: start as u32,
            end: end as u32,
            left: LEAF,
            right: LEAF,
            hmax: 0.0,
        });
        // Sorted keys share their high bits; the highest bit in which the first and last
        // differ divides the range. Equal keys cannot be split.
        let differ = keys[start] ^ keys[end - 1];
        if end - start > self.leaf_size && differ != 0 {
            let bit = 63 - differ.leading_zeros();
            let mid = start + keys[start..end].partition_point(|k| (k >> bit) & 1 == 0);
            let left = self.split(x, keys, start, mid);
            let right = self.split(x, keys, mid, end);
            self.nodes[me].left = left as u32;
            self.nodes[me].right = right as u32;
        }
        self.fit(me, x);
        me
    }

    /// Set node `k`'s box: the bounds of its particles for a leaf, of its children's boxes
    /// otherwise (which must be fit already).
    fn fit(&mut self, k: usize, x: &[V]) {
        let n = &self.nodes[k];
        let (lo, hi) = if n.is_leaf() {
            bounds(&x[n.start as usize..n.end as usize])
        } else {
            let (l, r) = (&self.nodes[n.left as usize], &self.nodes[n.right as usize]);
            union((l.lo, l.hi), (r.lo, r.hi))
        };
        self.nodes[k].lo = lo;
        self.nodes[k].hi = hi;
    }

    /// Refit every node's box to the particles' current positions `x` (in the tree order of
    /// the last build), keeping the topology: the boxes still bound their particles, so every
    /// walk stays exact, and only grow looser as the particles leave the order they were
    /// sorted in.
    pub fn refit(&mut self, x: &[V]) {
        // Children follow their parents: backwards, each node's children are fit before it.
        for k in (0..self.nodes.len()).rev() {
            self.fit(k, x);
        }
    }

    /// Indices of the leaves, in slot order.
    pub fn leaves(&self) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&k| self.nodes[k].is_leaf())
            .collect()
    }

    /// Refresh each node's largest smoothing length from `h` (in tree order).
    pub fn update_hmax(&mut self, h: &[f64]) {
        let hmax = self.fold_up(
            0.0,
            |r| h[r].iter().fold(0.0, |a: f64, &b| a.max(b)),
            f64::max,
        );
        for (n, hmax) in self.nodes.iter_mut().zip(hmax) {
            n.hmax = hmax;
        }
        self.hmax_of.clear();
        self.hmax_of.extend_from_slice(h);
    }

    /// A value of every node: `leaf` of a leaf's particle range, `join` of the children's
    /// values above (children before parents).
    pub fn fold_up<T: Copy>(
        &self,
        blank: T,
        leaf: impl Fn(std::ops::Range<usize>) -> T,
        join: impl Fn(T, T) -> T,
    ) -> Vec<T> {
        let mut out = vec![blank; self.nodes.len()];
        for k in (0..self.nodes.len()).rev() {
            let n = &self.nodes[k];
            out[k] = if n.is_leaf() {
                leaf(n.start as usize..n.end as usize)
            } else {
                join(out[n.left as usize], out[n.right as usize])
            };
        }
        out
    }

    /// Call `found(j)` for every particle `j` (positions `x`, smoothing lengths `h`) within
    /// `reach` of the box `[lo, hi]`, in a fixed order: all that a particle inside the box may
    /// need. A point (`lo = hi = q`) gives the neighbours of `q`.
    pub fn walk_box(
        &self,
        (x, h): (&[V], &[f64]),
        (lo, hi): (V, V),
        Reach { radius, scale }: Reach,
        mut found: impl FnMut(usize),
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = [0u32; 128];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            let reach = radius.max(scale * node.hmax);
            if box_dist2(lo, hi, node.lo, node.hi) >= reach * reach {
                continue;
            }
            if node.is_leaf() {
                for j in node.start as usize..node.end as usize {
                    let rj = radius.max(scale * h[j]);
                    if box_dist2(lo, hi, x[j], x[j]) < rj * rj {
                        found(j);
                    }
                }
            } else {
                stack[top] = node.right;
                stack[top + 1] = node.left;
                top += 2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec2, DVec3};

    use crate::testing::lcg;

    #[test]
    fn spreading_interleaves_bits() {
        for v in [0u64, 1, 2, 3, 0x7fff_ffff, 0x1234_5678] {
            let slow = |d: usize, bits: u32| {
                (0..bits).fold(0u64, |out, b| out | (((v >> b) & 1) << (b as usize * d)))
            };
            assert_eq!(spread(v & 0x7fff_ffff, 2), slow(2, 31));
            assert_eq!(spread(v & 0x1f_ffff, 3), slow(3, 21));
        }
    }

    #[test]
    fn nodes_partition_the_particles_and_bound_them() {
        let mut s = 7;
        let raw: Vec<DVec3> = (0..5000)
            .map(|_| DVec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)))
            .collect();
        let (order, keys) = Tree::sort_order(&raw, None);
        let x: Vec<DVec3> = order.iter().map(|&i| raw[i as usize]).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        let mut again = order.clone();
        again.reverse();
        assert_eq!(Tree::sort_order(&raw, Some(&again)).0, order);
        let mut covered = vec![0u32; x.len()];
        for n in &tree.nodes {
            for (j, p) in x
                .iter()
                .enumerate()
                .take(n.end as usize)
                .skip(n.start as usize)
            {
                assert!(p.cmpge(n.lo).all() && p.cmple(n.hi).all());
                if n.is_leaf() {
                    covered[j] += 1;
                }
            }
            if !n.is_leaf() {
                let (l, r) = (&tree.nodes[n.left as usize], &tree.nodes[n.right as usize]);
                assert_eq!(
                    (l.start, l.end, r.start, r.end),
                    (n.start, l.end, l.end, n.end)
                );
            }
        }
        assert!(covered.iter().all(|&c| c == 1));
    }

    #[test]
    fn a_refit_tree_bounds_the_moved_particles_as_a_fresh_build_does() {
        let mut s = 5;
        let raw: Vec<DVec2> = (0..2000)
            .map(|_| DVec2::new(lcg(&mut s), lcg(&mut s)))
            .collect();
        let (order, keys) = Tree::sort_order(&raw, None);
        let mut x: Vec<DVec2> = order.iter().map(|&i| raw[i as usize]).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        for p in &mut x {
            *p += DVec2::new(0.02 * (lcg(&mut s) - 0.5), 0.02 * (lcg(&mut s) - 0.5));
        }
        let ranges: Vec<(u32, u32, u32, u32)> = tree
            .nodes
            .iter()
            .map(|n| (n.start, n.end, n.left, n.right))
            .collect();
        tree.refit(&x);
        let after: Vec<(u32, u32, u32, u32)> = tree
            .nodes
            .iter()
            .map(|n| (n.start, n.end, n.left, n.right))
            .collect();
        assert_eq!(after, ranges);
        for n in &tree.nodes {
            let (lo, hi) = bounds(&x[n.start as usize..n.end as usize]);
            assert_eq!((n.lo, n.hi), (lo, hi), "tight boxes");
        }
        let h = vec![0.02; x.len()];
        tree.update_hmax(&h);
        walks_find_the_brute_force_neighbours(&tree, &x, &h, 29);
    }

    /// Every `step`-th particle's walk finds `|r_ij| < 2 max(h_i, h_j)`, as a brute-force scan.
    fn walks_find_the_brute_force_neighbours(
        tree: &Tree<DVec2>,
        x: &[DVec2],
        h: &[f64],
        step: usize,
    ) {
        for i in (0..x.len()).step_by(step) {
            let mut found = Vec::new();
            let reach = Reach {
                radius: 2.0 * h[i],
                scale: 2.0,
            };
            tree.walk_box((x, h), (x[i], x[i]), reach, |j| found.push(j));
            found.sort();
            let brute: Vec<usize> = (0..x.len())
                .filter(|&j| (x[i] - x[j]).length() < 2.0 * h[i].max(h[j]))
                .collect();
            assert_eq!(found, brute);
        }
    }

    #[test]
    fn walk_equals_brute_force() {
        let mut s = 11;
        let raw: Vec<DVec2> = (0..3000)
            .map(|_| DVec2::new(lcg(&mut s), lcg(&mut s)))
            .collect();
        let (order, keys) = Tree::sort_order(&raw, None);
        let x: Vec<DVec2> = order.iter().map(|&i| raw[i as usize]).collect();
        let h: Vec<f64> = (0..x.len()).map(|_| 0.01 + 0.03 * lcg(&mut s)).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        tree.update_hmax(&h);
        walks_find_the_brute_force_neighbours(&tree, &x, &h, 37);
    }
}
