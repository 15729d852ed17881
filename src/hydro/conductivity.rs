//! Artificial conductivity (Price 2008, eq. 28) as a value with its parameters:
//!
//! `(du_i/dt)_cond = sum_j m_j alpha_u v_sig,u (u_i - u_j) / rhobar_ij  dWbar_ij/dr`,
//!
//! `dWbar_ij/dr = (dW(r_ij, h_i)/dr + dW(r_ij, h_j)/dr) / 2` (negative, so heat flows from the
//! hotter particle to the colder), `rhobar_ij = (rho_i + rho_j)/2`. The pair term of `i` is
//! minus `m_i / m_j` times that of `j`: the exchange conserves the total energy to round-off.
//! The signal speed is either `|v_ij . x_ij| / r_ij` (Wadsley et al. 2008, Price et al. 2018:
//! no conduction in hydrostatic equilibrium, so suitable for self-gravitating gas) or
//! `sqrt(|p_i - p_j| / rhobar_ij)` (Price 2008: it removes the pressure blip at a contact
//! discontinuity, but also conducts in a pressure gradient held by gravity).
//!
//! The force loop takes the conduction as a type ([`EnergyDiffusion`]), so a run without it
//! costs nothing per pair.

use crate::hydro::settings::ConductionSignal;

use crate::hydro::settings::Conductivity;

/// What conduction adds to a pair's `du_i/dt` term.
pub trait EnergyDiffusion: Send + Sync {
    /// `du` with the conduction of `j` on `i` added; `(u, rho)` of both, `m_j`,
    /// `vr_r = v_ij . x_ij / r_ij` and the mean kernel derivative `dw_bar`.
    fn add(&self, du: f64, i: (f64, f64), j: (f64, f64), m_j: f64, vr_r: f64, dw_bar: f64) -> f64;
}

/// No conduction (the paper's scheme).
pub struct NoConduction;

impl EnergyDiffusion for NoConduction {
    #[inline(always)]
    fn add(&self, du: f64, _: (f64, f64), _: (f64, f64), _: f64, _: f64, _: f64) -> f64 {
        du
    }
}

/// The conduction's parameters, fixed for a run.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Conduction {
    pub alpha_u: f64,
    pub signal: ConductionSignal,
    /// `gamma - 1`, for the pressures of the pressure signal.
    pub gamma_minus_1: f64,
}

impl Conduction {
    pub fn new(settings: &Conductivity, gamma: f64) -> Self {
        Conduction {
            alpha_u: settings.alpha_u,
            signal: settings.signal,
            gamma_minus_1: gamma - 1.0,
        }
    }

    /// The pair's signal speed.
    #[inline(always)]
    pub fn signal_speed(
        &self,
        (u_i, rho_i): (f64, f64),
        (u_j, rho_j): (f64, f64),
        vr_r: f64,
    ) -> f64 {
        match self.signal {
            ConductionSignal::Velocity => vr_r.abs(),
            ConductionSignal::Pressure => {
                let dp = self.gamma_minus_1 * (rho_i * u_i - rho_j * u_j);
                (dp.abs() / (0.5 * (rho_i + rho_j))).sqrt()
            }
        }
    }
}

impl EnergyDiffusion for Conduction {
    #[inline(always)]
    fn add(&self, du: f64, i: (f64, f64), j: (f64, f64), m_j: f64, vr_r: f64, dw_bar: f64) -> f64 {
        let v = self.signal_speed(i, j, vr_r);
        du + m_j * self.alpha_u * v * (i.0 - j.0) * dw_bar / (0.5 * (i.1 + j.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn conduction(signal: ConductionSignal) -> Conduction {
        Conduction::new(
            &Conductivity {
                alpha_u: 1.0,
                signal,
            },
            5.0 / 3.0,
        )
    }

    #[test]
    fn a_uniform_state_conducts_nothing() {
        for signal in [ConductionSignal::Velocity, ConductionSignal::Pressure] {
            let c = conduction(signal);
            assert_eq!(c.add(0.0, (2.0, 1.0), (2.0, 1.0), 0.1, -3.0, -5.0), 0.0);
        }
        // The pressure signal vanishes where the pressure is continuous, even across a jump
        // in u (a contact in equilibrium); the velocity signal vanishes at rest.
        let p = conduction(ConductionSignal::Pressure);
        assert_eq!(p.signal_speed((2.0, 1.0), (1.0, 2.0), 0.7), 0.0);
        let v = conduction(ConductionSignal::Velocity);
        assert_eq!(v.add(0.0, (2.0, 1.0), (1.0, 1.0), 0.1, 0.0, -5.0), 0.0);
    }

    #[test]
    fn heat_flows_from_hot_to_cold_and_the_exchange_conserves_energy() {
        for signal in [ConductionSignal::Velocity, ConductionSignal::Pressure] {
            let c = conduction(signal);
            let (i, j, m_i, m_j) = ((3.0, 1.0), (1.0, 1.5), 0.02, 0.05);
            let (vr_r, dw) = (-0.4, -7.0);
            let du_i = c.add(0.0, i, j, m_j, vr_r, dw);
            let du_j = c.add(0.0, j, i, m_i, vr_r, dw);
            assert!(du_i < 0.0 && du_j > 0.0, "{du_i} {du_j}");
            assert!((m_i * du_i + m_j * du_j).abs() < 1e-16 * (m_i * du_i).abs());
        }
    }

    #[test]
    fn known_values() {
        // Velocity: 0.05 * 1 * 0.4 * (3 - 1) * -7 / 1.25.
        let c = conduction(ConductionSignal::Velocity);
        let du = c.add(1.0, (3.0, 1.0), (1.0, 1.5), 0.05, -0.4, -7.0);
        assert_relative_eq!(
            du,
            1.0 - 0.05 * 0.4 * 2.0 * 7.0 / 1.25,
            max_relative = 1e-15
        );
        // Pressure: p_i = 2/3 * 3 = 2, p_j = 2/3 * 1.5 = 1, v = sqrt(1 / 1.25).
        let c = conduction(ConductionSignal::Pressure);
        assert_relative_eq!(
            c.signal_speed((3.0, 1.0), (1.0, 1.5), 9.0),
            (1.0f64 / 1.25).sqrt(),
            max_relative = 1e-15
        );
    }
}
