//! Conserved quantities of the whole system, logged every step to `diagnostics.csv` with
//! columns `t,dt,e_kin,e_int,e_pot,e_tot,px[,py,pz],lz,step,rho_min,rho_max`.
//! Sums run in a fixed order (the world's table order, or snapshot rows by id), so the log is
//! deterministic.

use super::snapshot::Row;
use crate::components::{Density, InternalEnergy, Mass, Position, Velocity};
use crate::dim::Vector;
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
        Self::sum(
            rows.iter().map(|r| (r.m, r.x, r.v, r.u, r.rho)),
            t,
            dt,
            step,
        )
    }

    /// Totals over the particles of a world, in its (fixed) table order.
    pub fn of_world(world: &mut World, t: f64, dt: f64, step: u64) -> Self {
        let mut q = world.query::<(&Mass, &Position<V>, &Velocity<V>, &InternalEnergy, &Density)>();
        Self::sum(
            q.iter(world)
                .map(|(m, x, v, u, rho)| (m.0, x.0, v.0, u.0, rho.0)),
            t,
            dt,
            step,
        )
    }

    fn sum(
        particles: impl Iterator<Item = (f64, V, V, f64, f64)>,
        t: f64,
        dt: f64,
        step: u64,
    ) -> Self {
        let mut tot = Totals {
            t,
            dt,
            step,
            mass: 0.0,
            e_kin: 0.0,
            e_int: 0.0,
            e_pot: 0.0,
            momentum: V::ZERO,
            momentum_scale: 0.0,
            lz: 0.0,
            lz_scale: 0.0,
            rho_min: f64::INFINITY,
            rho_max: 0.0,
        };
        for (m, x, v, u, rho) in particles {
            tot.mass += m;
            tot.e_kin += 0.5 * m * v.norm2();
            tot.e_int += m * u;
            tot.momentum += v * m;
            tot.momentum_scale += m * v.norm2().sqrt();
            let l = m * V::cross_z(x, v);
            tot.lz += l;
            tot.lz_scale += l.abs();
            tot.rho_min = tot.rho_min.min(rho);
            tot.rho_max = tot.rho_max.max(rho);
        }
        tot
    }

    pub fn e_tot(&self) -> f64 {
        self.e_kin + self.e_int + self.e_pot
    }

    pub fn header() -> String {
        let mut h = String::from("t,dt,e_kin,e_int,e_pot,e_tot");
        for a in ["px", "py", "pz"].iter().take(V::D) {
            h.push(',');
            h.push_str(a);
        }
        h.push_str(",lz,step,rho_min,rho_max");
        h
    }

    pub fn csv_row(&self) -> String {
        let mut s = format!(
            "{:?},{:?},{:?},{:?},{:?},{:?}",
            self.t,
            self.dt,
            self.e_kin,
            self.e_int,
            self.e_pot,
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

/// Drift of the conserved quantities from the first record to the last.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Drift {
    /// `|E - E0| / |E0|`.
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
            energy: rel(first.e_tot(), last.e_tot(), first.e_tot().abs()),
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
            "t,dt,e_kin,e_int,e_pot,e_tot,px,py,lz,step,rho_min,rho_max"
        );
        assert_eq!(
            t.csv_row(),
            "0.5,0.01,4.5,7.0,0.0,11.5,0.0,3.0,5.0,3,1.0,4.0"
        );
    }
}
