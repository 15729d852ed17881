//! Cartesian Taylor expansions of `1/r` to total order [`ORDER`], for the fast multipole
//! method ([`super::fmm`]).
//!
//! Multi-indices `n = (a, b, c)` with `|n| = a + b + c <= ORDER` are packed in [`TERMS`] slots,
//! by total order and then by decreasing `a`, `b`; `x^n = x^a y^b z^c`, `n! = a! b! c!`.
//! With `D_n(R) = d^n (1/|R|)` (the derivatives of `1/r` at `R`):
//!
//! * multipole of a cell about its centre `z_B`: `M_n = sum_j m_j d_j^n / n!`, `d_j = x_j - z_B`
//!   (P2M; its dipole vanishes about the centre of mass);
//! * shifted to a parent's centre, `t = z_B - z_P`: `M'_n = sum_{k <= n} M_k t^(n-k) / (n-k)!`
//!   (M2M);
//! * local expansion at `z_A` of the cell `B` at `R = z_A - z_B`:
//!   `F_n = sum_{|m| <= ORDER - |n|} (-1)^|m| M_m D_(n+m)(R)` (M2L); the same `D` gives `B` its
//!   expansion of `A`, `(-1)^|n| sum_m M^A_m D_(n+m)(R)` (the symmetric M2L);
//! * shifted to a child's centre, `t = z_C - z_A`: `F'_k = sum_{n >= k} F_n t^(n-k) / (n-k)!`
//!   (L2L);
//! * at `s = x - z_A`: `phi = -G sum_n F_n s^n / n!`, `a_i = G sum_n F_(n + e_i) s^n / n!`
//!   (L2P).
//!
//! The sums are written out as straight-line code by `build.rs` (at [`ORDER`] 4: 35 slots,
//! 150 M2L terms a side). `D_n` comes from the Hermite recursion of McMurchie & Davidson (1978):
//! `R^(j)_000 = (-1)^j (2j - 1)!! / r^(2j+1)`, `R^(j)_(n + e_x) = n_x R^(j+1)_(n - e_x)
//! + X R^(j+1)_n` (and so for `y`, `z`), `D_n = R^(0)_n`.

use crate::lanes::LANES;
use std::ops::{Add, Div, Mul, Neg, Sub};

include!(concat!(env!("OUT_DIR"), "/expansion_terms.rs"));

/// A multipole or local expansion: one coefficient per slot.
pub type Coefficients = [f64; TERMS];

/// The numbers the written-out sums run on: `f64`, or [`Lanes`] of them.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn splat(c: f64) -> Self;
    fn sqrt(self) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(c: f64) -> Self {
        c
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
}

/// [`LANES`] independent interactions side by side: each operation is one vector instruction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lanes(pub [f64; LANES]);

macro_rules! lanewise {
    ($trait:ident, $f:ident, $op:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                Lanes(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);
lanewise!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        Lanes(self.0.map(|v| -v))
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(c: f64) -> Self {
        Lanes([c; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes(self.0.map(f64::sqrt))
    }
}

/// The multipole of a point mass `m` at `x` about `centre`, added into `out` (P2M).
#[inline(always)]
pub fn add_point(out: &mut Coefficients, m: f64, x: [f64; 3], centre: [f64; 3]) {
    let mono = monomials(sub(x, centre));
    for (o, p) in out.iter_mut().zip(mono) {
        *o += m * p;
    }
}

/// A child's multipole `child` about its centre, shifted by `t = child centre - parent
/// centre` and added into the parent's `out` (M2M).
#[inline(always)]
pub fn add_shifted_multipole(out: &mut Coefficients, child: &Coefficients, t: [f64; 3]) {
    shift_multipole(out, child, &monomials(t));
}

/// A parent's local expansion `parent`, shifted by `t = child centre - parent centre` and
/// added into the child's `out` (L2L).
#[inline(always)]
pub fn add_shifted_local(out: &mut Coefficients, parent: &Coefficients, t: [f64; 3]) {
    shift_local(out, parent, &monomials(t));
}

/// Lane `l` of every slot of `f` into `out[l]`.
#[inline(always)]
fn scatter(f: &[Lanes; TERMS], out: &mut [Coefficients; LANES]) {
    for (k, v) in f.iter().enumerate() {
        for (o, x) in out.iter_mut().zip(v.0) {
            o[k] = x;
        }
    }
}

/// [`LANES`] symmetric M2Ls at once, lane `l` that of `r[l] = z_A - z_B` with `A`'s
/// multipole `ma[l]` and `B`'s `mb[l]`: the terms of `A`'s local expansion written to
/// `fa[l]` and of `B`'s to `fb[l]`, from one `D_n(r[l])`. The terms are written in place: a
/// block of them is 2 kB, and copies of it cost more than the sums.
#[inline(always)]
pub fn m2l_lanes(
    r: [[f64; 3]; LANES],
    ma: [&Coefficients; LANES],
    mb: [&Coefficients; LANES],
    fa: &mut [Coefficients; LANES],
    fb: &mut [Coefficients; LANES],
) {
    let r = [0, 1, 2].map(|a| Lanes(std::array::from_fn(|l| r[l][a])));
    let d = derivatives(r);
    let gather = |m: [&Coefficients; LANES]| -> [Lanes; TERMS] {
        std::array::from_fn(|k| Lanes(std::array::from_fn(|l| m[l][k])))
    };
    let mut terms = [Lanes::splat(0.0); TERMS];
    m2l_near(&d, &gather(mb), &mut terms);
    scatter(&terms, fa);
    terms = [Lanes::splat(0.0); TERMS];
    m2l_far(&d, &gather(ma), &mut terms);
    scatter(&terms, fb);
}

/// [`LANES`] point masses `m[l]` at `z_B + r[l]` with the cell `B` of multipole `mb`: each
/// point's `(a / G, phi / G)` from `B`, and `B`'s local expansion of each point. The same
/// sums, to the bit, as [`m2l_lanes`] with the point a cell whose multipole is its mass
/// alone, its local expansion evaluated at its centre: the terms a point leaves out are zero.
#[inline(always)]
pub fn point_m2l_lanes(
    r: [[f64; 3]; LANES],
    m: [f64; LANES],
    mb: &Coefficients,
    field: &mut [([f64; 3], f64); LANES],
    fb: &mut [Coefficients; LANES],
) {
    let r = [0, 1, 2].map(|a| Lanes(std::array::from_fn(|l| r[l][a])));
    let d = derivatives(r);
    let f = point_field(&d, &mb.map(Lanes::splat));
    for (l, out) in field.iter_mut().enumerate() {
        *out = ([f[1].0[l], f[2].0[l], f[3].0[l]], -f[0].0[l]);
    }
    scatter(&point_reaction(&d, Lanes(m)), fb);
}

/// `(a / G, phi / G)` of the local expansion `f` at `s = x - z_A` (L2P).
#[inline(always)]
pub fn evaluate(f: &Coefficients, s: [f64; 3]) -> ([f64; 3], f64) {
    evaluate_monomials(f, &monomials(s))
}

/// `out += f`, slot by slot.
#[inline(always)]
pub fn add(out: &mut Coefficients, f: &Coefficients) {
    for (o, v) in out.iter_mut().zip(f) {
        *o += v;
    }
}

#[inline(always)]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slot of the multi-index `k`.
    pub fn slot(k: [usize; 3]) -> usize {
        INDEX
            .iter()
            .position(|&i| i == k)
            .expect("a multi-index of total order at most ORDER")
    }

    fn order(k: [usize; 3]) -> usize {
        k[0] + k[1] + k[2]
    }

    fn norm(r: [f64; 3]) -> f64 {
        (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt()
    }

    #[test]
    fn slots_number_the_multi_indices_once() {
        assert_eq!(TERMS, 35);
        for (k, &n) in INDEX.iter().enumerate() {
            assert_eq!(slot(n), k);
            assert!(order(n) <= ORDER);
        }
        for k in 1..TERMS {
            assert!(order(INDEX[k - 1]) <= order(INDEX[k]));
        }
        assert_eq!(INDEX[0], [0, 0, 0]);
        assert_eq!(&INDEX[1..4], &[[1, 0, 0], [0, 1, 0], [0, 0, 1]]);
    }

    #[test]
    fn derivatives_match_finite_differences_and_are_harmonic() {
        let r = [0.7, -0.4, 1.1];
        let d = derivatives(r);
        assert!((d[0] - 1.0 / norm(r)).abs() < 1e-15);
        // Closed forms of orders one and two.
        let r1 = norm(r);
        for axis in 0..3 {
            let mut e = [0; 3];
            e[axis] = 1;
            let k = slot(e);
            assert!((d[k] + r[axis] / r1.powi(3)).abs() < 1e-14);
        }
        let xy = slot([1, 1, 0]);
        assert!((d[xy] - 3.0 * r[0] * r[1] / r1.powi(5)).abs() < 1e-14);
        // Each order against a central difference of the order below it.
        let h = 1e-5;
        for k in 1..TERMS {
            let n = INDEX[k];
            let axis = (0..3).find(|&a| n[a] > 0).unwrap();
            let mut m = n;
            m[axis] -= 1;
            let below = slot(m);
            let (mut up, mut dn) = (r, r);
            up[axis] += h;
            dn[axis] -= h;
            let fd = (derivatives(up)[below] - derivatives(dn)[below]) / (2.0 * h);
            assert!((d[k] - fd).abs() < 1e-7 * d[k].abs().max(1.0), "slot {k}");
        }
        // 1/r is harmonic: d_xx + d_yy + d_zz of any derivative vanishes.
        for (k, &[a, b, c]) in INDEX.iter().enumerate() {
            if a + b + c + 2 > ORDER {
                continue;
            }
            let xx = d[slot([a + 2, b, c])];
            let lap = xx + d[slot([a, b + 2, c])] + d[slot([a, b, c + 2])];
            assert!(lap.abs() < 1e-12 * xx.abs().max(1.0), "slot {k}");
        }
    }

    /// Point masses in a unit cube about `centre`, and a second cluster far away.
    fn cluster(seed: u64, centre: [f64; 3], n: usize) -> Vec<(f64, [f64; 3])> {
        let mut s = seed;
        let mut next = || crate::testing::lcg(&mut s) - 0.5;
        (0..n)
            .map(|_| {
                let m = 0.5 + next();
                (
                    m,
                    [centre[0] + next(), centre[1] + next(), centre[2] + next()],
                )
            })
            .collect()
    }

    fn centre_of_mass(points: &[(f64, [f64; 3])]) -> [f64; 3] {
        let mass: f64 = points.iter().map(|p| p.0).sum();
        let mut c = [0.0; 3];
        for (m, x) in points {
            for a in 0..3 {
                c[a] += m * x[a] / mass;
            }
        }
        c
    }

    fn multipole(points: &[(f64, [f64; 3])], centre: [f64; 3]) -> Coefficients {
        let mut out = [0.0; TERMS];
        for &(m, x) in points {
            add_point(&mut out, m, x, centre);
        }
        out
    }

    /// The field of `sources` at `x` by direct summation, per unit `G`.
    fn direct(sources: &[(f64, [f64; 3])], x: [f64; 3]) -> ([f64; 3], f64) {
        let (mut acc, mut phi) = ([0.0; 3], 0.0);
        for &(m, y) in sources {
            let d = sub(x, y);
            let r = norm(d);
            phi -= m / r;
            for a in 0..3 {
                acc[a] -= m * d[a] / r.powi(3);
            }
        }
        (acc, phi)
    }

    #[test]
    fn shifted_multipoles_equal_those_taken_about_the_new_centre() {
        let points = cluster(5, [0.0; 3], 50);
        let (c0, c1) = ([0.1, -0.2, 0.05], [-0.3, 0.25, 0.4]);
        let mut shifted = [0.0; TERMS];
        add_shifted_multipole(&mut shifted, &multipole(&points, c0), sub(c0, c1));
        let direct = multipole(&points, c1);
        for k in 0..TERMS {
            assert!((shifted[k] - direct[k]).abs() < 1e-13, "slot {k}");
        }
    }

    /// The worst relative force error at the particles of two unit clusters `distance`
    /// apart, from each end's expansion of the other; checks on the way that the receiving
    /// end's expansion seen from the other side equals the symmetric M2L's far end and that L2L
    /// keeps the field.
    fn far_field_error(distance: f64) -> f64 {
        let (za, zb) = ([distance, 0.5, -0.3], [0.0; 3]);
        let a = cluster(11, za, 40);
        let b = cluster(12, zb, 40);
        let (ca, cb) = (centre_of_mass(&a), centre_of_mass(&b));
        let (ma, mb) = (multipole(&a, ca), multipole(&b, cb));
        assert!(ma[1].abs() < 1e-13 && ma[2].abs() < 1e-13 && ma[3].abs() < 1e-13);
        // The pair in lane 0, and seen from the other end in lane 1.
        let r = [sub(ca, cb), sub(cb, ca), sub(ca, cb), sub(ca, cb)];
        let (mut near, mut far) = ([[0.0; TERMS]; LANES], [[0.0; TERMS]; LANES]);
        m2l_lanes(
            r,
            [&ma, &mb, &ma, &ma],
            [&mb, &ma, &mb, &mb],
            &mut near,
            &mut far,
        );
        let (fa, fb, one_sided) = (near[0], far[0], near[1]);
        for k in 0..TERMS {
            assert!(
                (one_sided[k] - fb[k]).abs() < 1e-15 * fb[0].abs(),
                "slot {k}"
            );
        }
        let child = [ca[0] + 0.2, ca[1] - 0.1, ca[2] + 0.15];
        let mut fc = [0.0; TERMS];
        add_shifted_local(&mut fc, &fa, sub(child, ca));
        let mut worst: f64 = 0.0;
        for (&(_, x), &(_, y)) in a.iter().zip(&b) {
            let (exact, exact_phi) = direct(&b, x);
            let (acc, phi) = evaluate(&fa, sub(x, ca));
            let (acc_c, phi_c) = evaluate(&fc, sub(x, child));
            worst = worst.max(norm(sub(acc, exact)) / norm(exact));
            assert!((phi - exact_phi).abs() < 1e-3 * exact_phi.abs());
            assert!(norm(sub(acc, acc_c)) < 1e-9 * norm(exact));
            assert!((phi - phi_c).abs() < 1e-12 * phi.abs());
            let (exact, _) = direct(&a, y);
            let (acc, _) = evaluate(&fb, sub(y, cb));
            worst = worst.max(norm(sub(acc, exact)) / norm(exact));
        }
        worst
    }

    #[test]
    fn the_far_field_converges_at_the_order_of_the_expansion() {
        // (r_A + r_B) / R is about 0.43 at distance 4: theta^ORDER = 3.4e-2.
        let (near, far) = (far_field_error(4.0), far_field_error(8.0));
        assert!(near < 1e-2, "{near}");
        // The force takes derivatives of 1/r up to ORDER: its relative error falls as
        // R^-ORDER (measured 4.02).
        let rate = (near / far).log2();
        assert!(rate > ORDER as f64 - 0.25, "{near} -> {far}: rate {rate}");
    }

    #[test]
    fn a_point_with_a_cell_is_the_m2l_of_a_cell_of_its_mass_alone_to_the_bit() {
        let b = cluster(21, [0.0; 3], 30);
        let cb = centre_of_mass(&b);
        let mb = multipole(&b, cb);
        // Four points about three cell sizes away, one massless (a short block's spare lane).
        let points = cluster(22, [2.5, -1.0, 1.5], LANES);
        let m = std::array::from_fn(|l| if l < 3 { points[l].0 } else { 0.0 });
        let r = std::array::from_fn(|l| sub(points[l].1, cb));
        let (mut field, mut fb) = ([([0.0; 3], 0.0); LANES], [[0.0; TERMS]; LANES]);
        point_m2l_lanes(r, m, &mb, &mut field, &mut fb);
        let cells: [Coefficients; LANES] = std::array::from_fn(|l| {
            let mut c = [0.0; TERMS];
            c[0] = m[l];
            c
        });
        let (mut near, mut far) = ([[0.0; TERMS]; LANES], [[0.0; TERMS]; LANES]);
        m2l_lanes(
            r,
            std::array::from_fn(|l| &cells[l]),
            [&mb; LANES],
            &mut near,
            &mut far,
        );
        for l in 0..LANES {
            assert_eq!(field[l], evaluate(&near[l], [0.0; 3]), "lane {l}");
            assert_eq!(fb[l], far[l], "lane {l}");
            // And it is the cell's field at the point, to the expansion's accuracy.
            let (exact, _) = direct(&b, points[l].1);
            assert!(
                norm(sub(field[l].0, exact)) < 1e-3 * norm(exact),
                "lane {l}"
            );
        }
        assert!(fb[3].iter().all(|&f| f == 0.0));
    }
}
