//! Momentum and energy pair terms.
//!
//! With grad-h terms ([`GradH`], the default, as in Gadget-2, Phantom and SWIFT; Springel &
//! Hernquist 2002):
//!
//! `dv_i/dt = - sum_j m_j [ p_i/(Omega_i rho_i^2) grad_i W(r_ij, h_i)
//!                        + p_j/(Omega_j rho_j^2) grad_i W(r_ij, h_j) + Pi_ij gradbar_ij ]`
//! `du_i/dt =   sum_j m_j [ p_i/(Omega_i rho_i^2) grad_i W(r_ij, h_i) + Pi_ij/2 gradbar_ij ] . v_ij`
//!
//! and without them the paper's equations ([`KernelAverage`]), `Omega = 1` and both pressure
//! terms on the kernel average `gradbar_ij = (grad_i W(r_ij, h_i) + grad_i W(r_ij, h_j))/2`:
//!
//! `dv_i/dt = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) gradbar_ij`
//! `du_i/dt =   sum_j m_j (p_i/rho_i^2 + Pi_ij/2) v_ij . gradbar_ij`.
//!
//! The grad-h form is the one derived from the SPH Lagrangian with `h = eta (m/rho)^(1/D)`: its
//! pressure force is consistent with the summed density, so shock jumps come out right (the
//! paper's form over-estimates the momentum flux by the kernel's gradient error, about 2% in 1D
//! at `eta = 1.2`). In both forms the force of `j` on `i` is minus that of `i` on `j`, so total
//! momentum is conserved to round-off, and each pair's work on `u` matches its work on the
//! kinetic energy.

use crate::dim::Vector;
use crate::hydro::conductivity::EnergyDiffusion;
use crate::hydro::viscosity::{Monaghan, ViscositySide};
use crate::kernel::Kernel;
use crate::lanes::LANES;
use crate::pairs::Pair;

/// Per-particle factors of the force pair terms, computed once per evaluation. Packed in one
/// record, so a pair reads its neighbour's factors from one place.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct ForceTerms {
    pub h: f64,
    pub inv_h: f64,
    /// `p / (Omega rho^2)` (`Omega = 1` without grad-h).
    pub pressure: f64,
    pub c: f64,
    pub rho: f64,
    /// Viscosity switch factor.
    pub f: f64,
    pub m: f64,
    /// `u`, for the conduction.
    pub u: f64,
}

impl ForceTerms {
    fn viscosity(&self) -> ViscositySide {
        ViscositySide {
            h: self.h,
            c: self.c,
            rho: self.rho,
            f: self.f,
        }
    }
}

/// The [`ForceTerms`] of a block's neighbours ([`crate::pairs::PairBlock`]), one array per
/// factor, so that a loop over the lanes reads each factor with one vector load.
#[derive(Copy, Clone, Debug)]
pub struct TermLanes {
    h: [f64; LANES],
    inv_h: [f64; LANES],
    pressure: [f64; LANES],
    c: [f64; LANES],
    rho: [f64; LANES],
    f: [f64; LANES],
    m: [f64; LANES],
    u: [f64; LANES],
}

impl TermLanes {
    /// The factors of particles `j`.
    #[inline(always)]
    pub fn gather(terms: &[ForceTerms], j: &[usize; LANES]) -> Self {
        let mut t = TermLanes {
            h: [0.0; LANES],
            inv_h: [0.0; LANES],
            pressure: [0.0; LANES],
            c: [0.0; LANES],
            rho: [0.0; LANES],
            f: [0.0; LANES],
            m: [0.0; LANES],
            u: [0.0; LANES],
        };
        for l in 0..LANES {
            let s = &terms[j[l]];
            t.h[l] = s.h;
            t.inv_h[l] = s.inv_h;
            t.pressure[l] = s.pressure;
            t.c[l] = s.c;
            t.rho[l] = s.rho;
            t.f[l] = s.f;
            t.m[l] = s.m;
            t.u[l] = s.u;
        }
        t
    }

    /// Lane `l`'s factors.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> ForceTerms {
        ForceTerms {
            h: self.h[l],
            inv_h: self.inv_h[l],
            pressure: self.pressure[l],
            c: self.c[l],
            rho: self.rho[l],
            f: self.f[l],
            m: self.m[l],
            u: self.u[l],
        }
    }
}

/// Which kernel gradients the two pressure terms use.
pub trait PressureForm: Send + Sync + 'static {
    /// Whether `Omega` divides the pressure factor.
    const GRAD_H: bool;
    /// `(w_i, w_j)` from `dW(r, h_i)/dr`, `dW(r, h_j)/dr` and their mean.
    fn weights(dw_i: f64, dw_j: f64, dw_bar: f64) -> (f64, f64);
}

/// Each pressure term on its own particle's kernel, with `Omega`.
pub struct GradH;

impl PressureForm for GradH {
    const GRAD_H: bool = true;
    #[inline(always)]
    fn weights(dw_i: f64, dw_j: f64, _: f64) -> (f64, f64) {
        (dw_i, dw_j)
    }
}

/// The paper's form: both terms on the mean gradient.
pub struct KernelAverage;

impl PressureForm for KernelAverage {
    const GRAD_H: bool = false;
    #[inline(always)]
    fn weights(_: f64, _: f64, dw_bar: f64) -> (f64, f64) {
        (dw_bar, dw_bar)
    }
}

/// One pair's contribution to particle `i`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ForcePair<V: Vector> {
    /// To `dv_i/dt`.
    pub acc: V,
    /// To `du_i/dt`.
    pub du: f64,
    /// `mu_ij` of the viscosity (`<= 0`), for the signal speed.
    pub mu: f64,
    /// `w_ij = v_ij . x_ij / r_ij`, for the pairwise signal speed.
    pub w: f64,
}

/// The pressure, viscous and conduction pair term of `j` on `i`; zero for coincident
/// particles. Written without branches (the divisions by `r` bounded away from zero, the
/// viscosity's receding pairs masked by arithmetic) so that a block of pairs runs in vector
/// lanes ([`crate::pairs::PairBlock`]).
#[inline(always)]
pub fn force_pair<K: Kernel, V: Vector, P: PressureForm, C: EnergyDiffusion>(
    ti: &ForceTerms,
    tj: &ForceTerms,
    pair: &Pair<V>,
    visc: &Monaghan,
    conduction: &C,
) -> ForcePair<V> {
    // The same as `r` for any separation above 2e-308; coincident particles get `e = 0` and
    // `dW/dr(0) = 0`, so every term is zero.
    let r_div = pair.r.max(f64::MIN_POSITIVE);
    let inv_r = 1.0 / r_div;
    let e = pair.dx * inv_r;
    let dw_i = K::dr::<V>(pair.r, ti.inv_h);
    let dw_j = K::dr::<V>(pair.r, tj.inv_h);
    let dw_bar = 0.5 * (dw_i + dw_j);
    let vr = pair.dv.dot(pair.dx);
    let (pi, mu) = visc.pair(vr, pair.r, &ti.viscosity(), &tj.viscosity());
    let (w_i, w_j) = P::weights(dw_i, dw_j, dw_bar);
    let m = tj.m;
    let du = m * (ti.pressure * w_i + 0.5 * pi * dw_bar) * pair.dv.dot(e);
    ForcePair {
        acc: -(e * (m * (ti.pressure * w_i + tj.pressure * w_j + pi * dw_bar))),
        du: conduction.add(du, (ti.u, ti.rho), (tj.u, tj.rho), m, vr / r_div, dw_bar),
        mu,
        w: vr * inv_r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hydro::conductivity::{Conduction, NoConduction};
    use crate::hydro::settings::ConductionSignal;
    use crate::hydro::settings::Conductivity;
    use crate::kernel::{CubicSpline, QuinticSpline};
    use approx::assert_relative_eq;
    use glam::DVec2;

    const VISC: Monaghan = crate::hydro::viscosity::TEST_VISCOSITY;

    fn terms(h: f64, p: f64, rho: f64, m: f64) -> ForceTerms {
        ForceTerms {
            h,
            inv_h: 1.0 / h,
            pressure: p / (rho * rho),
            c: 1.3,
            rho,
            f: 0.7,
            m,
            u: 1.0 + p,
        }
    }

    fn both<P: PressureForm, C: EnergyDiffusion>(
        ti: &ForceTerms,
        tj: &ForceTerms,
        x: DVec2,
        v: DVec2,
        cond: &C,
    ) -> (ForcePair<DVec2>, ForcePair<DVec2>) {
        let pair = |dx: DVec2, dv: DVec2| Pair {
            j: 0,
            dx,
            r: dx.length(),
            dv,
        };
        (
            force_pair::<CubicSpline, DVec2, P, C>(ti, tj, &pair(x, v), &VISC, cond),
            force_pair::<CubicSpline, DVec2, P, C>(tj, ti, &pair(-x, -v), &VISC, cond),
        )
    }

    fn check_exchange<P: PressureForm, C: EnergyDiffusion>(cond: &C) {
        let ti = terms(0.1, 2.0, 1.0, 0.01);
        let tj = terms(0.13, 0.5, 1.5, 0.02);
        let (x, v) = (DVec2::new(0.08, -0.05), DVec2::new(-0.7, 0.3));
        let (a, b) = both::<P, C>(&ti, &tj, x, v, cond);
        // Momentum: m_i a_i = -m_j a_j.
        let net = a.acc * ti.m + b.acc * tj.m;
        assert!(net.length() < 1e-15 * (a.acc * ti.m).length(), "{net:?}");
        // Energy: the pair's work on u equals minus its work on the kinetic energy.
        let thermal = ti.m * a.du + tj.m * b.du;
        assert_relative_eq!(thermal, -(ti.m * a.acc.dot(v)), max_relative = 1e-12);
        assert_eq!(a.mu, b.mu);
        assert!(a.mu < 0.0);
    }

    #[test]
    fn pair_forces_are_antisymmetric_and_conserve_energy() {
        check_exchange::<GradH, _>(&NoConduction);
        check_exchange::<KernelAverage, _>(&NoConduction);
        // The conduction moves energy between the two and adds none.
        for signal in [ConductionSignal::Velocity, ConductionSignal::Pressure] {
            let cond = Conduction::new(
                &Conductivity {
                    alpha_u: 1.0,
                    signal,
                },
                5.0 / 3.0,
            );
            check_exchange::<GradH, _>(&cond);
            check_exchange::<KernelAverage, _>(&cond);
        }
    }

    #[test]
    fn conduction_changes_only_the_energy_rate() {
        let ti = terms(0.1, 2.0, 1.0, 0.01);
        let tj = terms(0.13, 0.5, 1.5, 0.02);
        let (x, v) = (DVec2::new(0.08, -0.05), DVec2::new(-0.7, 0.3));
        let cond = Conduction::new(
            &Conductivity {
                alpha_u: 1.0,
                signal: ConductionSignal::Velocity,
            },
            5.0 / 3.0,
        );
        let (a, _) = both::<GradH, _>(&ti, &tj, x, v, &NoConduction);
        let (b, _) = both::<GradH, _>(&ti, &tj, x, v, &cond);
        assert_eq!((a.acc, a.mu), (b.acc, b.mu));
        // u_i = 3 > u_j = 1.5: i loses energy to j.
        assert!(b.du < a.du);
    }

    #[test]
    fn pressure_alone_pushes_apart_with_the_known_value() {
        // At rest: no viscosity, p_i/rho_i^2 = 2, p_j/rho_j^2 = 0.5 on the same h.
        let ti = terms(0.1, 2.0, 1.0, 1.0);
        let tj = terms(0.1, 0.5, 1.0, 1.0);
        let dx = DVec2::new(0.1, 0.0);
        let pair = Pair {
            j: 0,
            dx,
            r: 0.1,
            dv: DVec2::ZERO,
        };
        let f = force_pair::<QuinticSpline, DVec2, GradH, _>(&ti, &tj, &pair, &VISC, &NoConduction);
        let dw = QuinticSpline::dr::<DVec2>(0.1, 10.0);
        assert!(dw < 0.0);
        assert_relative_eq!(f.acc.x, -(2.5 * dw), max_relative = 1e-15);
        assert_eq!(f.acc.y, 0.0);
        assert_eq!((f.du, f.mu), (0.0, 0.0));
        let zero = Pair { r: 0.0, ..pair };
        assert_eq!(
            force_pair::<QuinticSpline, DVec2, GradH, _>(&ti, &tj, &zero, &VISC, &NoConduction).acc,
            DVec2::ZERO
        );
    }

    #[test]
    fn the_forms_differ_only_with_unequal_smoothing_lengths() {
        let ti = terms(0.1, 2.0, 1.0, 1.0);
        let x = DVec2::new(0.07, 0.02);
        let v = DVec2::new(-0.1, 0.0);
        let (a, _) = both::<GradH, _>(&ti, &terms(0.1, 1.0, 1.0, 1.0), x, v, &NoConduction);
        let (b, _) = both::<KernelAverage, _>(&ti, &terms(0.1, 1.0, 1.0, 1.0), x, v, &NoConduction);
        assert_eq!(a, b);
        let (a, _) = both::<GradH, _>(&ti, &terms(0.15, 1.0, 1.0, 1.0), x, v, &NoConduction);
        let (b, _) =
            both::<KernelAverage, _>(&ti, &terms(0.15, 1.0, 1.0, 1.0), x, v, &NoConduction);
        assert_ne!(a.acc, b.acc);
    }
}
