//! The one neighbour loop every pair-loop system runs.
//!
//! A system supplies a pure function of one pair (the pair terms of [`crate::hydro`]); the
//! loop resolves the neighbour's image (periodic or mirrored), computes the separation and
//! relative velocity, and the slots run in parallel. Each slot sums its own pairs in list
//! order, so results do not depend on the number of threads.

use crate::dim::Vector;
use crate::domain::{Domain, decode};
use crate::resources::NeighbourList;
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
            let (j, image) = decode(entry);
            let dx = self.domain.separation(xi, self.x[j], image);
            let dv = vi - self.domain.image_velocity(self.v[j], image);
            f(Pair {
                j,
                dx,
                r: dx.norm2().sqrt(),
                dv,
            });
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
