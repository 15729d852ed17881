//! Conserved quantities of the whole system, logged to `diagnostics.csv` after every step
//! (with individual time steps, after every cycle, where every particle is synchronised, and
//! at the output times) with
//! columns `t,dt,e_kin,e_int,e_pot,e_acc,e_rad,e_tot,px[,py,pz],lz,step,rho_min,rho_max`,
//! where `e_acc` is the energy accreted gas carried into point masses and `e_rad` the energy
//! radiated by source terms (cooling), so `e_tot` stays conserved. The sums are exact
//! ([`crate::sum`]), each rounded once, so the log has the same bits at any count of threads
//! or ranks.

use crate::components::{Density, InternalEnergy, Mass, PointMass, Position, Velocity};
use crate::dim::Vector;
use crate::halo::Halo;
use crate::io::snapshot::Row;
use crate::pairs::par_fold;
use crate::ranks::Ranks;
use crate::resources::{EnergyLedger, PotentialEnergy};
use crate::sum::ExactSum;
use crate::table::{Gas, one_table};
use bevy_ecs::prelude::World;
use std::fmt::Write;

#[derive(Clone, Debug, PartialEq)]
pub struct Totals<V: Vector> {
    pub t: f64,
    pub dt: f64,
    pub step: u64,
    pub mass: f64,
    pub e_kin: f64,
    pub e_int: f64,
    pub e_pot: f64,
    /// Energy removed with accreted gas: its internal energy, its kinetic energy relative to
    /// the body and its potential energy in the body's field.
    pub e_acc: f64,
    /// Energy radiated away by source terms.
    pub e_rad: f64,
    pub momentum: V,
    /// Sum of `m |v|`, the scale against which momentum drift is measured.
    pub momentum_scale: f64,
    pub lz: f64,
    pub lz_scale: f64,
    pub rho_min: f64,
    pub rho_max: f64,
}

impl<V: Vector> Totals<V> {
    /// Totals over snapshot rows.
    pub fn of(rows: &[Row<V>], t: f64, dt: f64, step: u64) -> Self {
        Sums::over(rows.len(), |s, i| {
            let r = &rows[i];
            s.add_gas(r.m, r.x, r.v, r.u, r.rho);
        })
        .totals(t, dt, step)
    }

    /// Totals over the gas (every rank's own particles) and the point masses of a world, with
    /// the potential energy of the last evaluation.
    pub fn of_world(world: &mut World, t: f64, dt: f64, step: u64) -> Self {
        let mut q = world
            .query_filtered::<(&Mass, &Position<V>, &Velocity<V>, &InternalEnergy, &Density), Gas>(
            );
        let (m, x, v, u, rho) = one_table(q.contiguous_iter(world)).unwrap_or_default();
        let halo = world.get_resource::<Halo>();
        let mut sums = Sums::over(m.len(), |s, i| {
            if halo.is_none_or(|h| h.owns(i)) {
                s.add_gas(m[i].0, x[i].0, v[i].0, u[i].0, rho[i].0);
            }
        });
        let ranks = world.resource::<Ranks>();
        ranks.exact_sums(&mut sums.sums);
        sums.rho = ranks.min_max(sums.rho);
        let mut bodies = world.query::<(&PointMass, &Mass, &Position<V>, &Velocity<V>)>();
        for (b, m, x, v) in bodies.iter(world) {
            sums.add_motion(m.0, x.0, v.0);
            sums.sums[LZ] += b.spin.z;
            sums.sums[LZ_SCALE] += b.spin.z.abs();
        }
        let mut tot = sums.totals(t, dt, step);
        if let Some(e) = world.get_resource::<PotentialEnergy>() {
            tot.e_pot = e.total();
        }
        if let Some(ledger) = world.get_resource::<EnergyLedger>() {
            tot.e_acc = ledger.accreted;
            tot.e_rad = ledger.radiated;
        }
        tot
    }

    pub fn e_tot(&self) -> f64 {
        self.e_kin + self.e_int + self.e_pot + self.e_acc + self.e_rad
    }

    pub fn header() -> String {
        let mut h = String::from("t,dt,e_kin,e_int,e_pot,e_acc,e_rad,e_tot");
        for a in ["px", "py", "pz"].iter().take(V::D) {
            h.push(',');
            h.push_str(a);
        }
        h.push_str(",lz,step,rho_min,rho_max");
        h
    }

    pub fn csv_row(&self) -> String {
        let mut s = format!(
            "{:?},{:?},{:?},{:?},{:?},{:?},{:?},{:?}",
            self.t,
            self.dt,
            self.e_kin,
            self.e_int,
            self.e_pot,
            self.e_acc,
            self.e_rad,
            self.e_tot()
        );
        for a in 0..V::D {
            write!(s, ",{:?}", self.momentum.get(a)).unwrap();
        }
        write!(
            s,
            ",{:?},{},{:?},{:?}",
            self.lz, self.step, self.rho_min, self.rho_max
        )
        .unwrap();
        s
    }
}

const MASS: usize = 0;
const E_KIN: usize = 1;
const E_INT: usize = 2;
const P_SCALE: usize = 3;
const LZ: usize = 4;
const LZ_SCALE: usize = 5;
/// The momentum's components follow.
const P: usize = 6;

/// The sums of [`Totals`], kept exact ([`ExactSum`]), so that the totals have the same bits
/// however the particles are split between threads and ranks; and the density's range.
#[derive(Clone, Copy)]
struct Sums {
    sums: [ExactSum; P + 3],
    rho: (f64, f64),
}

impl Default for Sums {
    fn default() -> Self {
        Sums {
            sums: [ExactSum::default(); P + 3],
            rho: (f64::INFINITY, 0.0),
        }
    }
}

impl Sums {
    /// `add(sums, i)` for every slot `i` of `n`, in parallel.
    fn over(n: usize, add: impl Fn(&mut Sums, usize) + Sync + Send) -> Sums {
        par_fold(n, Sums::default, add, Sums::join)
    }

    /// Mass, kinetic energy, momentum and angular momentum of one particle or body.
    fn add_motion<V: Vector>(&mut self, m: f64, x: V, v: V) {
        let s = &mut self.sums;
        s[MASS] += m;
        s[E_KIN] += 0.5 * m * v.norm2();
        for a in 0..V::D {
            s[P + a] += v.get(a) * m;
        }
        s[P_SCALE] += m * v.norm2().sqrt();
        let l = m * V::cross_z(x, v);
        s[LZ] += l;
        s[LZ_SCALE] += l.abs();
    }

    fn add_gas<V: Vector>(&mut self, m: f64, x: V, v: V, u: f64, rho: f64) {
        self.add_motion(m, x, v);
        self.sums[E_INT] += m * u;
        self.rho = (self.rho.0.min(rho), self.rho.1.max(rho));
    }

    fn join(&mut self, other: Sums) {
        for (a, b) in self.sums.iter_mut().zip(&other.sums) {
            a.join(b);
        }
        self.rho = (self.rho.0.min(other.rho.0), self.rho.1.max(other.rho.1));
    }

    fn totals<V: Vector>(&self, t: f64, dt: f64, step: u64) -> Totals<V> {
        let s = self.sums.map(|s| s.value());
        Totals {
            t,
            dt,
            step,
            mass: s[MASS],
            e_kin: s[E_KIN],
            e_int: s[E_INT],
            e_pot: 0.0,
            e_acc: 0.0,
            e_rad: 0.0,
            momentum: V::from_fn(|a| s[P + a]),
            momentum_scale: s[P_SCALE],
            lz: s[LZ],
            lz_scale: s[LZ_SCALE],
            rho_min: self.rho.0,
            rho_max: self.rho.1,
        }
    }
}

/// Drift of the conserved quantities from the first record to the last.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Drift {
    /// `|E - E0| / (E_kin + E_int + |E_pot|)_0`: relative to `|E0|` without gravity, and to the
    /// size of the terms when a bound system's total is near zero.
    pub energy: f64,
    /// `|P - P0| / sum m |v|` (largest over time of the momentum scale).
    pub momentum: f64,
    /// `|Lz - Lz0| / sum m |x x v|` (0 when there is no angular momentum to speak of).
    pub angular_momentum: f64,
    pub mass: f64,
}

impl Drift {
    pub fn between<V: Vector>(first: &Totals<V>, last: &Totals<V>, scale: f64) -> Drift {
        let rel = |a: f64, b: f64, s: f64| if s > 0.0 { (b - a).abs() / s } else { 0.0 };
        Drift {
            energy: rel(
                first.e_tot(),
                last.e_tot(),
                first.e_kin + first.e_int + first.e_pot.abs(),
            ),
            momentum: rel(0.0, (last.momentum - first.momentum).norm2().sqrt(), scale),
            angular_momentum: rel(first.lz, last.lz, first.lz_scale.max(last.lz_scale)),
            mass: rel(first.mass, last.mass, first.mass),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn totals_of_two_particles() {
        let rows = vec![
            Row {
                id: 0,
                x: DVec2::new(1.0, 0.0),
                v: DVec2::new(0.0, 2.0),
                m: 2.0,
                h: 0.1,
                rho: 1.0,
                p: 1.0,
                u: 3.0,
            },
            Row {
                id: 1,
                x: DVec2::new(-1.0, 0.0),
                v: DVec2::new(0.0, -1.0),
                m: 1.0,
                h: 0.1,
                rho: 4.0,
                p: 1.0,
                u: 1.0,
            },
        ];
        let t = Totals::of(&rows, 0.5, 0.01, 3);
        assert_eq!(t.e_kin, 0.5 * 2.0 * 4.0 + 0.5 * 1.0);
        assert_eq!(t.e_int, 7.0);
        assert_eq!(t.momentum, DVec2::new(0.0, 3.0));
        assert_eq!(t.lz, 2.0 * 2.0 + 1.0);
        assert_eq!((t.rho_min, t.rho_max), (1.0, 4.0));
        assert_eq!(
            Totals::<DVec2>::header(),
            "t,dt,e_kin,e_int,e_pot,e_acc,e_rad,e_tot,px,py,lz,step,rho_min,rho_max"
        );
        assert_eq!(
            t.csv_row(),
            "0.5,0.01,4.5,7.0,0.0,0.0,0.0,11.5,0.0,3.0,5.0,3,1.0,4.0"
        );
    }
}
