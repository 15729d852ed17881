//! Neighbour search: the symmetric lists `{ j : |x_i - x_j| < s_K (1 + margin) max(h_i, h_j) }`
//! (`s_K h` the kernel's support), periodic and mirror images included, from one walk of the
//! tree per leaf.
//!
//! The lists are symmetric (j lists i when i lists j, with the same image), which is what lets
//! a gather-only loop conserve momentum. The margin lets `h` grow that much in the density
//! iteration without a new search.
//!
//! With individual time steps ([`crate::blocks`]) the rows listed are the active particles,
//! and with `limiter: 0` their neighbours too: the density solves every listed row, the forces
//! and kicks only the active ones. On several ranks a neighbour that is a ghost is listed by
//! its owner, told so by the rank whose active particle names it ([`mark_owners`]). The search
//! also gives the listed rows as an index list and the rows they reach (the listed ones and
//! every row their lists name, [`NeighbourList::reached`]), so that the systems after it
//! work on those and not on every row.
//!
//! Which particles a list holds, and in what order, does not depend on the tree: each
//! candidate is tested at its image nearest the leaf ([`Domain::image_near`]), which is the
//! same point from any leaf it may be a neighbour in, and the lists run in row order. So a
//! rank holding a part of the particles and their ghosts ([`crate::halo`]) lists the same
//! neighbours as one process.
//!
//! Reads: `Position, SmoothingLength, BlockStep`, `Tree`, `Domain`, `Hydro`
//! (`neighbour_margin`), `BlockClock`, `Integrator` (`limiter`), `Halo` and `Ranks` (several
//! ranks). Writes: `NeighbourList`.

use crate::blocks::{BlockClock, BlockStep};
use crate::components::{Position, SmoothingLength, values};
use crate::dim::Vector;
use crate::domain::{Domain, MAX_PARTICLES, decode, encode};
use crate::halo::{Halo, mark_owners, owned_mask};
use crate::hydro::settings::Hydro;
use crate::integrator::Integrator;
use crate::kernel::Kernel;
use crate::lanes::with_avx;
use crate::ranks::Ranks;
use crate::resources::{NeighbourList, Timings};
use crate::table::{Gas, one_table};
use crate::tree::{Reach, Tree};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use rayon::prelude::*;
use std::time::Instant;

pub const NAME: &str = "neighbours";

/// Leaves per parallel task; the lists are concatenated in leaf order, so their layout does
/// not depend on the thread count.
const LEAVES_PER_TASK: usize = 32;

/// Where the neighbours are searched: the tree and the boundaries' images.
#[derive(SystemParam)]
pub struct Space<'w, V: Vector> {
    tree: Res<'w, Tree<V>>,
    domain: Res<'w, Domain<V>>,
    /// Several ranks: the lists are built for this rank's own rows only.
    halo: Option<Res<'w, Halo>>,
    ranks: Res<'w, Ranks>,
}

/// The second search of an evaluation, for the `h` the density found when some particle
/// outgrew its list: the tree's `hmax` refreshed, the same rows listed.
pub fn search_again<V: Vector, K: Kernel>(
    (x, h): (&[V], &[f64]),
    tree: &mut Tree<V>,
    domain: &Domain<V>,
    margin: f64,
    list: &mut NeighbourList,
) {
    tree.update_hmax(h);
    let rows = list.rows.take();
    build::<V, K>((x, h), tree, domain, margin, rows.as_deref(), list);
}

pub fn neighbours<V: Vector, K: Kernel>(
    gas: Query<(&Position<V>, &SmoothingLength, &BlockStep), Gas>,
    space: Space<V>,
    hydro: Res<Hydro>,
    clock: Res<BlockClock>,
    integrator: Res<Integrator>,
    mut list: ResMut<NeighbourList>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let (tree, domain) = (&*space.tree, &*space.domain);
    let (x, h, steps) = one_table(gas.contiguous_iter()).unwrap_or((&[], &[], &[]));
    let (x, h) = (values(x), values(h));
    let margin = hydro.neighbour_margin;
    let active = match (clock.active_rows(steps), owned_mask(space.halo.as_deref())) {
        (active, None) => active,
        (None, Some(owned)) => Some(owned.to_vec()),
        (Some(active), Some(owned)) => {
            Some(active.iter().zip(owned).map(|(a, o)| *a && *o).collect())
        }
    };
    build::<V, K>((x, h), tree, domain, margin, active.as_deref(), &mut list);
    if let Some(active) = active.filter(|_| integrator.refreshes_neighbours()) {
        let mut rows = with_neighbours(active, &list);
        if let Some(halo) = space.halo.as_deref() {
            // A ghost's density is its owner's to solve.
            mark_owners(&space.ranks, halo, &mut rows);
            for (row, own) in rows.iter_mut().zip(&halo.owned) {
                *row &= own;
            }
        }
        build::<V, K>((x, h), tree, domain, margin, Some(&rows), &mut list);
    }
    timings.record(NAME, start);
}

/// The `rows` listed and every particle their lists name: the search's reached rows.
fn with_neighbours(mut rows: Vec<bool>, list: &NeighbourList) -> Vec<bool> {
    for &j in &list.reached {
        rows[j as usize] = true;
    }
    rows
}

/// A task's listed rows with their counts, and their entries.
type Listed = (Vec<(u32, u32)>, Vec<u32>);

/// Build the lists for the current `h` (the tree's `hmax` must be up to date), of the
/// `active` rows only when given.
///
/// One walk per tree leaf collects the candidates of all its particles (everything within
/// the leaf's half-diagonal plus the reach), each resolved once to the image position nearest
/// the leaf, and each particle then keeps the candidates within its reach. A pair at the very
/// edge of the reach may round differently from its two ends; that cannot matter, since the
/// kernel vanishes there (`s_K (1 + margin) h >= s_K h`).
pub fn build<V: Vector, K: Kernel>(
    (x, h): (&[V], &[f64]),
    tree: &Tree<V>,
    domain: &Domain<V>,
    margin: f64,
    active: Option<&[bool]>,
    list: &mut NeighbourList,
) {
    let wanted = |i: usize| active.is_none_or(|a| a[i]);
    let n = x.len();
    assert!(n <= MAX_PARTICLES, "more than {MAX_PARTICLES} particles");
    let scale = K::support(V::D) * (1.0 + margin);
    let hmax = tree.nodes.first().map_or(0.0, |root| root.hmax);
    let leaves = tree.leaves();
    let chunks: Vec<Listed> = leaves
        .par_chunks(LEAVES_PER_TASK)
        .map(|chunk| {
            let mut counts = Vec::new();
            let mut entries = Vec::new();
            let mut points = Vec::new();
            let mut candidates = Vec::new();
            let mut near = Near::default();
            for &leaf in chunk {
                let node = &tree.nodes[leaf];
                let rows = node.start as usize..node.end as usize;
                if !rows.clone().any(wanted) {
                    continue;
                }
                let centre = (node.lo + node.hi) * 0.5;
                let half = (node.hi - node.lo) * 0.5;
                // Rounding slack, so the candidates are a superset of what the test keeps.
                let reach = scale * node.hmax * (1.0 + 1e-9);
                let pad = half.norm2().sqrt();
                domain.query_points(centre, pad + reach.max(scale * hmax), &mut points);
                candidates.clear();
                for &(q, image) in &points {
                    // The image of the leaf's box: shifted or mirrored, it keeps its extent.
                    let box_reach = Reach {
                        radius: reach,
                        scale,
                    };
                    tree.walk_box((x, h), (q - half, q + half), box_reach, |j| {
                        candidates.push(encode(j, image))
                    });
                }
                if points.len() > 1 {
                    candidates.sort_unstable();
                    candidates.dedup();
                }
                near.resolve(&candidates, |c| {
                    let (j, image) = decode(c);
                    (domain.image_near(centre, x[j], image), scale * h[j])
                });
                for i in rows.filter(|&i| wanted(i)) {
                    let kept = near.within(x[i], scale * h[i], encode(i, 0));
                    entries.extend_from_slice(kept);
                    counts.push((i as u32, kept.len() as u32));
                }
            }
            (counts, entries)
        })
        .collect();
    assemble(list, chunks, h, margin);
    if active.is_some() {
        list.mark_reached(n);
    } else {
        list.reached.clear();
    }
    list.rows = active.map(<[bool]>::to_vec);
}

/// A leaf's candidates, each at its image nearest the leaf with its reach, one array per
/// coordinate ([`crate::lanes`]), and the buffers that one particle's neighbours among them
/// are marked and gathered in.
#[derive(Default)]
struct Near<V> {
    codes: Vec<u32>,
    x: [Vec<f64>; 3],
    reach: Vec<f64>,
    d2: Vec<f64>,
    inside: Vec<bool>,
    kept: Vec<u32>,
    _dimension: std::marker::PhantomData<V>,
}

impl<V: Vector> Near<V> {
    fn resolve(&mut self, candidates: &[u32], at: impl Fn(u32) -> (V, f64)) {
        self.codes.clear();
        self.x.iter_mut().for_each(Vec::clear);
        self.reach.clear();
        for &c in candidates {
            let (x, r) = at(c);
            self.codes.push(c);
            for a in 0..V::D {
                self.x[a].push(x.get(a));
            }
            self.reach.push(r);
        }
        self.d2.resize(candidates.len(), 0.0);
        self.inside.resize(candidates.len(), false);
        self.kept.resize(candidates.len(), 0);
    }

    /// The candidates within `max(ri, r_j)` of `xi`, other than `own`, in candidate order:
    /// the distances tested side by side, then the codes of those inside gathered without a
    /// branch (about a third are kept, at random), each stored and the end moved past it
    /// only when kept.
    fn within(&mut self, xi: V, ri: f64, own: u32) -> &[u32] {
        with_avx(
            #[inline(always)]
            || {
                mark_inside(
                    (xi, ri),
                    (&self.x, &self.reach),
                    &mut self.d2,
                    &mut self.inside,
                )
            },
        );
        let mut n = 0;
        for (&c, &inside) in self.codes.iter().zip(&self.inside) {
            self.kept[n] = c;
            n += (inside & (c != own)) as usize;
        }
        &self.kept[..n]
    }
}

/// `inside[j] = |xi - x_j|^2 < max(ri, reach_j)^2`, the squared distance summed axis by axis
/// in `d2`, as `Vector::norm2` sums it.
#[inline(always)]
fn mark_inside<V: Vector>(
    (xi, ri): (V, f64),
    (x, reach): (&[Vec<f64>; 3], &[f64]),
    d2: &mut [f64],
    inside: &mut [bool],
) {
    for (a, x) in x.iter().enumerate().take(V::D) {
        let xa = xi.get(a);
        for (d2, &xj) in d2.iter_mut().zip(x) {
            let d = xa - xj;
            *d2 = if a == 0 { d * d } else { *d2 + d * d };
        }
    }
    for ((inside, &d2), &rj) in inside.iter_mut().zip(&*d2).zip(reach) {
        let r = ri.max(rj);
        *inside = d2 < r * r;
    }
}

/// The lists of the tasks' chunks, in order, into `list`: the offsets of the rows not listed
/// repeat the last listed row's end (empty lists); the listed rows and their `reach_h`.
fn assemble(list: &mut NeighbourList, chunks: Vec<Listed>, h: &[f64], margin: f64) {
    let n = h.len();
    list.offsets.clear();
    list.offsets.resize(n + 1, 0);
    list.entries.clear();
    list.listed_rows.clear();
    list.reach_h.resize(n, 0.0);
    let (mut total, mut unset) = (0u32, 0usize);
    for (counts, entries) in chunks {
        for (i, c) in counts {
            let i = i as usize;
            list.offsets[unset..=i].fill(total);
            total += c;
            unset = i + 1;
            list.listed_rows.push(i as u32);
            // Read for the listed rows only (the density's test of an outgrown list).
            list.reach_h[i] = h[i] * (1.0 + margin);
        }
        list.entries.extend_from_slice(&entries);
    }
    list.offsets[unset..].fill(total);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{ParticleId, ParticleInit};
    use crate::domain::AxisBoundary;
    use crate::kernel::CubicSpline;
    use crate::systems::tree_rebuild::tree_rebuild;
    use crate::testing::{block_mid_cycle, world_with};
    use glam::DVec2;

    /// A leaf's filter keeps, in candidate order, exactly the candidates the scalar test
    /// `(xi - xj).norm2() < max(ri, rj)^2` keeps, the particle itself left out, in 1D, 2D and
    /// 3D, with candidate counts that fill the lanes and leave a remainder.
    #[test]
    fn the_side_by_side_filter_keeps_what_the_scalar_test_keeps() {
        fn one<V: Vector>(seed: u64) {
            let (mut kept, mut tested) = (0, 0);
            let mut s = seed;
            let mut next = move || crate::testing::lcg(&mut s);
            for count in [0, 1, 3, 4, 5, 64, 131] {
                let x: Vec<V> = (0..count).map(|_| V::from_fn(|_| next())).collect();
                let reach: Vec<f64> = (0..count).map(|_| 0.2 + 0.4 * next()).collect();
                let codes: Vec<u32> = (0..count as u32)
                    .map(|j| encode(j as usize, j % 3))
                    .collect();
                let mut near = Near::<V>::default();
                near.resolve(&codes, |c| (x[decode(c).0], reach[decode(c).0]));
                for i in 0..count {
                    let (xi, ri, own) = (x[i], 0.1 + 0.5 * next(), codes[i]);
                    let expect: Vec<u32> = (0..count)
                        .filter(|&j| {
                            let r = ri.max(reach[j]);
                            (xi - x[j]).norm2() < r * r && codes[j] != own
                        })
                        .map(|j| codes[j])
                        .collect();
                    assert_eq!(
                        near.within(xi, ri, own),
                        &expect[..],
                        "{count} candidates, row {i}"
                    );
                    (kept, tested) = (kept + expect.len(), tested + count);
                }
            }
            // Both outcomes occur.
            assert!(
                kept > tested / 10 && kept < tested * 9 / 10,
                "{kept} of {tested}"
            );
        }
        one::<crate::dim::DVec1>(1);
        one::<DVec2>(2);
        one::<glam::DVec3>(3);
    }

    fn random_set(n: usize, seed: u64) -> Vec<ParticleInit<DVec2>> {
        let mut s = seed;
        let mut next = move || crate::testing::lcg(&mut s);
        (0..n)
            .map(|k| ParticleInit {
                id: k as u64,
                x: DVec2::new(next(), next()),
                v: DVec2::ZERO,
                m: 1.0,
                u: 1.0,
                h: 0.01 + 0.04 * next(),
            })
            .collect()
    }

    /// The table's rows: `(id, x, h)`.
    struct Rows {
        id: Vec<u64>,
        x: Vec<DVec2>,
        h: Vec<f64>,
    }

    fn rows(world: &mut World) -> Rows {
        let mut q = world.query::<(&ParticleId, &Position<DVec2>, &SmoothingLength)>();
        let (mut id, mut x, mut h) = (Vec::new(), Vec::new(), Vec::new());
        for (i, xi, hi) in q.iter(world) {
            id.push(i.0);
            x.push(xi.0);
            h.push(hi.0);
        }
        Rows { id, x, h }
    }

    /// Brute-force symmetric neighbour sets, with images, as sorted (id, image) pairs.
    fn brute(p: &Rows, domain: &Domain<DVec2>, margin: f64) -> Vec<Vec<(u64, u32)>> {
        let images: Vec<u32> = match domain.axis(0) {
            AxisBoundary::Wall { .. } => vec![0, 1, 2],
            _ => vec![0],
        };
        (0..p.x.len())
            .map(|i| {
                let mut out = Vec::new();
                for j in 0..p.x.len() {
                    for &img in &images {
                        if i == j && img == 0 {
                            continue;
                        }
                        let r = domain.separation(p.x[i], p.x[j], img).length();
                        if r < 2.0 * (1.0 + margin) * p.h[i].max(p.h[j]) {
                            out.push((p.id[j], img));
                        }
                    }
                }
                out.sort();
                out
            })
            .collect()
    }

    fn check(domain: Domain<DVec2>, seed: u64) {
        let init = random_set(1500, seed);
        let mut world = world_with(&init, domain.clone());
        let mut schedule = Schedule::default();
        schedule.add_systems((tree_rebuild::<DVec2>, neighbours::<DVec2, CubicSpline>).chain());
        schedule.run(&mut world);
        let p = rows(&mut world);
        let list = world.resource::<NeighbourList>();
        let margin = world.resource::<Hydro>().neighbour_margin;
        let expect = brute(&p, &domain, margin);
        for (i, expect_i) in expect.iter().enumerate() {
            let mut got: Vec<(u64, u32)> = list
                .of(i)
                .iter()
                .map(|&e| {
                    let (j, img) = decode(e);
                    (p.id[j], img)
                })
                .collect();
            got.sort();
            assert_eq!(&got, expect_i, "particle {}", p.id[i]);
        }
        assert!(list.mean_count() > 5.0);
    }

    /// With every third particle active (block steps with `limiter`): the rows listed, and each
    /// listed row's list against brute force.
    fn listed_under_block_steps(limiter: u32) -> (Vec<bool>, Vec<bool>) {
        let init = random_set(1500, 4);
        let domain = Domain::open();
        let mut world = world_with(&init, domain.clone());
        block_mid_cycle(&mut world, limiter, |id| id.is_multiple_of(3));
        let mut schedule = Schedule::default();
        schedule.add_systems((tree_rebuild::<DVec2>, neighbours::<DVec2, CubicSpline>).chain());
        schedule.run(&mut world);
        let p = rows(&mut world);
        let list = world.resource::<NeighbourList>();
        let expect = brute(&p, &domain, world.resource::<Hydro>().neighbour_margin);
        let active: Vec<bool> = p.id.iter().map(|id| id.is_multiple_of(3)).collect();
        let mut listed = vec![false; p.x.len()];
        for (i, expect_i) in expect.iter().enumerate() {
            let mut got: Vec<(u64, u32)> = list
                .of(i)
                .iter()
                .map(|&e| (p.id[decode(e).0], decode(e).1))
                .collect();
            got.sort();
            listed[i] = list.listed(i);
            if listed[i] {
                assert!(!got.is_empty());
                assert_eq!(&got, expect_i, "particle {}", p.id[i]);
            } else {
                assert!(got.is_empty(), "particle {}", p.id[i]);
            }
        }
        // What the lists should have named: the active rows and their brute-force neighbours.
        let mut near_active = active.clone();
        for (i, expect_i) in expect.iter().enumerate() {
            if active[i] {
                for &(id, _) in expect_i {
                    near_active[p.id.iter().position(|&k| k == id).unwrap()] = true;
                }
            }
        }
        assert_eq!(limiter == 0, listed != active);
        // The listed rows as an index list, and the rows they reach: each once, the listed
        // rows and every row their lists name.
        let rows: Vec<u32> = (0..listed.len() as u32)
            .filter(|&i| listed[i as usize])
            .collect();
        assert_eq!(list.listed_rows(), Some(&rows[..]));
        let mut reached = list.reached_rows().unwrap().to_vec();
        reached.sort_unstable();
        let mut expect: Vec<u32> = rows.clone();
        for &i in &rows {
            expect.extend(list.of(i as usize).iter().map(|&e| decode(e).0 as u32));
        }
        expect.sort_unstable();
        expect.dedup();
        assert_eq!(reached, expect);
        assert!(reached.len() > rows.len());
        assert!(list.seen.iter().all(|s| !s));
        (listed, if limiter == 0 { near_active } else { active })
    }

    #[test]
    fn with_individual_steps_only_the_active_particles_get_lists() {
        let (listed, expected) = listed_under_block_steps(2);
        assert_eq!(listed, expected);
    }

    #[test]
    fn with_limiter_zero_the_active_particles_neighbours_get_lists_too() {
        let (listed, expected) = listed_under_block_steps(0);
        assert_eq!(listed, expected);
        let (all, some) = (listed.len(), listed.iter().filter(|&&l| l).count());
        assert!(some > all / 3 && some < all, "{some} of {all}");
    }

    #[test]
    fn equal_brute_force_open() {
        check(Domain::open(), 1);
    }

    #[test]
    fn equal_brute_force_periodic() {
        check(
            Domain::new([
                AxisBoundary::Periodic { min: 0.0, max: 1.0 },
                AxisBoundary::Periodic { min: 0.0, max: 1.0 },
                AxisBoundary::Open,
            ]),
            2,
        );
    }

    #[test]
    fn equal_brute_force_walls() {
        check(
            Domain::new([
                AxisBoundary::Wall {
                    min: Some(0.0),
                    max: Some(1.0),
                },
                AxisBoundary::Open,
                AxisBoundary::Open,
            ]),
            3,
        );
    }
}
