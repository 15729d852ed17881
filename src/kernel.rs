//! The M4 cubic spline kernel.
//!
//! Convention used everywhere in nebula: `h` is the smoothing length of the paper, the
//! kernel has compact support `2h` (`q = r/h < 2`), and
//! `W(r, h) = C_D / h^D * w(q)` with
//! `w(q) = 1/4 (2 - q)_+^3 - (1 - q)_+^3`, i.e. `1 - 3/2 q^2 + 3/4 q^3` for `q < 1` and
//! `1/4 (2 - q)^3` for `1 <= q < 2`; `C_1 = 2/3`, `C_2 = 10/(7 pi)`, `C_3 = 1/pi`.
//! The truncated-power form is branch-free, which keeps the pair loops vectorisable.

use crate::dim::Vector;
use std::f64::consts::PI;

/// Normalisation `C_D` of the cubic spline in `d` dimensions.
pub const fn norm(d: usize) -> f64 {
    match d {
        1 => 2.0 / 3.0,
        2 => 10.0 / (7.0 * PI),
        _ => 1.0 / PI,
    }
}

/// Radius of the kernel support in units of `h`.
pub const SUPPORT: f64 = 2.0;

/// Dimensionless shape `w(q)`.
#[inline(always)]
pub fn w(q: f64) -> f64 {
    let a = (2.0 - q).max(0.0);
    let b = (1.0 - q).max(0.0);
    0.25 * a * a * a - b * b * b
}

/// Derivative `dw/dq`.
#[inline(always)]
pub fn dw(q: f64) -> f64 {
    let a = (2.0 - q).max(0.0);
    let b = (1.0 - q).max(0.0);
    -0.75 * a * a + 3.0 * b * b
}

/// The kernel of one dimension, with `1/h` and `C_D` applied.
#[derive(Copy, Clone, Debug)]
pub struct CubicSpline<const D: usize>;

impl<const D: usize> CubicSpline<D> {
    const C: f64 = norm(D);

    #[inline(always)]
    fn inv_h_pow(inv_h: f64) -> f64 {
        match D {
            1 => inv_h,
            2 => inv_h * inv_h,
            _ => inv_h * inv_h * inv_h,
        }
    }

    /// `W(r, h)` given `r` and `1/h`.
    #[inline(always)]
    pub fn value(r: f64, inv_h: f64) -> f64 {
        Self::C * Self::inv_h_pow(inv_h) * w(r * inv_h)
    }

    /// `dW/dr` given `r` and `1/h`.
    #[inline(always)]
    pub fn dr(r: f64, inv_h: f64) -> f64 {
        Self::C * Self::inv_h_pow(inv_h) * inv_h * dw(r * inv_h)
    }

    /// `(W, dW/dh)` together, sharing the work.
    #[inline(always)]
    pub fn value_dh(r: f64, inv_h: f64) -> (f64, f64) {
        let q = r * inv_h;
        let a = (2.0 - q).max(0.0);
        let b = (1.0 - q).max(0.0);
        let w = 0.25 * a * a * a - b * b * b;
        let dw = -0.75 * a * a + 3.0 * b * b;
        let norm = Self::C * Self::inv_h_pow(inv_h);
        (norm * w, -norm * inv_h * (D as f64 * w + q * dw))
    }

    /// `dW/dh = -(D w(q) + q w'(q)) C_D / h^(D+1)`.
    #[inline(always)]
    pub fn dh(r: f64, inv_h: f64) -> f64 {
        let q = r * inv_h;
        -Self::C * Self::inv_h_pow(inv_h) * inv_h * (D as f64 * w(q) + q * dw(q))
    }
}

/// `grad_i W(r_i - r_j, h)` for the separation `dx = r_i - r_j` of length `r`.
#[inline(always)]
pub fn grad<V: Vector>(dx: V, r: f64, inv_h: f64) -> V {
    if r > 0.0 {
        dx * (kernel_dr::<V>(r, inv_h) / r)
    } else {
        V::ZERO
    }
}

/// `W(r, h)` for the dimension of `V`.
#[inline(always)]
pub fn kernel_value<V: Vector>(r: f64, inv_h: f64) -> f64 {
    match V::D {
        1 => CubicSpline::<1>::value(r, inv_h),
        2 => CubicSpline::<2>::value(r, inv_h),
        _ => CubicSpline::<3>::value(r, inv_h),
    }
}

/// `dW/dr` for the dimension of `V`.
#[inline(always)]
pub fn kernel_dr<V: Vector>(r: f64, inv_h: f64) -> f64 {
    match V::D {
        1 => CubicSpline::<1>::dr(r, inv_h),
        2 => CubicSpline::<2>::dr(r, inv_h),
        _ => CubicSpline::<3>::dr(r, inv_h),
    }
}

/// `(W, dW/dh)` for the dimension of `V`.
#[inline(always)]
pub fn kernel_value_dh<V: Vector>(r: f64, inv_h: f64) -> (f64, f64) {
    match V::D {
        1 => CubicSpline::<1>::value_dh(r, inv_h),
        2 => CubicSpline::<2>::value_dh(r, inv_h),
        _ => CubicSpline::<3>::value_dh(r, inv_h),
    }
}

/// `dW/dh` for the dimension of `V`.
#[inline(always)]
pub fn kernel_dh<V: Vector>(r: f64, inv_h: f64) -> f64 {
    match V::D {
        1 => CubicSpline::<1>::dh(r, inv_h),
        2 => CubicSpline::<2>::dh(r, inv_h),
        _ => CubicSpline::<3>::dh(r, inv_h),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use approx::assert_relative_eq;
    use glam::{DVec2, DVec3};

    /// Integral of `W` over its support by the midpoint rule in spherical shells.
    fn radial_integral(d: usize, h: f64) -> f64 {
        let n = 200_000;
        let dr = 2.0 * h / n as f64;
        let surface = match d {
            1 => 2.0,
            2 => 2.0 * PI,
            _ => 4.0 * PI,
        };
        (0..n)
            .map(|k| {
                let r = (k as f64 + 0.5) * dr;
                let value = match d {
                    1 => CubicSpline::<1>::value(r, 1.0 / h),
                    2 => CubicSpline::<2>::value(r, 1.0 / h),
                    _ => CubicSpline::<3>::value(r, 1.0 / h),
                };
                surface * r.powi(d as i32 - 1) * value * dr
            })
            .sum()
    }

    #[test]
    fn normalised_to_one_in_every_dimension() {
        for d in 1..=3 {
            for h in [0.3, 1.0, 2.7] {
                let total = radial_integral(d, h);
                assert!((total - 1.0).abs() < 1e-6, "D = {d}, h = {h}: {total}");
            }
        }
    }

    #[test]
    fn shape_matches_the_piecewise_form() {
        for k in 0..=40 {
            let q = k as f64 * 0.05;
            let expect = if q < 1.0 {
                1.0 - 1.5 * q * q + 0.75 * q * q * q
            } else if q < 2.0 {
                0.25 * (2.0 - q).powi(3)
            } else {
                0.0
            };
            assert_relative_eq!(w(q), expect, epsilon = 1e-14);
        }
        assert_eq!(w(2.5), 0.0);
        assert_eq!(dw(2.5), 0.0);
    }

    fn check_gradient<V: Vector>(x: V, h: f64) {
        let g = grad(x, x.norm2().sqrt(), 1.0 / h);
        let eps = 1e-6;
        for axis in 0..V::D {
            let mut xp = x;
            xp.set(axis, x.get(axis) + eps);
            let mut xm = x;
            xm.set(axis, x.get(axis) - eps);
            let fd = (kernel_value::<V>(xp.norm2().sqrt(), 1.0 / h)
                - kernel_value::<V>(xm.norm2().sqrt(), 1.0 / h))
                / (2.0 * eps);
            assert!(
                (g.get(axis) - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                "D = {}, axis {axis}: analytic {} vs finite difference {fd}",
                V::D,
                g.get(axis)
            );
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        for &s in &[0.1, 0.45, 0.9, 1.3, 1.77] {
            check_gradient(DVec1(s), 1.0);
            check_gradient(DVec1(-s * 0.7), 0.6);
            check_gradient(DVec2::new(0.6 * s, -0.5 * s), 0.8);
            check_gradient(DVec3::new(0.3 * s, 0.5 * s, -0.6 * s), 1.1);
        }
    }

    #[test]
    fn h_derivative_matches_finite_differences() {
        for &q in &[0.2, 0.8, 1.2, 1.9] {
            let h: f64 = 0.7;
            let r = q * h;
            let eps = 1e-7;
            let fd = (CubicSpline::<2>::value(r, 1.0 / (h + eps))
                - CubicSpline::<2>::value(r, 1.0 / (h - eps)))
                / (2.0 * eps);
            assert_relative_eq!(CubicSpline::<2>::dh(r, 1.0 / h), fd, max_relative = 1e-6);
            let (w, dh) = CubicSpline::<2>::value_dh(r, 1.0 / h);
            assert_eq!(w, CubicSpline::<2>::value(r, 1.0 / h));
            assert_relative_eq!(dh, fd, max_relative = 1e-6);
        }
    }
}
