//! The field of one target group from its interaction lists, [`LANES`] targets at a time.
//!
//! Each source (an accepted node's multipole or an opened leaf's particle) is loaded once and
//! applied to `LANES` targets held side by side in registers, so the compiler turns the lane
//! loops into vector instructions (`sqrt` and `div` included). Every target still adds its
//! terms in the list order with the scalar arithmetic of [`Moments::field`] and the Newtonian
//! pair, so the result is the same to the last bit with and without vector instructions (on
//! x86-64 the same code is compiled a second time for AVX and chosen at run time). Only pairs
//! within softening reach differ from the scalar sum, by round-off: their kernel is evaluated
//! without branches or divisions ([`softening::softened_select`]).

// Lane and axis loops index several arrays by the same counter: the form the vectoriser takes.
#![allow(clippy::needless_range_loop)]

use super::multipole::{Moments, slot};
use super::{Softening, Sources, softening};
use crate::dim::Vector;
use crate::lanes::{LANES, with_avx};
use std::ops::Range;

/// One target group's walk: the accepted nodes' moments and the opened leaves' particle
/// ranges (flagged when some pair may be within softening reach), in walk order, with the
/// particles and the targets (tree indices, in the order their results are appended).
pub struct Group<'a, V: Vector> {
    pub nodes: &'a [Moments<V>],
    pub ranges: &'a [(u32, u32, bool)],
    pub src: Sources<'a, V>,
    pub softening: Softening,
    pub quadrupole: bool,
    pub targets: &'a [usize],
}

/// Append `(a_i, phi_i) / G` of the group's targets to `out`.
pub fn group_field<V: Vector>(g: &Group<V>, out: &mut Vec<(V, f64)>) {
    with_avx(
        #[inline(always)]
        || group_field_lanes(g, out),
    );
}

/// Per-lane target index, position, softening length, acceleration and potential of up to
/// [`LANES`] targets.
struct Block {
    target: [usize; LANES],
    x: [[f64; LANES]; 3],
    eps: [f64; LANES],
    inv_eps: [f64; LANES],
    acc: [[f64; LANES]; 3],
    phi: [f64; LANES],
}

impl Block {
    /// The particles `target` of `src`, one per lane, with their positions and softening
    /// lengths; the sums zero.
    #[inline(always)]
    fn load<V: Vector>(src: Sources<V>, softening: Softening, target: [usize; LANES]) -> Self {
        let mut b = Block {
            target,
            x: [[0.0; LANES]; 3],
            eps: [0.0; LANES],
            inv_eps: [0.0; LANES],
            acc: [[0.0; LANES]; 3],
            phi: [0.0; LANES],
        };
        for l in 0..LANES {
            b.eps[l] = softening.length(src.h[target[l]]);
            b.inv_eps[l] = 1.0 / b.eps[l];
            let xi = src.x[target[l]];
            for a in 0..V::D {
                b.x[a][l] = xi.get(a);
            }
        }
        b
    }
}

/// [`group_field`] with one softening length for all (`FIXED`) or each particle's own.
#[inline(always)]
fn group_field_lanes<V: Vector>(g: &Group<V>, out: &mut Vec<(V, f64)>) {
    match g.softening {
        Softening::Fixed(_) => group_field_with::<V, true>(g, out),
        Softening::Adaptive => group_field_with::<V, false>(g, out),
    }
}

#[inline(always)]
fn group_field_with<V: Vector, const FIXED: bool>(g: &Group<V>, out: &mut Vec<(V, f64)>) {
    let (src, softening, targets) = (g.src, g.softening, g.targets);
    let mut start = 0;
    while start < targets.len() {
        let n = LANES.min(targets.len() - start);
        // Short blocks repeat their last target in the spare lanes, whose results are dropped.
        let mut b = Block::load(
            src,
            softening,
            std::array::from_fn(|l| targets[start + l.min(n - 1)]),
        );
        if g.quadrupole {
            for mom in g.nodes {
                node::<V, true>(mom, &mut b);
            }
        } else {
            for mom in g.nodes {
                node::<V, false>(mom, &mut b);
            }
        }
        for &(s, e, soft) in g.ranges {
            let (s, e) = (s as usize, e as usize);
            if !soft {
                // Every pair Newtonian, and no target is in this leaf.
                for j in s..e {
                    newtonian::<V>(src.x[j], src.m[j], &mut b);
                }
                continue;
            }
            for j in s..e {
                softened::<V, FIXED>(j, src.x[j], src.m[j], softening.length(src.h[j]), &mut b);
            }
        }
        out.extend((0..n).map(|l| (V::from_fn(|a| b.acc[a][l]), b.phi[l])));
        start += n;
    }
}

/// One leaf's pair sums in the fast multipole method: with itself, and with its partner
/// leaves (`(start, end, soft)` ranges of particles disjoint from it, `soft` when some pair may
/// be within softening reach), each pair of particles evaluated once for both ends.
pub struct Mutual<'a, V: Vector> {
    pub src: Sources<'a, V>,
    pub softening: Softening,
    /// The leaf's particles.
    pub own: (u32, u32),
    /// Whether the leaf's own pairs are summed.
    pub with_itself: bool,
    pub partners: &'a [(u32, u32, bool)],
}

/// Append to `out` the `(a_i, phi_i) / G` of the leaf's particles, then the reactions on the
/// partners' particles, in the order of `partners`. The leaf's particles are `LANES` at a time
/// in registers, as in [`group_field`]; each partner particle's reaction is summed lane by
/// lane in `lanes` and the lanes added in order at the end, so the pull of `i` on `j` is
/// the negative of that of `j` on `i`, to the bit.
pub fn mutual_field<V: Vector>(
    g: &Mutual<V>,
    lanes: &mut Vec<[[f64; LANES]; 4]>,
    out: &mut Vec<(V, f64)>,
) {
    with_avx(
        #[inline(always)]
        || mutual_field_lanes(g, lanes, out),
    );
}

#[inline(always)]
fn mutual_field_lanes<V: Vector>(
    g: &Mutual<V>,
    lanes: &mut Vec<[[f64; LANES]; 4]>,
    out: &mut Vec<(V, f64)>,
) {
    match g.softening {
        Softening::Fixed(_) => mutual_field_with::<V, true>(g, lanes, out),
        Softening::Adaptive => mutual_field_with::<V, false>(g, lanes, out),
    }
}

#[inline(always)]
fn mutual_field_with<V: Vector, const FIXED: bool>(
    g: &Mutual<V>,
    lanes: &mut Vec<[[f64; LANES]; 4]>,
    out: &mut Vec<(V, f64)>,
) {
    let (src, softening) = (g.src, g.softening);
    let (s0, e0) = (g.own.0 as usize, g.own.1 as usize);
    let rows: usize = g.partners.iter().map(|&(s, e, _)| (e - s) as usize).sum();
    lanes.resize(rows, [[0.0; LANES]; 4]);
    let mut start = s0;
    while start < e0 {
        let n = LANES.min(e0 - start);
        let mut b = Block::load(
            src,
            softening,
            std::array::from_fn(|l| start + l.min(n - 1)),
        );
        // The spare lanes of a short block weigh nothing on the partners.
        let m: [f64; LANES] = std::array::from_fn(|l| if l < n { src.m[start + l] } else { 0.0 });
        if g.with_itself {
            for j in s0..e0 {
                softened::<V, FIXED>(j, src.x[j], src.m[j], softening.length(src.h[j]), &mut b);
            }
        }
        let first = start == s0;
        let mut row = 0;
        for &(s, e, soft) in g.partners {
            let rows = &mut lanes[row..row + (e - s) as usize];
            row += (e - s) as usize;
            let sources = s as usize..e as usize;
            match (soft, first) {
                (false, true) => {
                    partner::<V, false, true, FIXED>(src, softening, sources, &m, &mut b, rows)
                }
                (false, false) => {
                    partner::<V, false, false, FIXED>(src, softening, sources, &m, &mut b, rows)
                }
                (true, true) => {
                    partner::<V, true, true, FIXED>(src, softening, sources, &m, &mut b, rows)
                }
                (true, false) => {
                    partner::<V, true, false, FIXED>(src, softening, sources, &m, &mut b, rows)
                }
            }
        }
        out.extend((0..n).map(|l| (V::from_fn(|a| b.acc[a][l]), b.phi[l])));
        start += n;
    }
    out.extend(lanes.iter().map(|sum| {
        let total = |q: usize| sum[q][1..].iter().fold(sum[q][0], |t, v| t + v);
        (V::from_fn(total), total(3))
    }));
}

/// The pulls between a block of the leaf's particles (masses `m`, zero in spare lanes) and
/// the partner particles `sources`: on the block into `b`, on each source into its `rows`
/// lane sums (written by the leaf's `FIRST` block, added by the others).
#[inline(always)]
fn partner<V: Vector, const SOFT: bool, const FIRST: bool, const FIXED: bool>(
    src: Sources<V>,
    softening: Softening,
    sources: Range<usize>,
    m: &[f64; LANES],
    b: &mut Block,
    rows: &mut [[[f64; LANES]; 4]],
) {
    let d = V::D;
    for (j, row) in sources.zip(rows) {
        let c = padded(src.x[j]);
        let mj = src.m[j];
        let (ej, inv_ej) = if SOFT {
            let e = softening.length(src.h[j]);
            (e, 1.0 / e)
        } else {
            (0.0, 0.0)
        };
        for l in 0..LANES {
            let (dx, r2) = separation::<V>(b, l, &c);
            let (k, p) = if SOFT {
                pair_kernel::<FIXED>(r2, b.eps[l], b.inv_eps[l], ej, inv_ej)
            } else {
                let inv_r = 1.0 / r2.sqrt();
                (inv_r * inv_r * inv_r, -inv_r)
            };
            for a in 0..d {
                b.acc[a][l] -= dx[a] * (mj * k);
                let on_j = dx[a] * (m[l] * k);
                row[a][l] = if FIRST { on_j } else { row[a][l] + on_j };
            }
            b.phi[l] += mj * p;
            row[3][l] = if FIRST {
                m[l] * p
            } else {
                row[3][l] + m[l] * p
            };
        }
    }
}

/// `(k, p)` of a pair at `r^2` with softening lengths `ei` and `ej` (and their inverses), as
/// `Sources::add_pairs` computes them: softened within reach of either kernel, Newtonian
/// beyond. With one length for all (`FIXED`) the mean of the two kernels is the one kernel,
/// to the bit, and it is evaluated once.
#[inline(always)]
fn pair_kernel<const FIXED: bool>(
    r2: f64,
    ei: f64,
    inv_ei: f64,
    ej: f64,
    inv_ej: f64,
) -> (f64, f64) {
    let r = r2.sqrt();
    let inv_r = 1.0 / r;
    let (ki, pi) = softening::softened_select(r, inv_r, ei, inv_ei);
    let (k, p, reach) = if FIXED {
        (ki, pi, 2.0 * ei)
    } else {
        let (kj, pj) = softening::softened_select(r, inv_r, ej, inv_ej);
        (0.5 * (ki + kj), 0.5 * (pi + pj), 2.0 * ei.max(ej))
    };
    if r2 >= reach * reach {
        (inv_r * inv_r * inv_r, -inv_r)
    } else {
        (k, p)
    }
}

/// The components of `v`, zero beyond its dimension.
#[inline(always)]
pub(super) fn padded<V: Vector>(v: V) -> [f64; 3] {
    [0, 1, 2].map(|a| if a < V::D { v.get(a) } else { 0.0 })
}

/// `r = x_l - c` of lane `l` and `|r|^2`, summed as `Vector::norm2` does.
#[inline(always)]
fn separation<V: Vector>(b: &Block, l: usize, c: &[f64; 3]) -> ([f64; 3], f64) {
    let mut r = [0.0; 3];
    for a in 0..V::D {
        r[a] = b.x[a][l] - c[a];
    }
    let mut r2 = r[0] * r[0];
    for a in 1..V::D {
        r2 += r[a] * r[a];
    }
    (r, r2)
}

/// The node's field on every lane, as [`Moments::field`] computes it.
#[inline(always)]
fn node<V: Vector, const QUADRUPOLE: bool>(mom: &Moments<V>, b: &mut Block) {
    let d = V::D;
    let c = padded(mom.com);
    for l in 0..LANES {
        let (r, r2) = separation::<V>(b, l, &c);
        let inv_r = 1.0 / r2.sqrt();
        let inv_r2 = inv_r * inv_r;
        let inv_r3 = inv_r * inv_r2;
        let mut acc = [0.0; 3];
        for a in 0..d {
            acc[a] = r[a] * (-mom.mass * inv_r3);
        }
        let mut phi = -mom.mass * inv_r;
        if QUADRUPOLE {
            let mut qr = [0.0; 3];
            for a in 0..d {
                qr[a] = mom.quad[slot(a, 0)] * r[0];
                for bb in 1..d {
                    qr[a] += mom.quad[slot(a, bb)] * r[bb];
                }
            }
            let mut rqr = r[0] * qr[0];
            for a in 1..d {
                rqr += r[a] * qr[a];
            }
            let inv_r5 = inv_r3 * inv_r2;
            for a in 0..d {
                acc[a] += qr[a] * inv_r5 - r[a] * (2.5 * rqr * inv_r5 * inv_r2);
            }
            phi -= 0.5 * rqr * inv_r5;
        }
        for a in 0..d {
            b.acc[a][l] += acc[a];
        }
        b.phi[l] += phi;
    }
}

/// The Newtonian pull of a particle `(xj, mj)` on every lane.
#[inline(always)]
fn newtonian<V: Vector>(xj: V, mj: f64, b: &mut Block) {
    let d = V::D;
    let c = padded(xj);
    for l in 0..LANES {
        let (dx, r2) = separation::<V>(b, l, &c);
        let inv_r = 1.0 / r2.sqrt();
        let m_inv_r = mj * inv_r;
        for a in 0..d {
            b.acc[a][l] -= dx[a] * (m_inv_r * inv_r * inv_r);
        }
        b.phi[l] -= m_inv_r;
    }
}

/// The pull of particle `j` (at `xj`, mass `mj`, softening length `ej`) on every lane, as
/// `Sources::add_pairs` computes it: softened within reach of either kernel, Newtonian beyond,
/// nothing on itself.
#[inline(always)]
fn softened<V: Vector, const FIXED: bool>(j: usize, xj: V, mj: f64, ej: f64, b: &mut Block) {
    let d = V::D;
    let c = padded(xj);
    let inv_ej = 1.0 / ej;
    for l in 0..LANES {
        let (dx, r2) = separation::<V>(b, l, &c);
        let (k, p) = pair_kernel::<FIXED>(r2, b.eps[l], b.inv_eps[l], ej, inv_ej);
        for a in 0..d {
            b.acc[a][l] -= dx[a] * (mj * k);
        }
        b.phi[l] += if j == b.target[l] { 0.0 } else { mj * p };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gravity::tests::lcg;
    use glam::{DVec2, DVec3};

    /// Seven targets (a full block and a short one) near the origin, with the particles of
    /// `far` ranges and nodes far away and `near` particles among the targets.
    struct Case<V: Vector> {
        x: Vec<V>,
        m: Vec<f64>,
        h: Vec<f64>,
        nodes: Vec<Moments<V>>,
    }

    fn case<V: Vector>(seed: u64) -> Case<V> {
        let mut s = seed;
        let mut x = Vec::new();
        for k in 0..40 {
            let scale = if k < 20 { 0.1 } else { 3.0 };
            x.push(V::from_fn(|_| {
                scale * (lcg(&mut s) - 0.5) + if k < 20 { 0.0 } else { 5.0 }
            }));
        }
        let m = (0..40).map(|_| 0.5 + lcg(&mut s)).collect();
        let h = (0..40).map(|_| 0.02 + 0.05 * lcg(&mut s)).collect();
        let nodes = (0..9)
            .map(|_| Moments {
                mass: 1.0 + lcg(&mut s),
                com: V::from_fn(|_| 4.0 * lcg(&mut s) - 8.0),
                quad: std::array::from_fn(|_| lcg(&mut s) - 0.5),
                bmax: 0.0,
                size: 0.0,
            })
            .collect();
        Case { x, m, h, nodes }
    }

    impl<V: Vector> Case<V> {
        fn sources(&self) -> Sources<'_, V> {
            Sources {
                x: &self.x,
                m: &self.m,
                h: &self.h,
            }
        }
    }

    /// The scalar sum in list order: each node's `Moments::field`, then the Newtonian pairs.
    fn scalar<V: Vector>(c: &Case<V>, i: usize, quadrupole: bool) -> (V, f64) {
        let (mut acc, mut phi) = (V::ZERO, 0.0);
        for mom in &c.nodes {
            let (a, p) = mom.field(c.x[i] - mom.com, quadrupole);
            acc += a;
            phi += p;
        }
        for j in 20..40 {
            let dx = c.x[i] - c.x[j];
            let inv_r = 1.0 / dx.norm2().sqrt();
            let m_inv_r = c.m[j] * inv_r;
            acc -= dx * (m_inv_r * inv_r * inv_r);
            phi -= m_inv_r;
        }
        (acc, phi)
    }

    fn far_field_is_the_scalar_sum_to_the_bit<V: Vector>() {
        let c = case::<V>(5);
        let src = c.sources();
        let ranges = [(20, 31, false), (31, 40, false)];
        let targets: Vec<usize> = (3..10).collect();
        for quadrupole in [false, true] {
            let g = Group {
                nodes: &c.nodes,
                ranges: &ranges,
                src,
                softening: Softening::Adaptive,
                quadrupole,
                targets: &targets,
            };
            let (mut dispatched, mut plain) = (Vec::new(), Vec::new());
            group_field(&g, &mut dispatched);
            group_field_lanes(&g, &mut plain);
            assert_eq!(dispatched.len(), 7);
            for (k, i) in (3..10).enumerate() {
                assert_eq!(dispatched[k], scalar(&c, i, quadrupole), "target {i}");
                assert_eq!(plain[k], dispatched[k]);
            }
        }
    }

    #[test]
    fn far_field_is_the_scalar_sum_to_the_bit_in_2d_and_3d() {
        far_field_is_the_scalar_sum_to_the_bit::<DVec2>();
        far_field_is_the_scalar_sum_to_the_bit::<DVec3>();
    }

    #[test]
    fn softened_pairs_match_the_scalar_pairs_and_skip_the_target_itself() {
        let c = case::<DVec3>(8);
        let src = c.sources();
        // The targets' own leaf, within softening reach, and a far leaf flagged as near; the
        // targets a scattered subset (the active particles of individual time steps).
        let ranges = [(0, 20, true), (20, 40, true)];
        let targets = [2, 3, 5, 6, 7, 11, 12];
        for soft in [Softening::Adaptive, Softening::Fixed(0.04)] {
            let g = Group {
                nodes: &[],
                ranges: &ranges,
                src,
                softening: soft,
                quadrupole: true,
                targets: &targets,
            };
            let mut out = Vec::new();
            group_field(&g, &mut out);
            assert_eq!(out.len(), targets.len());
            for (k, &i) in targets.iter().enumerate() {
                let (mut acc, mut phi) = (DVec3::ZERO, 0.0);
                src.add_pairs(soft, i, 0..40, &mut acc, &mut phi);
                assert!(
                    (out[k].0 - acc).length() <= 1e-13 * acc.length(),
                    "target {i}"
                );
                assert!((out[k].1 - phi).abs() <= 1e-13 * phi.abs(), "target {i}");
            }
        }
    }
    #[test]
    fn mutual_pairs_match_the_scalar_pairs_on_both_ends_and_cancel() {
        let c = case::<DVec3>(11);
        let src = c.sources();
        // A leaf of seven (a full block and a short one) with itself and three partners: one
        // within softening reach, two far; the partners' sizes not multiples of the lanes.
        let partners = [(7, 20, true), (20, 31, false), (31, 40, false)];
        for soft in [Softening::Adaptive, Softening::Fixed(0.04)] {
            let g = Mutual {
                src,
                softening: soft,
                own: (0, 7),
                with_itself: true,
                partners: &partners,
            };
            let (mut lane_sums, mut out) = (Vec::new(), Vec::new());
            mutual_field(&g, &mut lane_sums, &mut out);
            assert_eq!(out.len(), 40);
            let (mut momentum, mut scale) = (DVec3::ZERO, 0.0);
            for (i, (a, p)) in out.iter().enumerate() {
                // The leaf's particles feel everything; each partner's particles the leaf.
                let from = if i < 7 { 0..40 } else { 0..7 };
                let (mut acc, mut phi) = (DVec3::ZERO, 0.0);
                src.add_pairs(soft, i, from, &mut acc, &mut phi);
                assert!((*a - acc).length() <= 1e-13 * acc.length(), "particle {i}");
                assert!((p - phi).abs() <= 1e-13 * phi.abs(), "particle {i}");
                // Pairs within the leaf and between it and its partners: no net force.
                momentum += *a * c.m[i];
                scale += a.length() * c.m[i];
            }
            assert!(
                momentum.length() < 1e-15 * scale,
                "{}",
                momentum.length() / scale
            );
        }
    }

    #[test]
    fn one_softening_length_for_all_is_the_mean_kernel_to_the_bit() {
        let eps = 0.03;
        for k in 0..200 {
            // Within the kernel, across its support and beyond.
            let r2 = (0.001 + 0.0004 * k as f64).powi(2);
            let fixed = pair_kernel::<true>(r2, eps, 1.0 / eps, eps, 1.0 / eps);
            let mean = pair_kernel::<false>(r2, eps, 1.0 / eps, eps, 1.0 / eps);
            assert_eq!(fixed, mean, "r^2 = {r2}");
        }
    }
}
