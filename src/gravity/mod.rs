//! Self-gravity by a Barnes-Hut tree walk on the neighbour-search tree, or by the symmetric
//! fast multipole method of [`fmm`] (the 3D default: [`Opening::Auto`]).
//!
//! Newtonian `1/r^2` attraction in every dimension: a 2D run is a thin sheet in 3D gravity,
//! as the paper's problems are. The walk goes once per target group (the largest nodes of at
//! most [`GROUP_SIZE`] particles): a node is accepted as a multipole ([`multipole`]) when it is
//! far enough from the whole group, otherwise opened; particles of opened leaves are summed
//! directly with the softened kernel ([`softening`]). The acceptance tests use the distance
//! `d` from the node's centre of mass to the nearest point of the group's box:
//!
//! * geometric (Barnes & Hut, with Salmon & Warren's `b_max`): `b_max < theta d`, `b_max` the
//!   distance from the centre of mass to the node's farthest corner;
//! * relative (Gadget-2): `G M l^2 / d^4 <= alpha |a_old|`, `l` the node's longest side and
//!   `|a_old|` the smallest previous gravitational acceleration in the group, also requiring
//!   `b_max < d`. The default of a 1D or 2D run, `alpha = 0.0025`: a 99th-percentile force
//!   error below 1e-3 in thin disks and 3D spheres alike (BENCHMARKS.md). A first evaluation
//!   (no `a_old`) takes `a_old` from a geometric walk with `theta = 0.5` first.
//!
//! and, with either, a node is accepted only if no particle of it is within softening reach
//! of any particle of the group, so multipoles are always exactly Newtonian.
//! Softening is adaptive by default (`eps = h`, the mean of the two particles' kernels, as
//! Phantom does; Price & Monaghan 2007, whose energy-conserving correction term the gravity
//! system adds over the neighbour lists) or a fixed length. Cost: `O(N log N)`; the walk runs
//! in parallel over the groups and each group's result is independent of the thread count.
//! The field of a group is summed [`crate::lanes::LANES`] targets at a time in vector registers
//! ([`lanes`]). On several ranks [`shared`] walks the same tree, each rank holding the part of
//! it its groups reach, to the same bits, and [`fmm::shared`] runs the FMM's dual walk so.

pub mod expansion;
pub mod external;
pub mod fmm;
pub mod lanes;
pub mod multipole;
pub mod shared;
pub mod softening;

use crate::dim::Vector;
use crate::tree::{Tree, box_dist2};
use multipole::Moments;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The geometric opening angle that stands in for the relative criterion where no previous
/// acceleration is known.
const FIRST_THETA: f64 = 0.5;

/// Target groups hold at most this many particles.
pub const GROUP_SIZE: usize = 32;

/// When a tree node may stand for its particles.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Opening {
    /// The default: [`Opening::DEFAULT_3D`] in 3D, the fast multipole method, whose cost per
    /// particle does not grow with `N`; [`Opening::DEFAULT_SHEET`] in a 1D or 2D run, the
    /// walk's relative criterion, as the FMM's expansions meet the same error in a thin sheet
    /// only at a twenty times lower `alpha` (BENCHMARKS.md). Resolved by
    /// [`Opening::for_dimension`].
    Auto,
    /// Accept when `b_max < theta d`.
    Geometric { theta: f64 },
    /// Accept when `G M l^2 / d^4 <= alpha |a_old|` (Gadget-2's relative criterion).
    Relative { alpha: f64 },
    /// The symmetric fast multipole method ([`fmm`]) instead of the walk: two nodes interact
    /// through their expansions when `r_A + r_B < theta R` and each end's truncation is
    /// within `alpha |a_old|`.
    Fmm { alpha: f64, theta: f64 },
}

impl Opening {
    /// The 3D default: a 99th-percentile force error below 1e-3 in a uniform ball and a
    /// Plummer sphere (BENCHMARKS.md).
    pub const DEFAULT_3D: Opening = Opening::Fmm {
        alpha: 0.05,
        theta: 0.7,
    };
    /// The default of a 1D or 2D run: a 99th-percentile force error below 1e-3 in thin disks.
    pub const DEFAULT_SHEET: Opening = Opening::Relative { alpha: 0.0025 };

    /// The opening a run in `dim` dimensions uses: [`Opening::Auto`] resolved, any other as
    /// given.
    pub fn for_dimension(self, dim: usize) -> Opening {
        match self {
            Opening::Auto if dim == 3 => Opening::DEFAULT_3D,
            Opening::Auto => Opening::DEFAULT_SHEET,
            given => given,
        }
    }
}

/// The gravitational softening length.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum Softening {
    /// `eps = h` of each particle (kernel support `2h`): the pair uses the mean of both kernels.
    Adaptive,
    /// One `eps` for all particles (support `2 eps`; Plummer-equivalent `eps / 1.4`).
    Fixed(f64),
}

impl Softening {
    /// The softening length of a particle (or node) whose smoothing length is `h`.
    #[inline(always)]
    pub fn length(self, h: f64) -> f64 {
        match self {
            Softening::Adaptive => h,
            Softening::Fixed(e) => e,
        }
    }
}

/// How the self-gravity plug-in solves: the opening rule (`Auto` resolved for the dimension),
/// the multipoles' order, the softening. `G` is not here: it is the run's
/// [`crate::resources::GravitationalConstant`].
#[derive(bevy_ecs::prelude::Resource, Clone, Copy, Debug, PartialEq)]
pub struct Method {
    pub opening: Opening,
    pub quadrupole: bool,
    pub softening: Softening,
}

/// Everything the walk or the FMM needs besides the particles: `G` and the [`Method`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solver {
    pub g: f64,
    pub opening: Opening,
    pub quadrupole: bool,
    pub softening: Softening,
}

impl Solver {
    pub fn new(g: f64, method: Method) -> Self {
        Solver {
            g,
            opening: method.opening,
            quadrupole: method.quadrupole,
            softening: method.softening,
        }
    }
}

/// How many interactions a walk did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WalkStats {
    pub nodes: u64,
    pub pairs: u64,
}

/// Particles as the gravity walk sees them (tree order).
#[derive(Clone, Copy)]
pub struct Sources<'a, V: Vector> {
    pub x: &'a [V],
    pub m: &'a [f64],
    pub h: &'a [f64],
}

impl<V: Vector> Sources<'_, V> {
    /// `(K, phi / (G m_j))` of the pair `i, j` at distance `r` (squared `r2`).
    #[inline(always)]
    fn pair(&self, soft: Softening, r2: f64, i: usize, j: usize) -> (f64, f64) {
        let (ei, ej) = (soft.length(self.h[i]), soft.length(self.h[j]));
        let reach = 2.0 * ei.max(ej);
        if r2 >= reach * reach {
            let inv_r = 1.0 / r2.sqrt();
            return (inv_r * inv_r * inv_r, -inv_r);
        }
        softening::softened_pair(r2.sqrt(), ei, ej)
    }

    /// Add the softened pull and potential of the particles `js` on particle `i` (itself
    /// skipped) to `acc` and `phi`, per unit `G`.
    #[inline(always)]
    fn add_pairs(
        &self,
        soft: Softening,
        i: usize,
        js: std::ops::Range<usize>,
        acc: &mut V,
        phi: &mut f64,
    ) {
        let xi = self.x[i];
        for j in js {
            if j == i {
                continue;
            }
            let dx = xi - self.x[j];
            let (k, p) = self.pair(soft, dx.norm2(), i, j);
            *acc -= dx * (self.m[j] * k);
            *phi += self.m[j] * p;
        }
    }
}

/// The target groups: the highest nodes with at most `GROUP_SIZE` particles, in slot order.
pub fn groups<V: Vector>(tree: &Tree<V>) -> Vec<usize> {
    let mut out = Vec::new();
    if tree.nodes.is_empty() {
        return out;
    }
    let mut stack = vec![0usize];
    while let Some(k) = stack.pop() {
        let n = &tree.nodes[k];
        if n.is_leaf() || (n.end - n.start) as usize <= GROUP_SIZE {
            out.push(k);
        } else {
            stack.push(n.right as usize);
            stack.push(n.left as usize);
        }
    }
    out
}

/// Interaction lists of one group, reused between groups: the accepted nodes' moments, and
/// the opened leaves' particle ranges, flagged when some pair may be within softening reach.
#[derive(Default)]
struct Lists<V: Vector> {
    nodes: Vec<Moments<V>>,
    ranges: Vec<(u32, u32, bool)>,
    stack: Vec<u32>,
}

/// Self-gravity `(a_i, phi_i)` of every particle (in tree order), with `a_old` the previous
/// gravitational accelerations (for the relative criterion; empty on a first evaluation).
pub fn accelerations<V: Vector>(
    tree: &Tree<V>,
    moments: &[Moments<V>],
    src: Sources<V>,
    params: &Solver,
    a_old: &[f64],
) -> (Vec<V>, Vec<f64>, WalkStats) {
    accelerations_of(tree, moments, src, params, a_old, None)
}

/// [`accelerations`] of the `active` rows only (all when `None`): a group walks only when it
/// holds an active particle, and sums the field on its active ones; the others' rows are zero.
pub fn accelerations_of<V: Vector>(
    tree: &Tree<V>,
    moments: &[Moments<V>],
    src: Sources<V>,
    params: &Solver,
    a_old: &[f64],
    active: Option<&[bool]>,
) -> (Vec<V>, Vec<f64>, WalkStats) {
    let resolved = Solver {
        opening: params.opening.for_dimension(V::D),
        ..*params
    };
    let params = &resolved;
    // The tree walk, with the `params` and `a_old` it has settled on.
    let walk = |params: &Solver, a_old: &[f64]| {
        let field = Field {
            tree,
            moments,
            src,
            params,
            a_old,
        };
        let groups = groups(tree);
        let per_group: Vec<GroupField<V>> = groups
            .par_iter()
            .with_max_len(4)
            .map_init(Lists::default, |lists, &g| {
                let node = &tree.nodes[g];
                let targets: Vec<usize> = (node.start as usize..node.end as usize)
                    .filter(|&i| active.is_none_or(|a| a[i]))
                    .collect();
                if targets.is_empty() {
                    return (targets, Vec::new(), WalkStats::default());
                }
                let (field, stats) = field.of_group(g, &targets, lists);
                (targets, field, stats)
            })
            .collect();
        gathered(src.x.len(), per_group, 0)
    };
    if let Opening::Fmm { alpha, theta } = params.opening {
        let run =
            |a_old: &[f64], opening| fmm::accelerations(tree, src, params, opening, a_old, active);
        return with_first_pass(
            a_old,
            || run(&[], (FIRST_THETA, 0.0)),
            |a| run(a, (theta, alpha)),
        );
    }
    if matches!(params.opening, Opening::Relative { .. }) {
        let first = Solver {
            opening: Opening::Geometric { theta: FIRST_THETA },
            ..*params
        };
        return with_first_pass(a_old, || walk(&first, &[]), |a| walk(params, a));
    }
    walk(params, a_old)
}

/// `run(a_old)`; with no previous accelerations (a first evaluation), the relative test is
/// given those of a geometric evaluation `geometric()`, so it holds its tolerance from the
/// first step on.
fn with_first_pass<V: Vector>(
    a_old: &[f64],
    geometric: impl FnOnce() -> (Vec<V>, Vec<f64>, WalkStats),
    run: impl Fn(&[f64]) -> (Vec<V>, Vec<f64>, WalkStats),
) -> (Vec<V>, Vec<f64>, WalkStats) {
    if a_old.iter().all(|&a| a == 0.0) {
        let a: Vec<f64> = geometric().0.iter().map(|a| a.norm2().sqrt()).collect();
        if a.iter().any(|&a| a > 0.0) {
            return run(&a);
        }
    }
    run(a_old)
}

/// One group's walk: its targets, their `(a, phi)`, and the interactions.
type GroupField<V> = (Vec<usize>, Vec<(V, f64)>, WalkStats);

/// The `(a, phi)` of `n` particles from their groups' walks, whose targets start at
/// `offset` (the zero field where none is a target), and the interactions summed.
fn gathered<V: Vector>(
    n: usize,
    per_group: Vec<GroupField<V>>,
    offset: usize,
) -> (Vec<V>, Vec<f64>, WalkStats) {
    let (mut acc, mut phi) = (vec![V::ZERO; n], vec![0.0; n]);
    let mut stats = WalkStats::default();
    for (targets, field, s) in per_group {
        for (i, (a, p)) in targets.into_iter().zip(field) {
            acc[i - offset] = a;
            phi[i - offset] = p;
        }
        stats.nodes += s.nodes;
        stats.pairs += s.pairs;
    }
    (acc, phi, stats)
}

/// The smallest previous acceleration of the particles `rows`, 0 without any (a first
/// evaluation, which the acceptance test then takes as geometric).
fn smallest(a_old: &[f64], rows: impl Iterator<Item = usize>) -> f64 {
    if a_old.is_empty() {
        return 0.0;
    }
    rows.fold(f64::INFINITY, |a, i| a.min(a_old[i]))
}

/// Whether some particle of `node` may be within softening reach of one of `group`.
fn within_softening<V: Vector>(
    params: &Solver,
    node: &crate::tree::Node<V>,
    group: &crate::tree::Node<V>,
) -> bool {
    let reach = 2.0 * params.softening.length(node.hmax.max(group.hmax));
    box_dist2(group.lo, group.hi, node.lo, node.hi) <= reach * reach
}

/// Whether a node beyond softening reach of `group` may stand for its particles.
fn accept<V: Vector>(
    params: &Solver,
    mom: &Moments<V>,
    group: &crate::tree::Node<V>,
    a_min: f64,
) -> bool {
    let d2 = box_dist2(group.lo, group.hi, mom.com, mom.com);
    let geometric = |theta: f64| mom.bmax * mom.bmax < theta * theta * d2;
    match params.opening {
        Opening::Geometric { theta } => geometric(theta),
        Opening::Relative { alpha } if a_min > 0.0 => {
            mom.bmax * mom.bmax < d2
                && params.g * mom.mass * mom.size * mom.size <= alpha * a_min * d2 * d2
        }
        Opening::Auto | Opening::Relative { .. } | Opening::Fmm { .. } => geometric(FIRST_THETA),
    }
}

/// What every group's walk reads: the tree and its moments, the particles, how gravity is
/// solved, and the previous accelerations (for the relative criterion; empty on a first
/// evaluation).
#[derive(Clone, Copy)]
struct Field<'a, V: Vector> {
    tree: &'a Tree<V>,
    moments: &'a [Moments<V>],
    src: Sources<'a, V>,
    params: &'a Solver,
    a_old: &'a [f64],
}

impl<V: Vector> Field<'_, V> {
    /// The field on `targets`, particles of group node `g`, from the group's walk.
    fn of_group(
        &self,
        g: usize,
        targets: &[usize],
        lists: &mut Lists<V>,
    ) -> (Vec<(V, f64)>, WalkStats) {
        let a_min = smallest(self.a_old, targets.iter().copied());
        self.walk_group(g, a_min, targets, lists)
    }

    /// The field on `targets`, particles of group node `g` whose smallest previous
    /// acceleration is `a_min`, from the group's walk.
    fn walk_group(
        &self,
        g: usize,
        a_min: f64,
        targets: &[usize],
        lists: &mut Lists<V>,
    ) -> (Vec<(V, f64)>, WalkStats) {
        let Field {
            tree,
            moments,
            src,
            params,
            ..
        } = *self;
        let group = &tree.nodes[g];
        lists.nodes.clear();
        lists.ranges.clear();
        lists.stack.clear();
        lists.stack.push(0);
        while let Some(k) = lists.stack.pop() {
            let node = &tree.nodes[k as usize];
            if moments[k as usize].mass == 0.0 {
                continue;
            }
            let soft = within_softening(params, node, group);
            if !soft && accept(params, &moments[k as usize], group, a_min) {
                lists.nodes.push(moments[k as usize]);
            } else if node.is_leaf() {
                lists.ranges.push((node.start, node.end, soft));
            } else {
                lists.stack.push(node.right);
                lists.stack.push(node.left);
            }
        }
        let pairs: u64 = lists.ranges.iter().map(|(s, e, _)| (e - s) as u64).sum();
        let stats = WalkStats {
            nodes: lists.nodes.len() as u64 * targets.len() as u64,
            pairs: pairs * targets.len() as u64,
        };
        let mut field = Vec::with_capacity(targets.len());
        let group = lanes::Group {
            nodes: &lists.nodes,
            ranges: &lists.ranges,
            src,
            softening: params.softening,
            quadrupole: params.quadrupole,
            targets,
        };
        lanes::group_field(&group, &mut field);
        for (a, p) in &mut field {
            *a = *a * params.g;
            *p *= params.g;
        }
        (field, stats)
    }
}

/// Direct summation of the same softened field, `O(N^2)`: the reference for the tree.
pub fn direct<V: Vector>(src: Sources<V>, params: &Solver) -> (Vec<V>, Vec<f64>) {
    (0..src.x.len())
        .into_par_iter()
        .map(|i| direct_on(src, params, i))
        .unzip()
}

/// The direct sum on particle `i` alone, `O(N)`: a reference for a sample of a large set.
pub fn direct_on<V: Vector>(src: Sources<V>, params: &Solver, i: usize) -> (V, f64) {
    let mut acc = V::ZERO;
    let mut phi = 0.0;
    src.add_pairs(params.softening, i, 0..src.x.len(), &mut acc, &mut phi);
    (acc * params.g, phi * params.g)
}

/// Relative error `|a - a_ref| / |a_ref|` of each particle.
pub fn relative_errors<V: Vector>(a: &[V], reference: &[V]) -> Vec<f64> {
    a.iter()
        .zip(reference)
        .map(|(a, r)| (*a - *r).norm2().sqrt() / r.norm2().sqrt())
        .collect()
}

/// The `q`-quantile (`0..=1`) of `values`, by sorting a copy.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use glam::{DVec2, DVec3};

    pub(super) use crate::testing::lcg;

    /// `n` points uniform in the unit ball, drawn with `lcg(s)`.
    pub(crate) fn uniform_ball(n: usize, s: &mut u64) -> Vec<DVec3> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let p = DVec3::new(lcg(s), lcg(s), lcg(s)) * 2.0 - DVec3::ONE;
            if p.length() < 1.0 {
                out.push(p);
            }
        }
        out
    }

    /// `n` points uniform in the unit disk, drawn with `lcg(s)`.
    pub(crate) fn uniform_disk(n: usize, s: &mut u64) -> Vec<DVec2> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let p = DVec2::new(lcg(s), lcg(s)) * 2.0 - DVec2::ONE;
            if p.length() < 1.0 {
                out.push(p);
            }
        }
        out
    }

    /// Particles in tree order with their tree and moments.
    pub(crate) struct Setup<V: Vector> {
        pub(crate) x: Vec<V>,
        pub(crate) m: Vec<f64>,
        pub(crate) h: Vec<f64>,
        pub(crate) tree: Tree<V>,
        pub(crate) moments: Vec<Moments<V>>,
    }

    pub(crate) fn setup<V: Vector>(raw: &[V], m: f64, h: f64) -> Setup<V> {
        let (order, keys) = Tree::sort_order(raw, None);
        let x: Vec<V> = order.iter().map(|&i| raw[i as usize]).collect();
        let mut tree = Tree::default();
        tree.build(&x, &keys);
        let h = vec![h; x.len()];
        tree.update_hmax(&h);
        let m = vec![m; x.len()];
        let moments = multipole::moments(&tree, &x, &m);
        Setup {
            x,
            m,
            h,
            tree,
            moments,
        }
    }

    impl<V: Vector> Setup<V> {
        pub(crate) fn src(&self) -> Sources<'_, V> {
            Sources {
                x: &self.x,
                m: &self.m,
                h: &self.h,
            }
        }
    }

    fn params(theta: f64, quadrupole: bool) -> Solver {
        Solver {
            g: 1.0,
            opening: Opening::Geometric { theta },
            quadrupole,
            softening: Softening::Adaptive,
        }
    }

    #[test]
    fn a_far_node_acts_as_its_multipole_expansion() {
        let mut s = 3;
        let mut raw: Vec<DVec3> = (0..200)
            .map(|_| DVec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 0.1)
            .collect();
        raw.push(DVec3::new(1.0, 0.9, 0.8));
        let set = setup(&raw, 0.01, 0.001);
        let target = set.x.iter().position(|p| p.x == 1.0).unwrap();
        let (acc, phi, stats) =
            accelerations(&set.tree, &set.moments, set.src(), &params(0.5, true), &[]);
        // The expansion about the cluster's centre of mass, from brute-force moments.
        let cluster: Vec<DVec3> = raw[..200].to_vec();
        let mass = 0.01 * 200.0;
        let com = cluster.iter().fold(DVec3::ZERO, |a, p| a + *p) / 200.0;
        let mut q = [[0.0; 3]; 3];
        for p in &cluster {
            let d = *p - com;
            for a in 0..3 {
                for b in 0..3 {
                    q[a][b] +=
                        0.01 * (3.0 * d[a] * d[b] - if a == b { d.length_squared() } else { 0.0 });
                }
            }
        }
        let r = raw[200] - com;
        let qr = DVec3::from_array([0, 1, 2].map(|a| (0..3).map(|b| q[a][b] * r[b]).sum()));
        let rqr = r.dot(qr);
        let rn = r.length();
        let expect = -r * (mass / rn.powi(3)) + qr / rn.powi(5) - r * (2.5 * rqr / rn.powi(7));
        let expect_phi = -mass / rn - 0.5 * rqr / rn.powi(5);
        assert!((acc[target] - expect).length() < 1e-13 * expect.length());
        assert_relative_eq!(phi[target], expect_phi, max_relative = 1e-13);
        // The lone target saw one node and nothing else; the cluster's groups saw the target
        // as a particle.
        assert!(stats.nodes >= 1);
    }

    #[test]
    fn tree_agrees_with_direct_summation_in_a_uniform_sphere() {
        let raw = uniform_ball(3000, &mut 9);
        let set = setup(&raw, 1.0 / 3000.0, 0.05);
        let (exact, exact_phi) = direct(set.src(), &params(0.5, true));
        let mut previous = f64::INFINITY;
        for (theta, quad) in [(0.7, false), (0.5, false), (0.5, true), (0.3, true)] {
            let (acc, phi, _) = accelerations(
                &set.tree,
                &set.moments,
                set.src(),
                &params(theta, quad),
                &[],
            );
            let e = relative_errors(&acc, &exact);
            let p99 = quantile(&e, 0.99);
            assert!(p99 < previous, "theta {theta} quad {quad}: {p99}");
            previous = p99;
            // The geometric test reaches 1e-3 at theta = 0.3 (see BENCHMARKS.md).
            let bound = match (theta, quad) {
                (0.5, true) => 1e-2,
                (0.3, true) => 1e-3,
                _ => 1.0,
            };
            assert!(p99 < bound, "theta {theta}: 99th percentile {p99}");
            let pe: f64 = phi
                .iter()
                .zip(&exact_phi)
                .map(|(a, b)| ((a - b) / b).abs())
                .fold(0.0, f64::max);
            assert!(pe < 1e-2, "potential error {pe}");
        }
        // theta = 0 opens everything: the walk is the direct sum.
        let (acc, phi, stats) =
            accelerations(&set.tree, &set.moments, set.src(), &params(0.0, true), &[]);
        assert_eq!(stats.nodes, 0);
        for i in 0..acc.len() {
            assert!((acc[i] - exact[i]).length() < 1e-12 * exact[i].length().max(1e-3));
            assert_relative_eq!(phi[i], exact_phi[i], max_relative = 1e-12);
        }
    }

    #[test]
    fn relative_criterion_meets_its_tolerance_in_a_plane() {
        let mut s = 21;
        let raw: Vec<DVec2> = (0..4000)
            .map(|_| DVec2::new(lcg(&mut s), lcg(&mut s)))
            .collect();
        let set = setup(&raw, 1.0 / 4000.0, 0.02);
        let geo = params(0.5, true);
        let (exact, _) = direct(set.src(), &geo);
        let a_old: Vec<f64> = exact.iter().map(|a| a.length()).collect();
        let rel = Solver {
            opening: Opening::Relative { alpha: 0.001 },
            ..geo
        };
        let (acc, _, _) = accelerations(&set.tree, &set.moments, set.src(), &rel, &a_old);
        let p99 = quantile(&relative_errors(&acc, &exact), 0.99);
        assert!(p99 < 2e-3, "99th percentile {p99}");
    }

    /// The default opening, `expected` in this dimension, on a first evaluation (no previous
    /// accelerations), against the direct sum: the 99th-percentile error below 1e-3, and the
    /// same field as when the geometric first pass's accelerations are handed in.
    fn default_opening_holds_its_tolerance<V: Vector>(raw: &[V], h: f64, expected: Opening) {
        let set = setup(raw, 1.0 / raw.len() as f64, h);
        let default = Opening::Auto;
        assert_eq!(default.for_dimension(V::D), expected);
        let params = params_with(default);
        let (exact, _) = direct(set.src(), &params);
        let (acc, _, _) = accelerations(&set.tree, &set.moments, set.src(), &params, &[]);
        let p99 = quantile(&relative_errors(&acc, &exact), 0.99);
        assert!(p99 < 1e-3, "99th percentile {p99}");
        let (a0, _, _) = match expected {
            Opening::Fmm { .. } => {
                fmm::accelerations(&set.tree, set.src(), &params, (FIRST_THETA, 0.0), &[], None)
            }
            _ => {
                let geometric = params_with(Opening::Geometric { theta: FIRST_THETA });
                accelerations(&set.tree, &set.moments, set.src(), &geometric, &[])
            }
        };
        let a_old: Vec<f64> = a0.iter().map(|a| a.norm2().sqrt()).collect();
        let (again, _, _) = accelerations(&set.tree, &set.moments, set.src(), &params, &a_old);
        assert_eq!(acc, again);
    }

    fn params_with(opening: Opening) -> Solver {
        Solver {
            opening,
            ..params(0.5, true)
        }
    }

    #[test]
    fn default_opening_holds_its_tolerance_in_a_disk_and_a_plummer_sphere() {
        let mut s = 17;
        let disk = uniform_disk(4000, &mut s);
        default_opening_holds_its_tolerance(&disk, 0.03, Opening::DEFAULT_SHEET);
        let mut plummer = Vec::new();
        while plummer.len() < 4000 {
            let r = 1.0 / (lcg(&mut s).max(1e-9).powf(-2.0 / 3.0) - 1.0).sqrt();
            let z = 2.0 * lcg(&mut s) - 1.0;
            let phi = std::f64::consts::TAU * lcg(&mut s);
            let c = (1.0 - z * z).sqrt();
            if r < 10.0 {
                plummer.push(DVec3::new(c * phi.cos(), c * phi.sin(), z) * r);
            }
        }
        default_opening_holds_its_tolerance(&plummer, 0.05, Opening::DEFAULT_3D);
    }

    #[test]
    fn direct_pairs_conserve_momentum_to_round_off() {
        let mut s = 4;
        let raw: Vec<DVec3> = (0..500)
            .map(|_| DVec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)))
            .collect();
        let mut set = setup(&raw, 1.0, 0.1);
        for (k, h) in set.h.iter_mut().enumerate() {
            *h = 0.05 + 0.001 * k as f64;
        }
        let (acc, _) = direct(set.src(), &params(0.5, true));
        let total = acc.iter().fold(DVec3::ZERO, |a, b| a + *b);
        let scale: f64 = acc.iter().map(|a| a.length()).sum();
        assert!(total.length() < 1e-14 * scale, "{}", total.length() / scale);
    }
}
