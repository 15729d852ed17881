//! Gravitational softening by the cubic-spline kernel (Price & Monaghan 2007).
//!
//! A softened particle is the mass distribution `m W(r, eps)` of the 3D M4 kernel with
//! support `2 eps`, whatever the dimension of the run: the paper's 2D problems are thin sheets
//! in 3D gravity. Beyond `2 eps` the field is exactly Newtonian. In terms of `q = r / eps`:
//!
//! * potential `phi = G m / eps * phi_s(q)`, with `phi_s(q) = -1/q` for `q >= 2`;
//! * acceleration `a = -G m (x_i - x_j) K`, `K = k_s(q) / eps^3`, `k_s(q) = 1/q^3` for `q >= 2`.
//!
//! `k_s(q) = phi_s'(q) / q`; at `q = 0`, `k_s = 4/3` and `phi_s = -7/5`.
//! The Plummer-equivalent softening (same central potential) is `eps / 1.4`.

/// `k_s(q)`: the acceleration factor times `eps^3`.
#[inline(always)]
pub fn force_factor(q: f64) -> f64 {
    if q < 1.0 {
        force_inner(q)
    } else if q < 2.0 {
        force_outer(q)
    } else {
        1.0 / (q * q * q)
    }
}

/// `phi_s(q)`: the potential times `eps / (G m)`.
#[inline(always)]
pub fn potential_factor(q: f64) -> f64 {
    if q < 1.0 {
        potential_inner(q)
    } else if q < 2.0 {
        potential_outer(q)
    } else {
        -1.0 / q
    }
}

#[inline(always)]
fn force_inner(q: f64) -> f64 {
    let q2 = q * q;
    4.0 / 3.0 - 1.2 * q2 + 0.5 * q2 * q
}

/// The polynomial part of `k_s` on `1 <= q < 2`; the whole is this minus `1 / (15 q^3)`.
#[inline(always)]
fn force_outer_poly(q: f64) -> f64 {
    let q2 = q * q;
    let q3 = q2 * q;
    8.0 / 3.0 - 3.0 * q + 1.2 * q2 - q3 * (1.0 / 6.0)
}

#[inline(always)]
fn force_outer(q: f64) -> f64 {
    force_outer_poly(q) - 1.0 / (15.0 * (q * q * q))
}

#[inline(always)]
fn potential_inner(q: f64) -> f64 {
    let q2 = q * q;
    2.0 / 3.0 * q2 - 0.3 * q2 * q2 + 0.1 * q2 * q2 * q - 1.4
}

/// The polynomial part of `phi_s` on `1 <= q < 2`; the whole is this plus `1 / (15 q)`.
#[inline(always)]
fn potential_outer_poly(q: f64) -> f64 {
    let q2 = q * q;
    4.0 / 3.0 * q2 - q2 * q + 0.3 * q2 * q2 - q2 * q2 * q * (1.0 / 30.0) - 1.6
}

#[inline(always)]
fn potential_outer(q: f64) -> f64 {
    potential_outer_poly(q) + 1.0 / (15.0 * q)
}

/// [`softened`] without branches and with no division, for vector instructions: every piece
/// is evaluated and the right one picked, and `1/q = eps / r` comes from `inv_r = 1 / r`
/// (`inv = 1 / eps`). Equal to [`softened`] to round-off, not to the bit.
#[inline(always)]
pub fn softened_select(r: f64, inv_r: f64, eps: f64, inv: f64) -> (f64, f64) {
    let q = r * inv;
    let s = eps * inv_r;
    let s3 = s * s * s;
    let inv3 = inv * inv * inv;
    let (fi, fo) = (
        force_inner(q) * inv3,
        (force_outer_poly(q) - s3 * (1.0 / 15.0)) * inv3,
    );
    let (pi, po) = (
        potential_inner(q) * inv,
        (potential_outer_poly(q) + s * (1.0 / 15.0)) * inv,
    );
    let far = (inv_r * inv_r * inv_r, -inv_r);
    if q < 1.0 {
        (fi, pi)
    } else if q < 2.0 {
        (fo, po)
    } else {
        far
    }
}

/// `d phi / d eps` per `G m`: `-(phi_s(q) + q^2 k_s(q)) / eps^2`, zero beyond the support. The
/// adaptive-softening correction of the force needs it.
#[inline(always)]
pub fn potential_deps(r: f64, eps: f64) -> f64 {
    let inv = 1.0 / eps;
    let q = r * inv;
    if q >= 2.0 {
        return 0.0;
    }
    -(potential_factor(q) + q * q * force_factor(q)) * inv * inv
}

/// `(K, phi / (G m))` at distance `r` for softening length `eps` (support `2 eps`):
/// the acceleration is `-G m dx K`.
#[inline(always)]
pub fn softened(r: f64, eps: f64) -> (f64, f64) {
    let inv = 1.0 / eps;
    let q = r * inv;
    (force_factor(q) * inv * inv * inv, potential_factor(q) * inv)
}

/// `(K, phi / (G m))` of the pair `i, j` with the adaptive softening `eps = h`: the mean of the
/// two particles' kernels, so the pair force stays antisymmetric.
#[inline(always)]
pub fn softened_pair(r: f64, h_i: f64, h_j: f64) -> (f64, f64) {
    let (ki, pi) = softened(r, h_i);
    let (kj, pj) = softened(r, h_j);
    (0.5 * (ki + kj), 0.5 * (pi + pj))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;
    use approx::assert_relative_eq;

    /// The 3D M4 kernel with support 2h: `W = w(q) / (pi h^3)`.
    fn kernel_3d(r: f64, h: f64) -> f64 {
        CubicSpline::w(r / h) / (std::f64::consts::PI * h * h * h)
    }

    #[test]
    fn force_is_the_pull_of_the_enclosed_kernel_mass() {
        let h = 0.7;
        for &r in &[0.05, 0.3, 0.69, 0.71, 1.0, 1.39, 1.41, 2.5] {
            let steps = 20000;
            let enclosed: f64 = (0..steps)
                .map(|k| {
                    let s = (k as f64 + 0.5) * r / steps as f64;
                    4.0 * std::f64::consts::PI * s * s * kernel_3d(s, h) * r / steps as f64
                })
                .sum();
            let (k, _) = softened(r, h);
            assert_relative_eq!(k * r, enclosed / (r * r), max_relative = 1e-7);
        }
    }

    #[test]
    fn potential_is_continuous_and_its_slope_is_the_force() {
        for &q in &[0.3, 1.0, 1.7, 2.0, 3.0] {
            let e = 1e-9;
            {
                assert_relative_eq!(
                    potential_factor(q - e),
                    potential_factor(q + e),
                    epsilon = 1e-8
                );
                assert_relative_eq!(
                    force_factor(q - e),
                    force_factor(q + e),
                    max_relative = 1e-7
                );
            }
            let d = 1e-6;
            let slope = (potential_factor(q + d) - potential_factor(q - d)) / (2.0 * d);
            assert_relative_eq!(slope, force_factor(q) * q, epsilon = 1e-8);
        }
        for &r in &[0.0, 0.2, 0.9, 1.5, 1.99, 2.5] {
            let e = 1e-6;
            let slope = (softened(r, 0.8 + e).1 - softened(r, 0.8 - e).1) / (2.0 * e);
            assert_relative_eq!(potential_deps(r, 0.8), slope, epsilon = 1e-7);
        }
        assert_eq!(potential_factor(0.0), -1.4);
        assert_eq!(force_factor(0.0), 4.0 / 3.0);
        assert_eq!(softened(3.0, 1.0), (1.0 / 27.0, -1.0 / 3.0));
    }

    #[test]
    fn branch_free_kernel_is_the_kernel_to_round_off() {
        let eps = 0.37;
        for k in 1..3000 {
            let r = k as f64 * 1e-3 * eps;
            let (k0, p0) = softened(r, eps);
            let (k1, p1) = softened_select(r, 1.0 / r, eps, 1.0 / eps);
            assert_relative_eq!(k0, k1, max_relative = 1e-13);
            assert_relative_eq!(p0, p1, max_relative = 1e-13);
        }
        // At r = 0 the inner piece is picked, whatever the others give.
        let (k, p) = softened_select(0.0, f64::INFINITY, eps, 1.0 / eps);
        assert_relative_eq!(k, softened(0.0, eps).0, max_relative = 1e-15);
        assert_relative_eq!(p, softened(0.0, eps).1, max_relative = 1e-15);
    }
}
