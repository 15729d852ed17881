//! Balsara switch: `f_i = |div v|_i / (|div v|_i + |curl v|_i + 0.0001 c_i / h_i)`, from the
//! velocity derivatives the density pass computed (the curl vanishes identically in 1D).
//! Runs only when the scenario asks for the switch; otherwise `f_i = 1`. With individual time
//! steps only the rows the evaluation reads ([`NeighbourList::reached`]) take their factor;
//! another row's is taken afresh when it is next read.
//!
//! Reads: `VelocityDivergence, VelocityCurl, SoundSpeed, SmoothingLength`, `NeighbourList`.
//! Writes: `SwitchFactor`.

use crate::components::*;
use crate::pairs::par_set_rows;
use crate::resources::{NeighbourList, Timings};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "viscosity_switch";

/// The Balsara factor of one particle.
#[inline(always)]
pub fn balsara(div_v: f64, curl_v: f64, c: f64, h: f64) -> f64 {
    let denom = div_v.abs() + curl_v + 1e-4 * c / h;
    if denom > 0.0 {
        div_v.abs() / denom
    } else {
        1.0
    }
}

type Row<'a> = (
    &'a VelocityDivergence,
    &'a VelocityCurl,
    &'a SoundSpeed,
    &'a SmoothingLength,
    &'a mut SwitchFactor,
);

pub fn viscosity_switch(
    mut gas: Query<Row, Gas>,
    list: Res<NeighbourList>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    if let Some((div, curl, c, h, f)) = one_table(gas.contiguous_iter_mut()) {
        let (div, curl, c, h) = (values(div), values(curl), values(c), values(h));
        par_set_rows(value_slice(f), list.reached_rows(), |i| {
            balsara(div[i], curl[i], c[i], h[i])
        });
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::{AxisBoundary, Domain};
    use crate::kernel::CubicSpline;
    use crate::systems::{
        density::density, eos::eos, neighbours::neighbours, tree_rebuild::tree_rebuild,
    };
    use crate::testing::{Table, lattice_2d, world_with};
    use glam::DVec2;

    /// `(f, div v, |curl v|)` of the particle nearest the centre of a 30 x 30 lattice.
    fn switch_in_centre(vel: impl Fn(DVec2) -> DVec2) -> (f64, f64, f64) {
        let n = 30;
        let init = lattice_2d(n, 1.0 / n as f64, 1.0, 1.0, vel);
        let mut world = world_with(&init, Domain::new([AxisBoundary::Open; 3]));
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec2>,
                neighbours::<DVec2, CubicSpline>,
                density::<DVec2, CubicSpline>,
                eos,
                viscosity_switch,
            )
                .chain(),
        );
        schedule.run(&mut world);
        let p = Table::<DVec2>::of(&mut world);
        let centre = (0..p.len())
            .min_by(|&a, &b| {
                let da = (p.x[a] - DVec2::splat(0.5)).length();
                let db = (p.x[b] - DVec2::splat(0.5)).length();
                da.total_cmp(&db)
            })
            .unwrap();
        (p.f[centre], p.div_v[centre], p.curl_v[centre])
    }

    #[test]
    fn pure_rotation_switches_viscosity_off() {
        let (f, div, curl) = switch_in_centre(|x| {
            let r = x - DVec2::splat(0.5);
            DVec2::new(-r.y, r.x)
        });
        assert!(f < 1e-3, "f = {f}");
        assert!(div.abs() < 1e-8);
        // The SPH estimate on a lattice with h = 1.2 dx is within 1% of the exact 2.
        assert!((curl - 2.0).abs() < 2e-2, "curl = {curl}");
    }

    #[test]
    fn pure_compression_keeps_viscosity_on() {
        let (f, div, curl) = switch_in_centre(|x| -(x - DVec2::splat(0.5)));
        assert!(f > 0.999, "f = {f}");
        assert!((div + 2.0).abs() < 2e-2, "div = {div}");
        assert!(curl < 1e-8);
    }

    #[test]
    fn factor_limits() {
        assert_eq!(balsara(0.0, 0.0, 0.0, 1.0), 1.0);
        assert_eq!(balsara(-2.0, 0.0, 0.0, 1.0), 1.0);
        assert!((balsara(1.0, 1.0, 0.0, 1.0) - 0.5).abs() < 1e-15);
    }
}
