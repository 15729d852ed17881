//! Boundary conditions on the state about to be differentiated: wrap positions into periodic
//! axes, reflect particles that crossed a wall (`x -> 2 x_w - x`, normal velocity reversed).
//! A reflected particle's opening acceleration is mirrored too (`a0_n -> -a0_n`), so the rest
//! of a leapfrog step (the drift of an individual step, the closing kick `(a1 - a0) dt/2`)
//! continues the mirrored trajectory. Runs only when some axis is not open. (The wall's
//! pressure comes from the mirror images in the pair loops; see [`crate::domain`].)
//!
//! Reads: `Domain`. Writes: `Position`, `Velocity`, `OpeningRates`.

use crate::components::{OpeningRates, Position, Velocity};
use crate::dim::Vector;
use crate::domain::Domain;
use crate::resources::Timings;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "boundaries";

pub fn boundaries<V: Vector>(
    mut query: Query<(&mut Position<V>, &mut Velocity<V>, &mut OpeningRates<V>)>,
    domain: Res<Domain<V>>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    for (mut x, mut v, mut open) in query.iter_mut() {
        let (mut xn, mut vn) = (x.0, v.0);
        let reflected = domain.enforce(&mut xn, &mut vn);
        if xn != x.0 {
            x.0 = xn;
            v.0 = vn;
        }
        for axis in (0..V::D).filter(|a| reflected & (1 << a) != 0) {
            let a = open.a.get(axis);
            open.a.set(axis, -a);
        }
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::AxisBoundary;
    use crate::testing::{lattice_2d, world_with};
    use glam::DVec2;

    #[test]
    fn wraps_and_reflects() {
        let init = lattice_2d(2, 0.5, 1.0, 1.0, |_| DVec2::new(-1.0, 1.0));
        let domain = Domain::new([
            AxisBoundary::Wall {
                min: Some(0.3),
                max: None,
            },
            AxisBoundary::Periodic { min: 0.0, max: 0.6 },
            AxisBoundary::Open,
        ]);
        let mut world = world_with(&init, domain);
        for mut o in world
            .query::<&mut OpeningRates<DVec2>>()
            .iter_mut(&mut world)
        {
            o.a = DVec2::new(-3.0, 2.0);
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(boundaries::<DVec2>);
        schedule.run(&mut world);
        let mut got: Vec<(DVec2, DVec2)> = world
            .query::<(&Position<DVec2>, &Velocity<DVec2>, &OpeningRates<DVec2>)>()
            .iter(&world)
            .map(|(x, v, o)| {
                // Reflected off the wall at x = 0.3 exactly where the velocity was.
                let mirrored = if v.0.x > 0.0 { 3.0 } else { -3.0 };
                assert_eq!(o.a, DVec2::new(mirrored, 2.0));
                (x.0, v.0)
            })
            .collect();
        got.sort_by(|a, b| a.0.x.total_cmp(&b.0.x).then(a.0.y.total_cmp(&b.0.y)));
        let expect = [
            (DVec2::new(0.35, 0.15), DVec2::new(1.0, 1.0)),
            (DVec2::new(0.35, 0.25), DVec2::new(1.0, 1.0)),
            (DVec2::new(0.75, 0.15), DVec2::new(-1.0, 1.0)),
            (DVec2::new(0.75, 0.25), DVec2::new(-1.0, 1.0)),
        ];
        for (g, e) in got.iter().zip(expect.iter()) {
            assert!((g.0 - e.0).length() < 1e-12 && g.1 == e.1, "{g:?} vs {e:?}");
        }
    }
}
