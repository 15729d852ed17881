//! The one neighbour loop every pair-loop system runs.
//!
//! A system supplies a pure function of one pair (the pair terms of [`crate::hydro`]); the
//! loop resolves the neighbour's image (periodic or mirrored), computes the separation and
//! relative velocity, and the slots run in parallel. Each slot sums its own pairs in list
//! order, so results do not depend on the number of threads. The hot loops take the pairs
//! [`LANES`] at a time ([`PairContext::for_each_block`]), which the compiler vectorises.

use crate::dim::Vector;
use crate::domain::{Domain, decode};
use crate::lanes::LANES;
use crate::resources::NeighbourList;
use crate::sum::ExactSum;
use rayon::prelude::*;

/// One neighbour `j` of particle `i`, seen from `i`.
#[derive(Copy, Clone, Debug)]
pub struct Pair<V: Vector> {
    pub j: usize,
    /// `x_i - x_j` (to the image of `j`).
    pub dx: V,
    /// `|x_i - x_j|`.
    pub r: f64,
    /// `v_i - v_j` (the image's velocity).
    pub dv: V,
}

/// Everything a pair loop needs to find and resolve the neighbours of a slot.
#[derive(Copy, Clone)]
pub struct PairContext<'a, V: Vector> {
    /// Positions and velocities in tree order (the table's columns).
    pub x: &'a [V],
    pub v: &'a [V],
    pub neighbours: &'a NeighbourList,
    pub domain: &'a Domain<V>,
}

impl<'a, V: Vector> PairContext<'a, V> {
    pub fn new(
        x: &'a [V],
        v: &'a [V],
        neighbours: &'a NeighbourList,
        domain: &'a Domain<V>,
    ) -> Self {
        PairContext {
            x,
            v,
            neighbours,
            domain,
        }
    }

    /// Call `f` for every neighbour of slot `i` (itself excluded).
    #[inline(always)]
    pub fn for_each_pair(&self, i: usize, mut f: impl FnMut(Pair<V>)) {
        let xi = self.x[i];
        let vi = self.v[i];
        for &entry in self.neighbours.of(i) {
            let (j, raw, dv) = self.resolve(xi, vi, entry);
            let dx = self.domain.minimum_images(raw);
            f(Pair {
                j,
                dx,
                r: dx.norm2().sqrt(),
                dv,
            });
        }
    }

    /// Neighbour `entry` of a slot at `xi` moving with `vi`: its slot, `x_i - x_j'` before
    /// the minimum image, and `v_i - v_j'`.
    #[inline(always)]
    fn resolve(&self, xi: V, vi: V, entry: u32) -> (usize, V, V) {
        let (j, image) = decode(entry);
        let dx = self.domain.raw_separation(xi, self.x[j], image);
        (j, dx, vi - self.domain.image_velocity(self.v[j], image))
    }

    /// Call `f` for the neighbours of slot `i` [`LANES`] at a time, in list order.
    #[inline(always)]
    pub fn for_each_block(&self, i: usize, mut f: impl FnMut(&PairBlock)) {
        let xi = self.x[i];
        let vi = self.v[i];
        for chunk in self.neighbours.of(i).chunks(LANES) {
            // `chunks` gives at most LANES; the bound lets the compiler drop index checks.
            let n = chunk.len().min(LANES);
            let mut block = PairBlock {
                j: [0; LANES],
                dx: [[0.0; LANES]; 3],
                r: [0.0; LANES],
                dv: [[0.0; LANES]; 3],
                n,
            };
            for l in 0..LANES {
                let (j, dx, dv) = self.resolve(xi, vi, chunk[l.min(n - 1)]);
                block.j[l] = j;
                for a in 0..V::D {
                    block.dx[a][l] = dx.get(a);
                    block.dv[a][l] = dv.get(a);
                }
            }
            if self.domain.any_periodic() {
                for a in 0..V::D {
                    for l in 0..LANES {
                        block.dx[a][l] = self.domain.minimum_image(a, block.dx[a][l]);
                    }
                }
            }
            for l in 0..LANES {
                block.r[l] = V::from_fn(|a| block.dx[a][l]).norm2().sqrt();
            }
            f(&block);
        }
    }
}

/// Up to [`LANES`] consecutive pairs of one slot, in list order, one array per quantity
/// (structure of arrays, [`crate::lanes`]): `n` of them are real, the spare lanes repeat the
/// last so that their arithmetic is harmless. A loop over the lanes whose body is a
/// branch-free pair function of [`PairBlock::pair`] compiles to vector instructions; the
/// callers add the `n` real results in list order, so every sum is that of the pair-by-pair
/// loop, bit for bit.
#[derive(Copy, Clone, Debug)]
pub struct PairBlock {
    pub j: [usize; LANES],
    /// `x_i - x_j` by axis (zero beyond the dimension).
    pub dx: [[f64; LANES]; 3],
    pub r: [f64; LANES],
    /// `v_i - v_j` by axis.
    pub dv: [[f64; LANES]; 3],
    pub n: usize,
}

impl PairBlock {
    /// Lane `l` as one pair.
    #[inline(always)]
    pub fn pair<V: Vector>(&self, l: usize) -> Pair<V> {
        Pair {
            j: self.j[l],
            dx: V::from_fn(|a| self.dx[a][l]),
            r: self.r[l],
            dv: V::from_fn(|a| self.dv[a][l]),
        }
    }
}

/// Below this many particles a loop runs on the calling thread: the work is smaller than
/// the cost of waking the pool.
pub const PARALLEL_MIN: usize = 2048;

/// Slots per parallel task.
const MIN_TASK: usize = 256;

/// `f(scratch, i)` for every slot, in parallel, collected in slot order; each task gets its
/// own `scratch` from `init`.
pub fn par_map_with<S, T: Send>(
    n: usize,
    init: impl Fn() -> S + Sync + Send,
    f: impl Fn(&mut S, usize) -> T + Sync + Send,
) -> Vec<T> {
    if n < PARALLEL_MIN {
        let mut scratch = init();
        return (0..n).map(|i| f(&mut scratch, i)).collect();
    }
    (0..n)
        .into_par_iter()
        .with_min_len(MIN_TASK)
        .map_init(init, f)
        .collect()
}

/// `f(i)` for every slot, in parallel, collected in slot order.
pub fn par_map<T: Send>(n: usize, f: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    par_map_with(n, || (), |_, i| f(i))
}

/// `add(acc, i)` for every slot into accumulators from `init`, in parallel, joined by
/// `join`: for sums whose result does not depend on how the slots were split (exact sums,
/// minima, integer counts).
pub fn par_fold<S: Send>(
    n: usize,
    init: impl Fn() -> S + Sync + Send,
    add: impl Fn(&mut S, usize) + Sync + Send,
    join: impl Fn(&mut S, S) + Sync + Send,
) -> S {
    if n < PARALLEL_MIN {
        let mut acc = init();
        (0..n).for_each(|i| add(&mut acc, i));
        return acc;
    }
    // Each task adds a run of slots into one accumulator it holds by reference: rayon's own
    // `fold` moves the accumulator through every slot, which for an exact sum's kilobytes
    // costs more than the adding.
    let task = MIN_TASK * 16;
    (0..n.div_ceil(task))
        .into_par_iter()
        .map(|t| {
            let mut acc = init();
            (t * task..n.min((t + 1) * task)).for_each(|i| add(&mut acc, i));
            acc
        })
        .reduce(&init, |mut a, b| {
            join(&mut a, b);
            a
        })
}

/// `K` exact sums ([`ExactSum`]) over the slots, in parallel: `terms(i, sums)` adds slot
/// `i`'s terms.
pub fn par_sums<const K: usize>(
    n: usize,
    terms: impl Fn(usize, &mut [ExactSum; K]) + Sync + Send,
) -> [ExactSum; K] {
    par_fold(
        n,
        || [ExactSum::default(); K],
        |s, i| terms(i, s),
        |a, b| a.iter_mut().zip(&b).for_each(|(x, y)| x.join(y)),
    )
}

/// `f(i, &mut out[i])` for every slot, in parallel: a system writes its result straight into
/// its column.
pub fn par_fill<T: Send>(out: &mut [T], f: impl Fn(usize, &mut T) + Sync + Send) {
    if out.len() < PARALLEL_MIN {
        for (i, o) in out.iter_mut().enumerate() {
            f(i, o);
        }
        return;
    }
    out.par_iter_mut()
        .with_min_len(MIN_TASK)
        .enumerate()
        .for_each(|(i, o)| f(i, o));
}

/// `out[i] = f(i)` for the `rows` given (distinct, in any order), in parallel; for every
/// slot when `None`. The work is the rows' whatever the column's length.
pub fn par_set_rows<T: Send>(
    out: &mut [T],
    rows: Option<&[u32]>,
    f: impl Fn(usize) -> T + Sync + Send,
) {
    let Some(rows) = rows else {
        return par_fill(out, |i, o| *o = f(i));
    };
    let values = par_map(rows.len(), |k| f(rows[k] as usize));
    for (&i, v) in rows.iter().zip(values) {
        out[i as usize] = v;
    }
}

/// The `rows` given, or every slot of `n` when `None`.
pub fn each_row(n: usize, rows: Option<&[u32]>) -> impl Iterator<Item = usize> + '_ {
    let (all, some) = match rows {
        None => (Some(0..n), None),
        Some(rows) => (None, Some(rows.iter().map(|&i| i as usize))),
    };
    all.into_iter().flatten().chain(some.into_iter().flatten())
}

/// `f(i, &mut a[i], &mut b[i])` for every slot, in parallel: two columns written together.
pub fn par_fill2<A: Send, B: Send>(
    a: &mut [A],
    b: &mut [B],
    f: impl Fn(usize, &mut A, &mut B) + Sync + Send,
) {
    if a.len() < PARALLEL_MIN {
        for (i, (x, y)) in a.iter_mut().zip(b.iter_mut()).enumerate() {
            f(i, x, y);
        }
        return;
    }
    a.par_iter_mut()
        .zip(b.par_iter_mut())
        .with_min_len(MIN_TASK)
        .enumerate()
        .for_each(|(i, (x, y))| f(i, x, y));
}

/// `f(i, &mut a[i], &mut b[i], &mut c[i])` for every slot, in parallel.
pub fn par_fill3<A: Send, B: Send, C: Send>(
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    f: impl Fn(usize, &mut A, &mut B, &mut C) + Sync + Send,
) {
    if a.len() < PARALLEL_MIN {
        for (i, ((x, y), z)) in a.iter_mut().zip(b.iter_mut()).zip(c.iter_mut()).enumerate() {
            f(i, x, y, z);
        }
        return;
    }
    (a.par_iter_mut(), b.par_iter_mut(), c.par_iter_mut())
        .into_par_iter()
        .with_min_len(MIN_TASK)
        .enumerate()
        .for_each(|(i, (x, y, z))| f(i, x, y, z));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{AxisBoundary, encode};
    use glam::DVec2;

    #[test]
    fn blocks_hold_the_pairs_in_list_order_with_the_last_repeated() {
        // Slot 0 near the corner of a periodic box: its neighbours are rows and images.
        let x: Vec<DVec2> = (0..9)
            .map(|k| DVec2::new(0.05 + 0.1 * k as f64, 0.02 + 0.07 * (k % 3) as f64))
            .collect();
        let v: Vec<DVec2> = (0..9)
            .map(|k| DVec2::new(k as f64, -0.5 * k as f64))
            .collect();
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let domain = Domain::new([periodic, periodic, AxisBoundary::Open]);
        for count in [1, 4, 6, 8] {
            let entries: Vec<u32> = (1..=count).map(|j| encode(j, (j % 2) as u32)).collect();
            let list = NeighbourList {
                offsets: vec![0, count as u32],
                entries,
                reach_h: vec![1.0],
                ..NeighbourList::default()
            };
            let ctx = PairContext::new(&x, &v, &list, &domain);
            let mut pairs = Vec::new();
            ctx.for_each_pair(0, |p| pairs.push(p));
            let mut blocks = Vec::new();
            ctx.for_each_block(0, |b| blocks.push(*b));
            assert_eq!(blocks.len(), count.div_ceil(LANES));
            let mut k = 0;
            for b in &blocks {
                for l in 0..LANES {
                    let want = &pairs[(k + l).min(k + b.n - 1)];
                    let got = b.pair::<DVec2>(l);
                    assert_eq!(
                        (got.j, got.dx, got.r, got.dv),
                        (want.j, want.dx, want.r, want.dv)
                    );
                }
                k += b.n;
            }
            assert_eq!(k, count);
        }
    }

    #[test]
    fn set_rows_writes_the_rows_given_and_only_those_at_any_count() {
        for n in [10, 3 * PARALLEL_MIN] {
            let rows: Vec<u32> = (0..n as u32).rev().filter(|i| i % 3 == 1).collect();
            let mut out = vec![-1.0; n];
            par_set_rows(&mut out, Some(&rows), |i| 2.0 * i as f64);
            for (i, &o) in out.iter().enumerate() {
                assert_eq!(o, if i % 3 == 1 { 2.0 * i as f64 } else { -1.0 });
            }
            par_set_rows(&mut out, None, |i| i as f64);
            assert!(out.iter().enumerate().all(|(i, &o)| o == i as f64));
        }
    }
}
