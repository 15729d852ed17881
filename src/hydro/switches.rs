//! Time-dependent viscosity switches as per-particle formulas: each particle carries its own
//! `alpha_i` in `[alpha_min, alpha]` (`alpha` of the scenario's viscosity is the full
//! strength), integrated over the time `dt` between two evaluations of the derivatives.
//!
//! * Morris & Monaghan (1997), in the form of Rosswog et al. (2000):
//!   `d alpha_i/dt = -(alpha_i - alpha_min)/tau_i + max(-div v_i, 0) (alpha - alpha_i)`,
//!   `tau_i = h_i / (decay c_i)`. The equation is linear in `alpha_i`; with its coefficients
//!   held at the evaluation's values it is integrated exactly (an exponential relaxation to its
//!   equilibrium), so no step is too long for it.
//! * Cullen & Dehnen (2010): the shock indicator `A_i = xi_i max(-d(div v_i)/dt, 0)` sets the
//!   local value `alpha_loc = alpha A_i / (A_i + c_i^2 / H_i^2)` (`H_i` the kernel's support
//!   radius); a particle below it jumps to it, one above decays to it as
//!   `alpha_loc + (alpha_i - alpha_loc) exp(-dt/tau_i)`, never below `alpha_min`. The limiter
//!   `xi_i = (2 (1 - R_i)^4 div v_i)^2 / ((2 (1 - R_i)^4 div v_i)^2 + |curl v_i|^2)` keeps the
//!   viscosity off in shear flows (their eq. 18 with the vorticity in place of the shear
//!   tensor, as Balsara's switch has it), and `R_i = 1/rho_i sum_j sign(div v_j) m_j W_ij`
//!   (their eq. 17) tells a convergent flow (`R ~ -1`) from a particle whose neighbours
//!   diverge (`R ~ 1`, the noise the switch must not trigger on). As SPHENIX does, the time
//!   derivative of `div v` is the difference of the last two evaluations over the time between
//!   them, and the sound speed stands for the signal speed.

/// `alpha_i` after `dt` of the Morris-Monaghan equation at `div v`, `c` and `h`.
#[inline]
pub fn morris_monaghan(
    alpha: f64,
    (alpha_min, alpha_max): (f64, f64),
    decay: f64,
    (div_v, c, h): (f64, f64, f64),
    dt: f64,
) -> f64 {
    let inv_tau = decay * c / h;
    let source = (-div_v).max(0.0);
    let rate = inv_tau + source;
    if rate.is_nan() || rate <= 0.0 {
        return alpha;
    }
    let equilibrium = (alpha_min * inv_tau + alpha_max * source) / rate;
    equilibrium + (alpha - equilibrium) * (-rate * dt).exp()
}

/// The Cullen-Dehnen limiter `xi` from `R`, `div v` and `|curl v|`; 1 in a flow without
/// either derivative.
#[inline]
pub fn limiter(r: f64, div_v: f64, curl_v: f64) -> f64 {
    let s = 2.0 * (1.0 - r).powi(4) * div_v;
    let s2 = s * s;
    let total = s2 + curl_v * curl_v;
    if total > 0.0 { s2 / total } else { 1.0 }
}

/// `alpha_loc = alpha A / (A + c^2/H^2)`, `A = xi max(-d(div v)/dt, 0)`.
#[inline]
pub fn local_alpha(alpha_max: f64, xi: f64, ddiv_dt: f64, c: f64, support: f64) -> f64 {
    let a = xi * (-ddiv_dt).max(0.0);
    let damping = c * c / (support * support);
    if a > 0.0 {
        alpha_max * a / (a + damping)
    } else {
        0.0
    }
}

/// `alpha_i` after `dt` of the Cullen-Dehnen switch with the local value `alpha_loc`.
#[inline]
pub fn cullen_dehnen(
    alpha: f64,
    alpha_loc: f64,
    alpha_min: f64,
    decay: f64,
    (c, h): (f64, f64),
    dt: f64,
) -> f64 {
    let target = alpha_loc.max(alpha_min);
    if alpha <= target {
        return target;
    }
    target + (alpha - target) * (-dt * decay * c / h).exp()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn morris_monaghan_decays_at_the_stated_rate_without_compression() {
        // tau = h / (decay c) = 0.1 / (0.1 * 2) = 0.5: after one tau, 1/e of the excess is left.
        let a = morris_monaghan(1.0, (0.1, 1.0), 0.1, (0.0, 2.0, 0.1), 0.5);
        assert_relative_eq!(a, 0.1 + 0.9 / std::f64::consts::E, max_relative = 1e-14);
        // Two half steps are one whole step: the solution is exact, not a discretisation.
        let half = morris_monaghan(1.0, (0.1, 1.0), 0.1, (0.0, 2.0, 0.1), 0.25);
        let twice = morris_monaghan(half, (0.1, 1.0), 0.1, (0.0, 2.0, 0.1), 0.25);
        assert_relative_eq!(twice, a, max_relative = 1e-14);
        // Expansion does not drive it.
        let a = morris_monaghan(1.0, (0.1, 1.0), 0.1, (5.0, 2.0, 0.1), 0.5);
        assert_relative_eq!(a, 0.1 + 0.9 / std::f64::consts::E, max_relative = 1e-14);
    }

    #[test]
    fn morris_monaghan_rises_in_compression_to_its_equilibrium() {
        // div v = -38, 1/tau = 2: equilibrium (0.1 * 2 + 1 * 38) / 40 = 0.955.
        let a = morris_monaghan(0.1, (0.1, 1.0), 0.1, (-38.0, 2.0, 0.1), 1.0);
        assert_relative_eq!(a, 0.955, max_relative = 1e-12);
        let early = morris_monaghan(0.1, (0.1, 1.0), 0.1, (-38.0, 2.0, 0.1), 0.01);
        assert!(early > 0.1 && early < 0.955);
        // Never above alpha_max, however long the step.
        assert!(morris_monaghan(0.5, (0.1, 1.0), 0.1, (-1e9, 2.0, 0.1), 10.0) <= 1.0);
    }

    #[test]
    fn limiter_values() {
        // A convergent flow (R = -1) without vorticity: full switch.
        assert_eq!(limiter(-1.0, -3.0, 0.0), 1.0);
        // All neighbours diverging (R = 1): off, whatever the particle's own div v.
        assert_eq!(limiter(1.0, -3.0, 0.5), 0.0);
        // Equal compression and vorticity at R = 0: (2 d)^2 / ((2 d)^2 + d^2) = 0.8.
        assert_relative_eq!(limiter(0.0, -1.0, 1.0), 0.8, max_relative = 1e-15);
        assert_eq!(limiter(0.3, 0.0, 0.0), 1.0);
    }

    #[test]
    fn cullen_dehnen_jumps_up_and_decays_down() {
        // A = 300, c^2/H^2 = 100: alpha_loc = 2 * 300 / 400 = 1.5.
        let loc = local_alpha(2.0, 1.0, -300.0, 1.0, 0.1);
        assert_relative_eq!(loc, 1.5, max_relative = 1e-15);
        assert_eq!(local_alpha(2.0, 1.0, 300.0, 1.0, 0.1), 0.0);
        assert_eq!(cullen_dehnen(0.2, loc, 0.0, 0.1, (1.0, 0.05), 1e-3), 1.5);
        // tau = h / (decay c) = 0.05 / 0.1 = 0.5: one tau leaves 1/e of the excess.
        let a = cullen_dehnen(1.5, 0.0, 0.02, 0.1, (1.0, 0.05), 0.5);
        assert_relative_eq!(a, 0.02 + 1.48 / std::f64::consts::E, max_relative = 1e-14);
        assert_eq!(cullen_dehnen(0.01, 0.0, 0.02, 0.1, (1.0, 0.05), 0.5), 0.02);
    }
}
