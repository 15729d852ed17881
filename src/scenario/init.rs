//! Initial conditions: particles from a scenario's regions.

use super::schema::{Lattice, Region, Scenario, Shape};
use crate::components::ParticleInit;
use crate::dim::Vector;

/// Positions of a regular lattice filling a box: `min + (k + 1/2) spacing < max` per axis.
fn regular_box<V: Vector>(min: &[f64], max: &[f64], spacing: f64) -> Vec<V> {
    let counts: Vec<usize> = (0..V::D)
        .map(|a| {
            let n = ((max[a] - min[a]) / spacing - 0.5).ceil();
            if n > 0.0 { n as usize } else { 0 }
        })
        .collect();
    let total: usize = counts.iter().product();
    (0..total)
        .map(|mut k| {
            V::from_fn(|a| {
                let i = k % counts[a];
                k /= counts[a];
                min[a] + (i as f64 + 0.5) * spacing
            })
        })
        .collect()
}

/// The particles of one region, numbered from `first_id`.
pub fn region_particles<V: Vector>(
    r: &Region,
    gamma: f64,
    eta: f64,
    first_id: u64,
) -> Vec<ParticleInit<V>> {
    let Shape::Box { min, max } = &r.shape;
    let positions = match r.lattice {
        Lattice::Regular => regular_box::<V>(min, max, r.spacing),
    };
    let m = r.state.density * r.spacing.powi(V::D as i32);
    let u = r.state.pressure / ((gamma - 1.0) * r.state.density);
    let v = V::from_fn(|a| r.state.velocity[a]);
    positions
        .into_iter()
        .enumerate()
        .map(|(k, x)| ParticleInit {
            id: first_id + k as u64,
            x,
            v,
            m,
            u,
            h: eta * r.spacing,
        })
        .collect()
}

/// Every particle of a (validated) scenario.
pub fn particles<V: Vector>(s: &Scenario) -> Vec<ParticleInit<V>> {
    let mut out = Vec::new();
    for r in &s.regions {
        let next = out.len() as u64;
        out.extend(region_particles::<V>(r, s.gamma, s.hydro.eta, next));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::scenario::schema::State;
    use glam::DVec2;

    fn region(min: Vec<f64>, max: Vec<f64>, spacing: f64) -> Region {
        let d = min.len();
        Region {
            shape: Shape::Box { min, max },
            spacing,
            lattice: Lattice::Regular,
            state: State {
                density: 2.0,
                velocity: vec![0.5; d],
                pressure: 0.8,
            },
        }
    }

    #[test]
    fn regular_lattice_fills_the_box_with_the_region_density() {
        let ps =
            region_particles::<DVec2>(&region(vec![0.0, 0.0], vec![1.0, 0.5], 0.1), 1.4, 1.2, 7);
        assert_eq!(ps.len(), 50);
        assert_eq!(ps[0].id, 7);
        assert!((ps[0].m - 2.0 * 0.01).abs() < 1e-15);
        assert!((ps[0].u - 0.8 / (0.4 * 2.0)).abs() < 1e-15);
        let total_mass: f64 = ps.iter().map(|p| p.m).sum();
        assert!((total_mass - 2.0 * 0.5).abs() < 1e-12);
        assert!(
            ps.iter()
                .all(|p| p.x.x > 0.0 && p.x.x < 1.0 && p.x.y > 0.0 && p.x.y < 0.5)
        );
    }

    #[test]
    fn spacing_is_kept_when_it_does_not_divide_the_box() {
        let ps = region_particles::<DVec1>(&region(vec![0.5], vec![1.5], 0.0012514), 1.4, 1.2, 0);
        assert_eq!(ps.len(), 799);
        assert!((ps[1].x.0 - ps[0].x.0 - 0.0012514).abs() < 1e-15);
    }
}
