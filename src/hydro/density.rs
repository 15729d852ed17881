//! Density pair terms.
//!
//! `rho_i = sum_j m_j W(r_ij, h_i)` (gather, self term included), with
//! `d rho_i / d h_i = sum_j m_j dW(r_ij, h_i)/dh_i` for the Newton iteration of `h` and the
//! grad-h factor, and the velocity derivatives at the same `h` (as SWIFT's density loop):
//! `div v_i = -1/rho_i sum_j m_j v_ij . grad_i W(r_ij, h_i)`,
//! `curl v_i = -1/rho_i sum_j m_j v_ij x grad_i W(r_ij, h_i)`.

use crate::dim::Vector;
use crate::kernel::Kernel;
use glam::DVec3;

/// The most `h` may grow by in one density evaluation (and `1 / H_GROWTH` the most it may
/// shrink by).
pub const H_GROWTH: f64 = 2.0;

/// `(m_j W(r, h), m_j dW/dh)`: one neighbour's part of `rho_i` and `d rho_i / d h_i`.
#[inline(always)]
pub fn density_pair<K: Kernel, V: Vector>(r: f64, m_j: f64, inv_h: f64) -> (f64, f64) {
    let (w, dh) = K::value_dh::<V>(r, inv_h);
    (m_j * w, m_j * dh)
}

/// `(-m_j v_ij . grad_i W, -m_j v_ij x grad_i W)`: one neighbour's part of `rho_i div v_i`
/// and `rho_i curl v_i`, `dx = x_i - x_j`, `dv = v_i - v_j`.
#[inline(always)]
pub fn velocity_gradient_pair<K: Kernel, V: Vector>(
    dx: V,
    r: f64,
    dv: V,
    m_j: f64,
    inv_h: f64,
) -> (f64, DVec3) {
    let g = K::grad(dx, r, inv_h);
    (-(m_j * dv.dot(g)), -(V::cross3(dv, g) * m_j))
}

/// The grad-h factor `Omega_i = 1 + h_i / (D rho_i) d rho_i / d h_i`.
#[inline(always)]
pub fn grad_h_factor(d: usize, h: f64, rho: f64, drho_dh: f64) -> f64 {
    1.0 + h / (d as f64 * rho) * drho_dh
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::kernel::{CubicSpline, WendlandC4};
    use approx::assert_relative_eq;
    use glam::DVec2;

    #[test]
    fn density_term_is_the_kernel_value_times_mass() {
        let (w, dh) = density_pair::<CubicSpline, DVec1>(0.5, 2.0, 1.0);
        // w(0.5) = 1 - 3/8 + 3/32 = 0.71875, C_1 = 2/3.
        assert_relative_eq!(w, 2.0 * 2.0 / 3.0 * 0.71875, max_relative = 1e-15);
        let (_, dh_k) = CubicSpline::value_dh::<DVec1>(0.5, 1.0);
        assert_eq!(dh, 2.0 * dh_k);
        assert_eq!(
            density_pair::<WendlandC4, DVec2>(10.0, 1.0, 1.0),
            (0.0, 0.0)
        );
    }

    #[test]
    fn uniform_expansion_has_divergence_d_and_no_curl() {
        // v = x on a 2D lattice: div v = 2, curl v = 0 at the centre.
        let dx = 0.1;
        let h = 1.2 * dx;
        let (mut rho, mut div, mut curl) = (0.0, 0.0, DVec3::ZERO);
        for a in -6..=6 {
            for b in -6..=6 {
                let xj = DVec2::new(a as f64 * dx, b as f64 * dx);
                let sep = -xj;
                let r = sep.length();
                let m = dx * dx;
                rho += density_pair::<CubicSpline, DVec2>(r, m, 1.0 / h).0;
                let (dv, cv) =
                    velocity_gradient_pair::<CubicSpline, DVec2>(sep, r, -xj, m, 1.0 / h);
                div += dv;
                curl += cv;
            }
        }
        assert_relative_eq!(rho, 1.0, max_relative = 2e-3);
        assert_relative_eq!(div / rho, 2.0, max_relative = 1e-2);
        assert!(curl.length() < 1e-12);
    }

    #[test]
    fn grad_h_factor_of_a_constant_density_is_one() {
        assert_eq!(grad_h_factor(3, 0.1, 2.0, 0.0), 1.0);
        assert_relative_eq!(grad_h_factor(2, 0.5, 1.0, -1.0), 0.75);
    }
}
