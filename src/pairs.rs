//! The one neighbour-loop driver every pair-loop system calls.
//!
//! A system supplies a small function of one pair; the driver resolves the neighbour's image
//! (periodic or mirrored), computes the separation and relative velocity, and runs the slots
//! in parallel. Each slot sums its own pairs in list order, so results do not depend on the
//! number of threads.

use crate::dim::Vector;
use crate::domain::{Domain, decode};
use crate::particles::Particles;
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
    pub particles: &'a Particles<V>,
    pub neighbours: &'a NeighbourList,
    pub domain: &'a Domain<V>,
}

impl<V: Vector> PairContext<'_, V> {
    /// Call `f` for every neighbour of slot `i` (itself excluded).
    #[inline(always)]
    pub fn for_each_pair(&self, i: usize, mut f: impl FnMut(Pair<V>)) {
        let xi = self.particles.x[i];
        let vi = self.particles.v[i];
        for &entry in self.neighbours.of(i) {
            let (j, image) = decode(entry);
            let dx = self.domain.separation(xi, self.particles.x[j], image);
            let dv = vi - self.domain.image_velocity(self.particles.v[j], image);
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
