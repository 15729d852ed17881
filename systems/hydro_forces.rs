//! SPH momentum and energy equations with the Monaghan viscosity.
//!
//! With `grad_h` (the default, as in Gadget-2, Phantom and SWIFT; Springel & Hernquist 2002):
//!
//! `dv_i/dt = - sum_j m_j [ p_i/(Omega_i rho_i^2) grad_i W(r_ij, h_i)
//!                        + p_j/(Omega_j rho_j^2) grad_i W(r_ij, h_j) + Pi_ij gradbar_ij ]`
//! `du_i/dt =   sum_j m_j [ p_i/(Omega_i rho_i^2) grad_i W(r_ij, h_i) + Pi_ij/2 gradbar_ij ] . v_ij`
//!
//! and without it the paper's equations, `Omega = 1` and both pressure terms on the kernel
//! average `gradbar_ij = (grad_i W(r_ij, h_i) + grad_i W(r_ij, h_j))/2`:
//!
//! `dv_i/dt = - sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2 + Pi_ij) gradbar_ij`
//! `du_i/dt =   sum_j m_j (p_i/rho_i^2 + Pi_ij/2) v_ij . gradbar_ij`.
//!
//! The grad-h form is the one derived from the SPH Lagrangian with `h = eta (m/rho)^(1/D)`: its
//! pressure force is consistent with the summed density, so shock jumps come out right (the
//! paper's form over-estimates the momentum flux by the kernel's gradient error, about 2% in 1D
//! at `eta = 1.2`, and plateaus behind shocks settle that much off).
//!
//! Viscosity: `Pi_ij = (f_i + f_j)/2 (-alpha cbar mu + beta mu^2) / rhobar` for approaching
//! pairs, `mu = h_ij (v_ij . r_ij) / (r_ij^2 + eps h_ij^2)`, `h_ij = (h_i + h_j)/2`.
//! In both forms every pair force is antisymmetric, so the pair forces cancel exactly and
//! total momentum is conserved to round-off; each pair's work on `u` matches its work on the
//! kinetic energy, so total energy is conserved to the time-integration error.
//!
//! The signal speed for the Courant condition is
//! `v_sig,i = c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)` (Monaghan 1992).
//!
//! Reads: `Particles` (`x, v, m, h, rho, omega, p, c, f`), `NeighbourList`, `Domain`, `Settings`.
//! Writes: `Particles` (`acc, du, vsig`), `Acceleration`, `EnergyRate`, `SignalSpeed` (the first
//! force system: later ones add to these), `Health` on a non-finite result.

use crate::components::{Acceleration, EnergyRate, SignalSpeed};
use crate::dim::Vector;
use crate::domain::Domain;
use crate::kernel::kernel_dr;
use crate::pairs::{PairContext, par_map};
use crate::particles::Particles;
use crate::resources::{Health, NeighbourList, Settings, SimTime, Timings, Unphysical};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "hydro_forces";

/// Per-particle factors of the pair terms, computed once per evaluation rather than per pair.
/// Packed in one record per particle, so a pair reads its neighbour's factors from one place.
#[derive(Copy, Clone, Debug)]
pub struct Terms {
    pub h: f64,
    pub inv_h: f64,
    /// `p / (Omega rho^2)` (`Omega = 1` without grad-h).
    pub pressure: f64,
    pub c: f64,
    pub rho: f64,
    pub f: f64,
    pub m: f64,
}

impl Terms {
    pub fn of<V: Vector>(p: &Particles<V>, s: &Settings) -> Vec<Terms> {
        (0..p.len())
            .map(|i| {
                let omega = if s.grad_h { p.omega[i] } else { 1.0 };
                Terms {
                    h: p.h[i],
                    inv_h: 1.0 / p.h[i],
                    pressure: p.p[i] / (omega * p.rho[i] * p.rho[i]),
                    c: p.c[i],
                    rho: p.rho[i],
                    f: p.f[i],
                    m: p.m[i],
                }
            })
            .collect()
    }
}

/// `(dv/dt, du/dt, v_sig)` of slot `i`.
pub fn pair_forces<V: Vector>(
    ctx: &PairContext<V>,
    terms: &[Terms],
    s: &Settings,
    i: usize,
) -> (V, f64, f64) {
    let ti = terms[i];
    let inv_hi = ti.inv_h;
    let a_i = ti.pressure;
    let mut acc = V::ZERO;
    let mut du = 0.0;
    let mut mu_max: f64 = 0.0;
    ctx.for_each_pair(i, |pair| {
        let tj = &terms[pair.j];
        if pair.r == 0.0 {
            return;
        }
        let e = pair.dx * (1.0 / pair.r);
        let dw_i = kernel_dr::<V>(pair.r, inv_hi);
        let dw_j = kernel_dr::<V>(pair.r, tj.inv_h);
        let dw_bar = 0.5 * (dw_i + dw_j);
        let vr = pair.dv.dot(pair.dx);
        let mut visc = 0.0;
        if vr < 0.0 {
            let hij = 0.5 * (ti.h + tj.h);
            let mu = hij * vr / (pair.r * pair.r + s.epsilon * hij * hij);
            let cbar = 0.5 * (ti.c + tj.c);
            let rhobar = 0.5 * (ti.rho + tj.rho);
            visc = 0.5 * (ti.f + tj.f) * (-s.alpha * cbar * mu + s.beta * mu * mu) / rhobar;
            mu_max = mu_max.max(-mu);
        }
        let a_j = tj.pressure;
        let (w_i, w_j) = if s.grad_h {
            (dw_i, dw_j)
        } else {
            (dw_bar, dw_bar)
        };
        let m = tj.m;
        acc -= e * (m * (a_i * w_i + a_j * w_j + visc * dw_bar));
        du += m * (a_i * w_i + 0.5 * visc * dw_bar) * pair.dv.dot(e);
    });
    let vsig = ti.c + 1.2 * (s.alpha * ti.c + s.beta * mu_max);
    (acc, du, vsig)
}

#[allow(clippy::too_many_arguments)]
pub fn hydro_forces<V: Vector>(
    mut query: Query<(
        Entity,
        &mut Acceleration<V>,
        &mut EnergyRate,
        &mut SignalSpeed,
    )>,
    mut particles: ResMut<Particles<V>>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    settings: Res<Settings>,
    time: Res<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let out = {
        let ctx = PairContext {
            particles: &particles,
            neighbours: &list,
            domain: &domain,
        };
        let terms = Terms::of(&particles, &settings);
        par_map(particles.len(), |i| pair_forces(&ctx, &terms, &settings, i))
    };
    let p = &mut *particles;
    for (i, (a, du, vsig)) in out.into_iter().enumerate() {
        if !(a.norm2().is_finite() && du.is_finite()) {
            health.fail(Unphysical {
                system: NAME,
                particle: p.id[i],
                time: time.t,
                what: format!("acceleration {a:?}, energy rate {du}"),
                limit: false,
            });
        }
        p.acc[i] = a;
        p.du[i] = du;
        p.vsig[i] = vsig;
    }
    p.for_each_row(
        query.iter_mut().map(|(e, a, du, s)| (e, (a, du, s))),
        |slot, (mut a, mut du, mut s)| {
            a.0 = p.acc[slot];
            du.0 = p.du[slot];
            s.0 = p.vsig[slot];
        },
    );
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Mass, Velocity};
    use crate::dim::DVec1;
    use crate::domain::AxisBoundary;
    use crate::systems::testing::{lattice_1d, lattice_2d, world_with};
    use crate::systems::{
        density::density, eos::eos, neighbours::neighbours, tree_rebuild::tree_rebuild,
        viscosity_switch::viscosity_switch,
    };
    use glam::DVec2;

    fn derivatives<V: Vector>(world: &mut World) {
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<V>,
                neighbours::<V>,
                density::<V>,
                eos::<V>,
                viscosity_switch::<V>,
                hydro_forces::<V>,
            )
                .chain(),
        );
        schedule.run(world);
    }

    #[test]
    fn uniform_periodic_state_feels_no_force() {
        let n = 32;
        let init = lattice_2d(n, 1.0 / n as f64, 1.0, 2.5, |_| DVec2::ZERO);
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        derivatives::<DVec2>(&mut world);
        let p = world.resource::<Particles<DVec2>>();
        for i in 0..p.len() {
            assert!(p.acc[i].length() < 1e-10, "a = {:?}", p.acc[i]);
            assert!(p.du[i].abs() < 1e-12);
        }
    }

    #[test]
    fn pair_forces_cancel_in_a_random_state() {
        let mut init = lattice_1d(300, 0.01, 1.0, 1.0);
        for (k, p) in init.iter_mut().enumerate() {
            let s = (k as f64 * 0.731).sin();
            p.x.0 += 0.003 * s;
            p.v.0 = 2.0 * (k as f64 * 1.37).cos();
            p.u = 1.0 + 0.5 * s;
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        derivatives::<DVec1>(&mut world);
        let mut total = 0.0;
        let mut scale = 0.0;
        let mut power = 0.0;
        let mut power_scale = 0.0;
        for (m, v, a, du) in world
            .query::<(&Mass, &Velocity<DVec1>, &Acceleration<DVec1>, &EnergyRate)>()
            .iter(&world)
        {
            total += m.0 * a.0.0;
            scale += (m.0 * a.0.0).abs();
            power += m.0 * (v.0.0 * a.0.0 + du.0);
            power_scale += (m.0 * v.0.0 * a.0.0).abs();
        }
        assert!(scale > 1.0);
        assert!(total.abs() < 1e-13 * scale, "net force {total} of {scale}");
        assert!(power.abs() < 1e-12 * power_scale, "net power {power}");
    }

    #[test]
    fn pressure_pushes_from_high_to_low() {
        let mut init = lattice_1d(100, 0.01, 1.0, 1.0);
        for p in init.iter_mut().take(50) {
            p.u = 10.0;
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        derivatives::<DVec1>(&mut world);
        let p = world.resource::<Particles<DVec1>>();
        let at_interface = (0..p.len())
            .min_by(|&a, &b| (p.x[a].0 - 0.5).abs().total_cmp(&(p.x[b].0 - 0.5).abs()))
            .unwrap();
        assert!(p.acc[at_interface].0 > 0.0);
    }
}
