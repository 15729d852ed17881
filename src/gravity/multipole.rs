//! Multipole moments of the tree nodes and the far field they produce.
//!
//! Each node keeps its mass `M`, centre of mass `c` and the traceless quadrupole
//! `Q_ab = sum m (3 d_a d_b - |d|^2 delta_ab)`, `d = x - c`, as a 3D tensor: a 2D run is a thin
//! sheet in 3D gravity, so the in-plane components are the 3D ones and the `zz` component,
//! which only meets `r_z = 0`, is never needed. At `r = x - c` outside the node:
//!
//! `phi = -G M / r - G (r . Q r) / (2 r^5)`,
//! `a = -G M r / r^3 + G (Q r / r^5 - 5/2 (r . Q r) r / r^7)`.
//!
//! Children combine into their parent by the parallel-axis theorem,
//! `Q = sum_c [Q_c + M_c (3 d_c d_c - |d_c|^2 I)]`, `d_c = c_c - c`.

use crate::dim::Vector;
use crate::tree::Tree;

/// Index of `Q_ab` in the packed `[xx, yy, zz, xy, xz, yz]`.
pub const fn slot(a: usize, b: usize) -> usize {
    match (a, b) {
        (0, 0) => 0,
        (1, 1) => 1,
        (2, 2) => 2,
        (0, 1) | (1, 0) => 3,
        (0, 2) | (2, 0) => 4,
        _ => 5,
    }
}

/// The moments of one node.
#[derive(Clone, Copy, Debug)]
pub struct Moments<V: Vector> {
    pub mass: f64,
    pub com: V,
    /// Packed `[xx, yy, zz, xy, xz, yz]`.
    pub quad: [f64; 6],
    /// Distance from `com` to the farthest corner of the node's box: every particle of the
    /// node lies within it.
    pub bmax: f64,
    /// Longest side of the node's box.
    pub size: f64,
}

impl<V: Vector> Moments<V> {
    /// No mass.
    pub const BLANK: Self = Moments {
        mass: 0.0,
        com: V::ZERO,
        quad: [0.0; 6],
        bmax: 0.0,
        size: 0.0,
    };

    /// `Q r`.
    #[inline(always)]
    pub fn quad_times(&self, r: V) -> V {
        V::from_fn(|a| (0..V::D).map(|b| self.quad[slot(a, b)] * r.get(b)).sum())
    }

    /// `(a, phi) / G` at `r = x - com`, from the monopole and, if asked, the quadrupole.
    #[inline(always)]
    pub fn field(&self, r: V, quadrupole: bool) -> (V, f64) {
        let r2 = r.norm2();
        let inv_r = 1.0 / r2.sqrt();
        let inv_r2 = inv_r * inv_r;
        let inv_r3 = inv_r * inv_r2;
        let mut acc = r * (-self.mass * inv_r3);
        let mut phi = -self.mass * inv_r;
        if quadrupole {
            let qr = self.quad_times(r);
            let rqr = r.dot(qr);
            let inv_r5 = inv_r3 * inv_r2;
            acc += qr * inv_r5 - r * (2.5 * rqr * inv_r5 * inv_r2);
            phi -= 0.5 * rqr * inv_r5;
        }
        (acc, phi)
    }
}

/// `Q` of point masses `(m, d)` about their centre of mass, added into `quad`.
fn add_points<V: Vector>(quad: &mut [f64; 6], m: f64, d: V) {
    let d2 = d.norm2();
    for a in 0..V::D {
        for b in a..V::D {
            let delta = if a == b { d2 } else { 0.0 };
            quad[slot(a, b)] += m * (3.0 * d.get(a) * d.get(b) - delta);
        }
    }
    // The zz component of an in-plane point (or the yy and zz of an on-line one).
    for a in V::D..3 {
        quad[slot(a, a)] -= m * d2;
    }
}

/// Box geometry of a node around its centre of mass.
fn extent<V: Vector>(lo: V, hi: V, com: V) -> (f64, f64) {
    let mut far2 = 0.0;
    let mut size: f64 = 0.0;
    for a in 0..V::D {
        let f = (com.get(a) - lo.get(a)).max(hi.get(a) - com.get(a));
        far2 += f * f;
        size = size.max(hi.get(a) - lo.get(a));
    }
    (far2.sqrt(), size)
}

/// The moments of every node of `tree` over the particles `x, m` (in tree order).
pub fn moments<V: Vector>(tree: &Tree<V>, x: &[V], m: &[f64]) -> Vec<Moments<V>> {
    let mut out = vec![Moments::BLANK; tree.nodes.len()];
    for k in (0..tree.nodes.len()).rev() {
        let node = &tree.nodes[k];
        out[k] = if node.is_leaf() {
            let range = node.start as usize..node.end as usize;
            of_particles(&x[range.clone()], &m[range], node.lo, node.hi)
        } else {
            joined(
                out[node.left as usize],
                out[node.right as usize],
                node.lo,
                node.hi,
            )
        };
    }
    out
}

/// The moments of a leaf with box `[lo, hi]` holding the particles `x, m`.
pub fn of_particles<V: Vector>(x: &[V], m: &[f64], lo: V, hi: V) -> Moments<V> {
    let mut mom = Moments::BLANK;
    let mut mx = V::ZERO;
    for (&x, &m) in x.iter().zip(m) {
        mom.mass += m;
        mx += x * m;
    }
    mom.com = if mom.mass > 0.0 {
        mx * (1.0 / mom.mass)
    } else {
        (lo + hi) * 0.5
    };
    for (&x, &m) in x.iter().zip(m) {
        add_points(&mut mom.quad, m, x - mom.com);
    }
    (mom.bmax, mom.size) = extent(lo, hi, mom.com);
    mom
}

/// The moments of a node with box `[lo, hi]` whose children have the moments `l` and `r`.
pub fn joined<V: Vector>(l: Moments<V>, r: Moments<V>, lo: V, hi: V) -> Moments<V> {
    let mut mom = Moments::BLANK;
    mom.mass = l.mass + r.mass;
    mom.com = if mom.mass > 0.0 {
        (l.com * l.mass + r.com * r.mass) * (1.0 / mom.mass)
    } else {
        (lo + hi) * 0.5
    };
    for child in [l, r] {
        for (q, c) in mom.quad.iter_mut().zip(child.quad) {
            *q += c;
        }
        add_points(&mut mom.quad, child.mass, child.com - mom.com);
    }
    (mom.bmax, mom.size) = extent(lo, hi, mom.com);
    mom
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use glam::DVec3;

    fn cluster() -> (Vec<DVec3>, Vec<f64>) {
        let mut s = 5u64;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let x: Vec<DVec3> = (0..300)
            .map(|_| DVec3::new(next(), 0.5 * next(), 0.3 * next()))
            .collect();
        let m: Vec<f64> = (0..300).map(|_| 0.5 + next()).collect();
        (x, m)
    }

    fn tree_of(x: &[DVec3]) -> (Tree<DVec3>, Vec<DVec3>, Vec<u32>) {
        let (order, keys) = Tree::sort_order(x, None);
        let sorted: Vec<DVec3> = order.iter().map(|&i| x[i as usize]).collect();
        let mut tree = Tree::default();
        tree.build(&sorted, &keys);
        (tree, sorted, order)
    }

    #[test]
    fn root_moments_equal_the_direct_sums() {
        let (x, m) = cluster();
        let (tree, sorted, order) = tree_of(&x);
        let ms: Vec<f64> = order.iter().map(|&i| m[i as usize]).collect();
        let root = moments(&tree, &sorted, &ms)[0];
        let mass: f64 = m.iter().sum();
        let com = x.iter().zip(&m).fold(DVec3::ZERO, |a, (p, w)| a + *p * *w) / mass;
        assert_relative_eq!(root.mass, mass, max_relative = 1e-13);
        assert!((root.com - com).length() < 1e-13);
        let mut quad = [0.0; 6];
        for (p, w) in x.iter().zip(&m) {
            add_points(&mut quad, *w, *p - com);
        }
        for (a, b) in root.quad.iter().zip(quad) {
            assert!((a - b).abs() < 1e-11 * mass, "{a} vs {b}");
        }
        assert!(root.quad[0] + root.quad[1] + root.quad[2] < 1e-11 * mass);
        for p in &x {
            assert!((*p - root.com).length() <= root.bmax * (1.0 + 1e-12));
        }
    }

    #[test]
    fn far_field_converges_at_the_order_of_the_expansion() {
        let (x, m) = cluster();
        let (tree, sorted, order) = tree_of(&x);
        let ms: Vec<f64> = order.iter().map(|&i| m[i as usize]).collect();
        let root = moments(&tree, &sorted, &ms)[0];
        let dir = DVec3::new(0.6, -0.48, 0.64);
        let error = |d: f64, quad: bool| {
            let target = root.com + dir * d;
            let exact = x.iter().zip(&m).fold(DVec3::ZERO, |a, (p, w)| {
                let r = target - *p;
                a - r * (*w / r.length().powi(3))
            });
            let (acc, _) = root.field(target - root.com, quad);
            (acc - exact).length() / exact.length()
        };
        // Monopole errors fall as d^-2, quadrupole ones as d^-3.
        let (m1, m2) = (error(8.0, false), error(16.0, false));
        let (q1, q2) = (error(8.0, true), error(16.0, true));
        assert!((m1 / m2 - 4.0).abs() < 0.4, "monopole ratio {}", m1 / m2);
        assert!((q1 / q2 - 8.0).abs() < 1.0, "quadrupole ratio {}", q1 / q2);
        assert!(q1 < 0.2 * m1);
    }
}
