//! SPH kernels as types.
//!
//! Convention used everywhere in nebula: `h` is the smoothing length of the paper, defined so
//! that every kernel resolves the same scale at the same `h`. For the paper's M4 cubic spline
//! the support is `2h`; any other kernel `K` is stretched so that its standard deviation
//! `sigma_K` (with `sigma^2 = <r^2>/D` over the kernel) equals the cubic spline's at the same `h`.
//! Its support is then `H = s_K h` with `s_K = 2 gamma_K / gamma_M4`, where `gamma_K = H /
//! (2 sigma_K)` is SWIFT's `kernel_gamma` (Dehnen & Aly 2012). So `h = eta (m/rho)^(1/D)`
//! means the same resolution for every kernel.
//!
//! The neighbour number follows the kernel as Dehnen & Aly (2012) advise: the higher-order
//! kernels are meant to be used with more neighbours, so each kernel scales the scenario's
//! `eta` (given for the cubic spline) by its `ETA_SCALE`, chosen for the 3D neighbour numbers
//! `N = 4 pi/3 (s_K eta_K)^3` of 58 (M4 at `eta = 1.2`), 113 (M6, as Phantom), 100 (Wendland C2),
//! 200 (C4) and 400 (C6).
//!
//! `W(r, h) = C_D / h^D w(r/h)` with the kernel's shape `w` and normalisation `C_D` in `D`
//! dimensions. A system is generic over its kernel type, so the kernel costs no dispatch in a
//! pair loop; the scenario's `hydro.kernel` picks the instantiation once ([`with_kernel`]).
//!
//! | kernel | shape in `q = r/H` | `gamma` 1D / 2D / 3D |
//! |---|---|---|
//! | `CubicSpline` (M4) | `(1 - q)^3_+ /4 ... ` with `s = 2q`: `1/4 (2 - s)^3_+ - (1 - s)^3_+` | 1.732051 / 1.778002 / 1.825742 |
//! | `QuinticSpline` (M6) | with `s = 3q`: `(3 - s)^5_+ - 6 (2 - s)^5_+ + 15 (1 - s)^5_+` | 2.121320 / 2.158131 / 2.195775 |
//! | `WendlandC2` | 1D `(1-q)^3 (1+3q)`, 2D/3D `(1-q)^4 (1+4q)` | 1.620185 / 1.897367 / 1.936492 |
//! | `WendlandC4` | 1D `(1-q)^5 (1+5q+8q^2)`, 2D/3D `(1-q)^6 (1+6q+35/3 q^2)` | 1.936492 / 2.171239 / 2.207940 |
//! | `WendlandC6` | 1D `(1-q)^7 (1+7q+19q^2+21q^3)`, 2D/3D `(1-q)^8 (1+8q+25q^2+32q^3)` | 2.207940 / 2.415230 / 2.449490 |

use crate::dim::Vector;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Run `$body` with `$k` bound to the kernel type of the [`KernelKind`] `$kind`.
#[macro_export]
macro_rules! with_kernel {
    ($kind:expr, $k:ident => $body:expr) => {
        match $kind {
            $crate::kernel::KernelKind::CubicSpline => {
                type $k = $crate::kernel::CubicSpline;
                $body
            }
            $crate::kernel::KernelKind::QuinticSpline => {
                type $k = $crate::kernel::QuinticSpline;
                $body
            }
            $crate::kernel::KernelKind::WendlandC2 => {
                type $k = $crate::kernel::WendlandC2;
                $body
            }
            $crate::kernel::KernelKind::WendlandC4 => {
                type $k = $crate::kernel::WendlandC4;
                $body
            }
            $crate::kernel::KernelKind::WendlandC6 => {
                type $k = $crate::kernel::WendlandC6;
                $body
            }
        }
    };
}
pub use with_kernel;

/// Which kernel a scenario asks for (`hydro.kernel`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KernelKind {
    /// The M4 cubic spline (the paper's).
    #[default]
    CubicSpline,
    /// The M6 quintic spline.
    QuinticSpline,
    WendlandC2,
    WendlandC4,
    WendlandC6,
}

impl KernelKind {
    pub const ALL: [KernelKind; 5] = [
        KernelKind::CubicSpline,
        KernelKind::QuinticSpline,
        KernelKind::WendlandC2,
        KernelKind::WendlandC4,
        KernelKind::WendlandC6,
    ];

    /// The kernel's name, as SWIFT writes it into its snapshots.
    pub fn name(self) -> &'static str {
        with_kernel!(self, K => K::NAME)
    }

    /// Support radius in units of `h` in `d` dimensions.
    pub fn support(self, d: usize) -> f64 {
        with_kernel!(self, K => K::support(d))
    }

    /// SWIFT's `kernel_gamma`: the support over twice the standard deviation.
    pub fn gamma(self, d: usize) -> f64 {
        with_kernel!(self, K => K::GAMMA[d - 1])
    }

    /// The factor on the cubic spline's `eta` that gives this kernel its neighbour number.
    pub fn eta_scale(self) -> f64 {
        with_kernel!(self, K => K::ETA_SCALE)
    }
}

/// `gamma` of the cubic spline, which fixes the common scale of all kernels.
const M4_GAMMA: [f64; 3] = [1.732_050_807_568_877, 1.778_002, 1.825_741_858_350_553_7];

/// An SPH kernel: a shape of compact support with its normalisation per dimension.
///
/// Implementors give the shape `f(q)` on `q = r/H` in `[0, 1]` and its derivative, the
/// normalisation `A_D` of `A_D / H^D f(r/H)`, and `gamma`; the provided methods turn these
/// into nebula's `W(r, h)` and its derivatives.
pub trait Kernel: Copy + Clone + Send + Sync + std::fmt::Debug + 'static {
    /// The name SWIFT uses for it.
    const NAME: &'static str;
    /// `gamma_K = H / (2 sigma_K)` in 1, 2, 3 dimensions.
    const GAMMA: [f64; 3];
    /// `eta_K / eta_M4` (see the module's documentation).
    const ETA_SCALE: f64;

    /// `(f(q), f'(q))` for `0 <= q`, zero from `q = 1` on.
    fn shape(d: usize, q: f64) -> (f64, f64);

    /// `A_D`: `A_D / H^D f(r/H)` integrates to one.
    fn norm_support(d: usize) -> f64;

    /// Support `H / h` in `d` dimensions.
    #[inline(always)]
    fn support(d: usize) -> f64 {
        2.0 * Self::GAMMA[d - 1] / M4_GAMMA[d - 1]
    }

    /// `(w(s), dw/ds)` of nebula's `W = C_D / h^D w(r/h)`, `C_D = A_D / s_K^D`.
    #[inline(always)]
    fn shape_h(d: usize, s: f64) -> (f64, f64) {
        let inv = 1.0 / Self::support(d);
        let (f, df) = Self::shape(d, s * inv);
        (f, df * inv)
    }

    /// `C_D` of `W = C_D / h^D w(r/h)`.
    #[inline(always)]
    fn norm(d: usize) -> f64 {
        Self::norm_support(d) / Self::support(d).powi(d as i32)
    }

    /// `W(r, h)` given `r` and `1/h`.
    #[inline(always)]
    fn value<V: Vector>(r: f64, inv_h: f64) -> f64 {
        Self::norm(V::D) * inv_h_pow::<V>(inv_h) * Self::shape_h(V::D, r * inv_h).0
    }

    /// `dW/dr` given `r` and `1/h`.
    #[inline(always)]
    fn dr<V: Vector>(r: f64, inv_h: f64) -> f64 {
        Self::norm(V::D) * inv_h_pow::<V>(inv_h) * inv_h * Self::shape_h(V::D, r * inv_h).1
    }

    /// `(W, dW/dh)` together: `dW/dh = -(D w(s) + s w'(s)) C_D / h^(D+1)`.
    #[inline(always)]
    fn value_dh<V: Vector>(r: f64, inv_h: f64) -> (f64, f64) {
        let s = r * inv_h;
        let (w, dw) = Self::shape_h(V::D, s);
        let norm = Self::norm(V::D) * inv_h_pow::<V>(inv_h);
        (norm * w, -norm * inv_h * (V::D as f64 * w + s * dw))
    }

    /// `grad_i W(x_i - x_j, h)` for the separation `dx = x_i - x_j` of length `r` (zero at
    /// `r = 0`, where `dx = 0`: the division is bounded away from zero instead of branched on,
    /// so that the pair loops run in vector lanes).
    #[inline(always)]
    fn grad<V: Vector>(dx: V, r: f64, inv_h: f64) -> V {
        dx * (Self::dr::<V>(r, inv_h) / r.max(f64::MIN_POSITIVE))
    }
}

#[inline(always)]
fn inv_h_pow<V: Vector>(inv_h: f64) -> f64 {
    match V::D {
        1 => inv_h,
        2 => inv_h * inv_h,
        _ => inv_h * inv_h * inv_h,
    }
}

/// The M4 cubic spline, support `2h`: `w(s) = 1/4 (2 - s)_+^3 - (1 - s)_+^3`, i.e.
/// `1 - 3/2 s^2 + 3/4 s^3` for `s < 1` and `1/4 (2 - s)^3` for `1 <= s < 2`;
/// `C_1 = 2/3`, `C_2 = 10/(7 pi)`, `C_3 = 1/pi`. Written directly in `s = r/h` (the truncated
/// powers are branch-free, which keeps the pair loops vectorisable).
#[derive(Copy, Clone, Debug)]
pub struct CubicSpline;

impl CubicSpline {
    /// Dimensionless shape `w(s)`, `s = r/h`.
    #[inline(always)]
    pub fn w(s: f64) -> f64 {
        let a = (2.0 - s).max(0.0);
        let b = (1.0 - s).max(0.0);
        0.25 * a * a * a - b * b * b
    }
}

impl Kernel for CubicSpline {
    const NAME: &'static str = "Cubic spline (M4)";
    const GAMMA: [f64; 3] = M4_GAMMA;
    const ETA_SCALE: f64 = 1.0;

    fn shape(d: usize, q: f64) -> (f64, f64) {
        let (w, dw) = Self::shape_h(d, 2.0 * q);
        (w, 2.0 * dw)
    }

    fn norm_support(d: usize) -> f64 {
        Self::norm(d) * 2f64.powi(d as i32)
    }

    #[inline(always)]
    fn support(_d: usize) -> f64 {
        2.0
    }

    #[inline(always)]
    fn shape_h(_d: usize, s: f64) -> (f64, f64) {
        let a = (2.0 - s).max(0.0);
        let b = (1.0 - s).max(0.0);
        (0.25 * a * a * a - b * b * b, -0.75 * a * a + 3.0 * b * b)
    }

    #[inline(always)]
    fn norm(d: usize) -> f64 {
        match d {
            1 => 2.0 / 3.0,
            2 => 10.0 / (7.0 * PI),
            _ => 1.0 / PI,
        }
    }
}

/// The M6 quintic spline: with `t = 3q`, `f = (3 - t)_+^5 - 6 (2 - t)_+^5 + 15 (1 - t)_+^5`;
/// `A_D = 3/120, 63/(478 pi), 27/(120 pi)`.
#[derive(Copy, Clone, Debug)]
pub struct QuinticSpline;

impl Kernel for QuinticSpline {
    const NAME: &'static str = "Quintic spline (M6)";
    const GAMMA: [f64; 3] = [2.121_320, 2.158_131, 2.195_775];
    const ETA_SCALE: f64 = 1.04;

    #[inline(always)]
    fn shape(_d: usize, q: f64) -> (f64, f64) {
        let t = 3.0 * q;
        let a = (3.0 - t).max(0.0);
        let b = (2.0 - t).max(0.0);
        let c = (1.0 - t).max(0.0);
        let (a2, b2, c2) = (a * a, b * b, c * c);
        let f = a2 * a2 * a - 6.0 * b2 * b2 * b + 15.0 * c2 * c2 * c;
        let df = -15.0 * (a2 * a2 - 6.0 * b2 * b2 + 15.0 * c2 * c2);
        (f, df)
    }

    fn norm_support(d: usize) -> f64 {
        match d {
            1 => 3.0 / 120.0,
            2 => 63.0 / (478.0 * PI),
            _ => 27.0 / (120.0 * PI),
        }
    }
}

/// Wendland C2 (Wendland 1995, Dehnen & Aly 2012).
#[derive(Copy, Clone, Debug)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const NAME: &'static str = "Wendland C2";
    const GAMMA: [f64; 3] = [1.620_185, 1.897_367, 1.936_492];
    const ETA_SCALE: f64 = 1.13;

    #[inline(always)]
    fn shape(d: usize, q: f64) -> (f64, f64) {
        let a = (1.0 - q).max(0.0);
        if d == 1 {
            let a2 = a * a;
            (a2 * a * (1.0 + 3.0 * q), -12.0 * q * a2)
        } else {
            let a3 = a * a * a;
            (a3 * a * (1.0 + 4.0 * q), -20.0 * q * a3)
        }
    }

    fn norm_support(d: usize) -> f64 {
        match d {
            1 => 5.0 / 4.0,
            2 => 7.0 / PI,
            _ => 21.0 / (2.0 * PI),
        }
    }
}

/// Wendland C4.
#[derive(Copy, Clone, Debug)]
pub struct WendlandC4;

impl Kernel for WendlandC4 {
    const NAME: &'static str = "Wendland C4";
    const GAMMA: [f64; 3] = [1.936_492, 2.171_239, 2.207_940];
    const ETA_SCALE: f64 = 1.25;

    #[inline(always)]
    fn shape(d: usize, q: f64) -> (f64, f64) {
        let a = (1.0 - q).max(0.0);
        if d == 1 {
            let a4 = a * a * a * a;
            let f = a4 * a * (1.0 + 5.0 * q + 8.0 * q * q);
            (f, -14.0 * q * (1.0 + 4.0 * q) * a4)
        } else {
            let a5 = a * a * a * a * a;
            let f = a5 * a * (1.0 + 6.0 * q + 35.0 / 3.0 * q * q);
            (f, -56.0 / 3.0 * q * (1.0 + 5.0 * q) * a5)
        }
    }

    fn norm_support(d: usize) -> f64 {
        match d {
            1 => 3.0 / 2.0,
            2 => 9.0 / PI,
            _ => 495.0 / (32.0 * PI),
        }
    }
}

/// Wendland C6.
#[derive(Copy, Clone, Debug)]
pub struct WendlandC6;

impl Kernel for WendlandC6 {
    const NAME: &'static str = "Wendland C6";
    const GAMMA: [f64; 3] = [2.207_940, 2.415_230, 2.449_490];
    const ETA_SCALE: f64 = 1.42;

    #[inline(always)]
    fn shape(d: usize, q: f64) -> (f64, f64) {
        let a = (1.0 - q).max(0.0);
        if d == 1 {
            let a6 = a * a * a * a * a * a;
            let f = a6 * a * (1.0 + 7.0 * q + 19.0 * q * q + 21.0 * q * q * q);
            (f, -6.0 * q * (3.0 + 18.0 * q + 35.0 * q * q) * a6)
        } else {
            let a7 = a * a * a * a * a * a * a;
            let f = a7 * a * (1.0 + 8.0 * q + 25.0 * q * q + 32.0 * q * q * q);
            (f, -22.0 * q * (1.0 + 7.0 * q + 16.0 * q * q) * a7)
        }
    }

    fn norm_support(d: usize) -> f64 {
        match d {
            1 => 55.0 / 32.0,
            2 => 78.0 / (7.0 * PI),
            _ => 1365.0 / (64.0 * PI),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use approx::assert_relative_eq;
    use glam::{DVec2, DVec3};

    /// `(integral of W, <r^2>)` over the support by the midpoint rule in spherical shells.
    fn moments<K: Kernel, V: Vector>(h: f64) -> (f64, f64) {
        let d = V::D;
        let n = 200_000;
        let reach = K::support(d) * h;
        let dr = reach / n as f64;
        let surface = [2.0, 2.0 * PI, 4.0 * PI][d - 1];
        let (mut total, mut second) = (0.0, 0.0);
        for k in 0..n {
            let r = (k as f64 + 0.5) * dr;
            let shell = surface * r.powi(d as i32 - 1) * K::value::<V>(r, 1.0 / h) * dr;
            total += shell;
            second += shell * r * r;
        }
        (total, second)
    }

    fn check_normalisation<K: Kernel>() {
        fn one<K: Kernel, V: Vector>() {
            for h in [0.3, 1.0, 2.7] {
                let (total, second) = moments::<K, V>(h);
                assert!(
                    (total - 1.0).abs() < 1e-6,
                    "{} D = {}: {total}",
                    K::NAME,
                    V::D
                );
                // The common scale: sigma^2 = <r^2>/D is the cubic spline's at every h.
                let (_, m4) = moments::<CubicSpline, V>(h);
                assert_relative_eq!(second, m4, max_relative = 1e-5);
            }
            // gamma as SWIFT tabulates it.
            let sigma = (moments::<K, V>(1.0).1 / V::D as f64).sqrt();
            assert_relative_eq!(
                K::support(V::D) / (2.0 * sigma),
                K::GAMMA[V::D - 1],
                max_relative = 2e-6
            );
        }
        one::<K, DVec1>();
        one::<K, DVec2>();
        one::<K, DVec3>();
    }

    fn check_derivatives<K: Kernel>() {
        fn gradient<K: Kernel, V: Vector>(x: V, h: f64) {
            let g = K::grad(x, x.norm2().sqrt(), 1.0 / h);
            let eps = 1e-6;
            for axis in 0..V::D {
                let (mut xp, mut xm) = (x, x);
                xp.set(axis, x.get(axis) + eps);
                xm.set(axis, x.get(axis) - eps);
                let fd = (K::value::<V>(xp.norm2().sqrt(), 1.0 / h)
                    - K::value::<V>(xm.norm2().sqrt(), 1.0 / h))
                    / (2.0 * eps);
                assert!(
                    (g.get(axis) - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{} D = {}, axis {axis}: {} vs finite difference {fd}",
                    K::NAME,
                    V::D,
                    g.get(axis)
                );
            }
        }
        fn h_derivative<K: Kernel, V: Vector>() {
            let h: f64 = 0.7;
            for k in 1..24 {
                let r = k as f64 * 0.1 * h;
                let eps = 1e-7;
                let fd = (K::value::<V>(r, 1.0 / (h + eps)) - K::value::<V>(r, 1.0 / (h - eps)))
                    / (2.0 * eps);
                let (w, dh) = K::value_dh::<V>(r, 1.0 / h);
                assert_eq!(w, K::value::<V>(r, 1.0 / h));
                assert!(
                    (dh - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{} D = {}: r {r}: {dh} vs {fd}",
                    K::NAME,
                    V::D
                );
            }
        }
        for &s in &[0.1, 0.45, 0.9, 1.3, 1.77, 2.2] {
            gradient::<K, DVec1>(DVec1(s), 1.0);
            gradient::<K, DVec1>(DVec1(-s * 0.7), 0.6);
            gradient::<K, DVec2>(DVec2::new(0.6 * s, -0.5 * s), 0.8);
            gradient::<K, DVec3>(DVec3::new(0.3 * s, 0.5 * s, -0.6 * s), 1.1);
        }
        h_derivative::<K, DVec1>();
        h_derivative::<K, DVec2>();
        h_derivative::<K, DVec3>();
    }

    fn check_support<K: Kernel>() {
        for d in 1..=3 {
            let s = K::support(d);
            let (inside, _) = K::shape_h(d, 0.999 * s);
            assert!(inside > 0.0, "{} D = {d}", K::NAME);
            assert_eq!(K::shape_h(d, s), (0.0, 0.0));
            assert_eq!(K::shape_h(d, 1.5 * s), (0.0, 0.0));
            // Monotonically falling from the centre.
            let mut last = f64::INFINITY;
            for k in 0..100 {
                let (w, dw) = K::shape_h(d, k as f64 * 0.01 * s);
                assert!(w <= last && dw <= 0.0);
                last = w;
            }
        }
    }

    #[test]
    fn every_kernel_is_normalised_with_the_common_scale() {
        for kind in KernelKind::ALL {
            with_kernel!(kind, K => check_normalisation::<K>());
        }
    }

    #[test]
    fn every_kernel_derivative_matches_finite_differences() {
        for kind in KernelKind::ALL {
            with_kernel!(kind, K => check_derivatives::<K>());
        }
    }

    #[test]
    fn every_kernel_vanishes_at_its_support() {
        for kind in KernelKind::ALL {
            with_kernel!(kind, K => check_support::<K>());
        }
    }

    #[test]
    fn cubic_spline_shape_matches_the_piecewise_form() {
        for k in 0..=40 {
            let s = k as f64 * 0.05;
            let expect = if s < 1.0 {
                1.0 - 1.5 * s * s + 0.75 * s * s * s
            } else if s < 2.0 {
                0.25 * (2.0 - s).powi(3)
            } else {
                0.0
            };
            assert_relative_eq!(CubicSpline::w(s), expect, epsilon = 1e-14);
        }
        assert_eq!(KernelKind::CubicSpline.support(3), 2.0);
        // The 3D neighbour numbers the eta scales are chosen for, at the cubic spline's 1.2.
        for (kind, n) in [
            (KernelKind::CubicSpline, 58.0),
            (KernelKind::QuinticSpline, 113.0),
            (KernelKind::WendlandC2, 100.0),
            (KernelKind::WendlandC4, 200.0),
            (KernelKind::WendlandC6, 400.0),
        ] {
            let reach = kind.support(3) * 1.2 * kind.eta_scale();
            let got = 4.0 / 3.0 * PI * reach.powi(3);
            assert!((got / n - 1.0).abs() < 0.015, "{kind:?}: {got}");
        }
        // Wendland C4 in 3D: s_K = 2 * 2.207940 / 1.825742.
        assert_relative_eq!(
            KernelKind::WendlandC4.support(3),
            2.418_66,
            max_relative = 1e-5
        );
    }
}
