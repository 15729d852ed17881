//! Artificial viscosity (Monaghan 1992) as a value with its parameters.
//!
//! `Pi_ij = fbar_ij (-alpha cbar_ij mu_ij + beta mu_ij^2) / rhobar_ij` for approaching pairs
//! (`v_ij . x_ij < 0`), zero otherwise, with `mu_ij = h_ij (v_ij . x_ij) / (r_ij^2 + eps h_ij^2)`,
//! `h_ij = (h_i + h_j)/2`, bars the pair means, and `fbar_ij = (f_i + f_j)/2` the mean of the
//! per-particle switch factors (Balsara's `f` today; a time-dependent switch supplies its own
//! per-particle factor the same way). The signal speed of the Courant condition is the
//! paper's `v_sig,i = c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)` (Monaghan 1992), or the
//! fastest pairwise signal `max_j (c_i + c_j - 3 min(0, w_ij))`, `w_ij = v_ij . x_ij / r_ij`
//! (Monaghan 1997; SWIFT's `beta = 3`).

use crate::hydro::settings::Viscosity;

/// The viscosity's parameters, fixed for a run.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Monaghan {
    pub alpha: f64,
    pub beta: f64,
    pub epsilon: f64,
}

impl Monaghan {
    /// The parameters of `v` in a run of `dimension` dimensions.
    pub fn new(v: &Viscosity, dimension: usize) -> Self {
        Monaghan {
            alpha: v.alpha,
            beta: v.beta(dimension),
            epsilon: v.epsilon,
        }
    }
}

/// What the viscosity needs of each particle of a pair.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ViscositySide {
    pub h: f64,
    pub c: f64,
    pub rho: f64,
    /// Switch factor.
    pub f: f64,
}

impl Monaghan {
    /// `(Pi_ij, mu_ij)` for a pair at distance `r` with `vr = v_ij . x_ij`; `(0, 0)` when the
    /// pair recedes. `mu_ij <= 0`.
    #[inline(always)]
    pub fn pair(&self, vr: f64, r: f64, i: &ViscositySide, j: &ViscositySide) -> (f64, f64) {
        let hij = 0.5 * (i.h + j.h);
        // A receding pair's `mu` is zero, and so its `Pi` (masked by arithmetic rather than
        // branched on, so that a block of pairs runs in vector lanes).
        let mu = hij * vr.min(0.0) / (r * r + self.epsilon * hij * hij);
        let cbar = 0.5 * (i.c + j.c);
        let rhobar = 0.5 * (i.rho + j.rho);
        let pi = 0.5 * (i.f + j.f) * (-self.alpha * cbar * mu + self.beta * mu * mu) / rhobar;
        (pi, mu)
    }

    /// `v_sig = c + 1.2 (alpha c + beta mu_max)`, `mu_max = max_j |mu_ij|`.
    #[inline(always)]
    pub fn signal_speed(&self, c: f64, mu_max: f64) -> f64 {
        c + 1.2 * (self.alpha * c + self.beta * mu_max)
    }
}

/// The signal speed between two particles, `c_i + c_j - 3 min(0, w_ij)` (Monaghan 1997), with
/// `w_ij = v_ij . x_ij / r_ij` (negative when they approach).
#[inline(always)]
pub fn pair_signal_speed(c_i: f64, c_j: f64, w: f64) -> f64 {
    c_i + c_j - 3.0 * w.min(0.0)
}

/// The parameters the pair-term tests use.
#[cfg(test)]
pub const TEST_VISCOSITY: Monaghan = Monaghan {
    alpha: 1.0,
    beta: 2.0,
    epsilon: 0.01,
};

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const VISC: Monaghan = TEST_VISCOSITY;

    fn side(f: f64) -> ViscositySide {
        ViscositySide {
            h: 0.1,
            c: 1.0,
            rho: 2.0,
            f,
        }
    }

    #[test]
    fn receding_pairs_feel_none() {
        assert_eq!(VISC.pair(0.5, 0.1, &side(1.0), &side(1.0)), (0.0, 0.0));
        assert_eq!(VISC.pair(0.0, 0.1, &side(1.0), &side(1.0)), (0.0, 0.0));
    }

    #[test]
    fn approaching_pair_has_the_monaghan_value_and_is_symmetric() {
        // r = 0.1, v_ij . x_ij = -0.1 (closing at 1): mu = 0.1 * -0.1 / (0.01 + 0.0001).
        let mu = 0.1 * -0.1 / (0.01 + 0.01 * 0.01);
        let expect = (-mu + 2.0 * mu * mu) / 2.0;
        let (pi, m) = VISC.pair(-0.1, 0.1, &side(1.0), &side(1.0));
        assert_relative_eq!(m, mu, max_relative = 1e-15);
        assert_relative_eq!(pi, expect, max_relative = 1e-15);
        assert!(pi > 0.0);
        let (a, _) = VISC.pair(-0.1, 0.1, &side(0.2), &side(0.6));
        let (b, _) = VISC.pair(-0.1, 0.1, &side(0.6), &side(0.2));
        assert_eq!(a, b);
        assert_relative_eq!(a, 0.4 * expect, max_relative = 1e-15);
    }

    #[test]
    fn signal_speed() {
        assert_relative_eq!(VISC.signal_speed(2.0, 0.5), 2.0 + 1.2 * (2.0 + 1.0));
    }

    #[test]
    fn pair_signal_speed_adds_only_approach() {
        assert_eq!(pair_signal_speed(1.0, 2.0, 0.5), 3.0);
        assert_eq!(pair_signal_speed(1.0, 2.0, -0.5), 4.5);
    }
}
