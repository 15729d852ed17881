//! Initial conditions: particles from a scenario's regions.

use super::locate::Path;
use super::profile::{Definitions, Profile, ProfileError};
use super::schema::{Boundary, Lattice, Region, Scenario, Shape};
use super::validate::state_field;
use crate::components::ParticleInit;
use crate::dim::Vector;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// Lattice sites per axis of a box: the `k` with `min + (k + 1/2) spacing < max`.
fn counts(min: &[f64], max: &[f64], spacing: f64, d: usize) -> Vec<usize> {
    (0..d)
        .map(|a| {
            let n = ((max[a] - min[a]) / spacing - 0.5).ceil();
            if n > 0.0 { n as usize } else { 0 }
        })
        .collect()
}

/// Sites of a box lattice, made one at a time; `offset(index, axis)` is the site's position
/// along `axis` in spacings, given the integer indices of the site.
fn box_lattice<'a, V: Vector>(
    min: &'a [f64],
    max: &[f64],
    spacing: f64,
    offset: impl Fn(&[usize; 3], usize) -> f64 + 'a,
) -> impl Iterator<Item = V> + 'a {
    let n = counts(min, max, spacing, V::D);
    let total: usize = n.iter().product();
    (0..total).map(move |mut k| {
        let mut idx = [0usize; 3];
        for (a, i) in idx.iter_mut().enumerate().take(V::D) {
            *i = k % n[a];
            k /= n[a];
        }
        V::from_fn(|a| min[a] + offset(&idx, a) * spacing)
    })
}

fn regular(idx: &[usize; 3], axis: usize) -> f64 {
    idx[axis] as f64 + 0.5
}

/// Rows along x alternate between `1/4` and `3/4` of a spacing; in 3D alternate layers are
/// also shifted in y. The last axis is a plain row index.
fn staggered<const D: usize>(idx: &[usize; 3], axis: usize) -> f64 {
    let shifted = match (D, axis) {
        (1, _) => return regular(idx, axis),
        (2, 0) => idx[1] % 2 == 1,
        (3, 0) => (idx[1] + idx[2]) % 2 == 1,
        (3, 1) => idx[2] % 2 == 1,
        _ => return regular(idx, axis),
    };
    idx[axis] as f64 + if shifted { 0.75 } else { 0.25 }
}

type Sites<'a, V> = Box<dyn Iterator<Item = V> + 'a>;

fn staggered_box<'a, V: Vector>(min: &'a [f64], max: &[f64], spacing: f64) -> Sites<'a, V> {
    match V::D {
        1 => Box::new(box_lattice::<V>(min, max, spacing, staggered::<1>)),
        2 => Box::new(box_lattice::<V>(min, max, spacing, staggered::<2>)),
        _ => Box::new(box_lattice::<V>(min, max, spacing, staggered::<3>)),
    }
}

/// Positions of a region, made one at a time (so a rank keeps its share without holding the
/// rest), and the volume each stands for: the lattice filling the shape's bounding box, cut
/// to the shape.
fn place<'a, V: Vector>(
    r: &'a Region,
    bounds: &'a (Vec<f64>, Vec<f64>),
    spacing: f64,
) -> (Sites<'a, V>, f64) {
    let (min, max) = bounds;
    let (x, volume) = fill::<V>(r.lattice, spacing, min, max);
    let inside = x.filter(|&p| r.shape.contains(&three(p)[..V::D]));
    (Box::new(inside), volume)
}

/// Positions filling the box `[min, max)`, made one at a time, and the volume per particle.
fn fill<'a, V: Vector>(
    lattice: Lattice,
    dx: f64,
    min: &'a [f64],
    max: &'a [f64],
) -> (Sites<'a, V>, f64) {
    let cell = dx.powi(V::D as i32);
    match lattice {
        Lattice::Regular => (Box::new(box_lattice::<V>(min, max, dx, regular)), cell),
        Lattice::Staggered => (staggered_box::<V>(min, max, dx), cell),
        Lattice::StaggeredRandom { fraction, seed } => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let x = staggered_box::<V>(min, max, dx).map(move |mut p| {
                for a in 0..V::D {
                    p.set(a, p.get(a) + fraction * dx * rng.random::<f64>());
                }
                p
            });
            (Box::new(x), cell)
        }
        Lattice::Random { seed } => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let volume: f64 = (0..V::D).map(|a| max[a] - min[a]).product();
            let n = (volume / cell).round().max(1.0) as usize;
            let x = (0..n)
                .map(move |_| V::from_fn(|a| min[a] + (max[a] - min[a]) * rng.random::<f64>()));
            (Box::new(x), volume / n as f64)
        }
    }
}

fn three<V: Vector>(x: V) -> [f64; 3] {
    [0, 1, 2].map(|a| if a < V::D { x.get(a) } else { 0.0 })
}

/// The particles of one lattice region, numbered from `first_id`: each takes the profile's
/// state at its site, and the mass `rho(x) x` its volume (so the mass follows the density).
pub fn region_particles<V: Vector>(
    r: &Region,
    defs: &Definitions,
    gamma: f64,
    eta: f64,
    first_id: u64,
) -> Result<Vec<ParticleInit<V>>, ProfileError> {
    Ok(region_particles_kept(r, defs, gamma, eta, first_id, &(0..u64::MAX))?.0)
}

/// [`region_particles`] whose ids are in `keep`, and how many the region makes. The profile is
/// evaluated at every site, kept or not, so that every rank finds the same problem.
fn region_particles_kept<V: Vector>(
    r: &Region,
    defs: &Definitions,
    gamma: f64,
    eta: f64,
    first_id: u64,
    keep: &Range<u64>,
) -> Result<(Vec<ParticleInit<V>>, u64), ProfileError> {
    let (Some(spacing), Some(state)) = (r.spacing, &r.state) else {
        return Err(ProfileError {
            field: "state".into(),
            message: "a lattice region needs spacing and state".into(),
        });
    };
    let profile = Profile::new(state, defs, V::D, gamma)?;
    let bounds = r.shape.bounds().expect("a lattice region has bounds");
    let (positions, volume) = place::<V>(r, &bounds, spacing);
    let mut out = Vec::new();
    let mut made = 0;
    for x in positions {
        let q = profile.at(three(x))?;
        let id = first_id + made;
        made += 1;
        if keep.contains(&id) {
            out.push(ParticleInit {
                id,
                x,
                v: V::from_fn(|a| q.velocity[a]),
                m: q.density * volume,
                u: q.u,
                h: eta * spacing,
            });
        }
    }
    Ok((out, made))
}

/// The particles of a file region, numbered from `first_id`: as the file gives them, each
/// inside the scenario's periodic boxes and on the gas side of its walls. Without smoothing
/// lengths in the file, `h` starts at `eta` times the mean spacing of the particles' bounding
/// box.
pub fn file_particles<V: Vector>(
    path: &std::path::Path,
    s: &Scenario,
    first_id: u64,
) -> Result<Vec<ParticleInit<V>>, String> {
    let gas = crate::io::ics::read::<V>(path)?;
    let n = gas.rows.len();
    let axes = [s.boundaries.x, s.boundaries.y, s.boundaries.z];
    for (k, r) in gas.rows.iter().enumerate() {
        for (a, b) in axes.iter().enumerate().take(V::D) {
            let (lo, hi, what) = match *b {
                Boundary::Periodic { min, max } => (Some(min), Some(max), "periodic box"),
                Boundary::Wall { min, max } => (min, max, "walls"),
                Boundary::Open => continue,
            };
            let c = r.x.get(a);
            if lo.is_some_and(|lo| c < lo) || hi.is_some_and(|hi| c >= hi) {
                return Err(format!(
                    "particle {k} lies at {c} on axis {a}, outside the {what} [{}, {}) of the \
                     boundaries",
                    lo.map_or("-inf".into(), |v| v.to_string()),
                    hi.map_or("inf".into(), |v| v.to_string()),
                ));
            }
        }
    }
    let guess = (!gas.has_h).then(|| {
        let span = |a: usize| {
            let (lo, hi) = gas
                .rows
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), r| {
                    (l.min(r.x.get(a)), h.max(r.x.get(a)))
                });
            (hi - lo).max(f64::MIN_POSITIVE)
        };
        let volume: f64 = (0..V::D).map(span).product();
        s.hydro.kernel_eta() * (volume / n as f64).powf(1.0 / V::D as f64)
    });
    Ok(gas
        .rows
        .iter()
        .enumerate()
        .map(|(k, r)| ParticleInit {
            id: first_id + k as u64,
            x: r.x,
            v: r.v,
            m: r.m,
            u: r.u,
            h: guess.unwrap_or(r.h),
        })
        .collect())
}

/// Why a region cannot make its particles: where in the scenario, and what.
#[derive(Clone, Debug, PartialEq)]
pub struct InitError {
    pub path: Path,
    pub message: String,
}

impl std::fmt::Display for InitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path, self.message)
    }
}

/// Every particle of a (validated) scenario, or the region and the problem that stops one
/// being made.
pub fn particles<V: Vector>(s: &Scenario) -> Result<Vec<ParticleInit<V>>, InitError> {
    Ok(particles_kept(s, &(0..u64::MAX))?.0)
}

/// A problem with the file of region `k`, at its `path`.
fn file_error(k: usize, path: &str) -> impl Fn(String) -> InitError + '_ {
    move |e| InitError {
        path: Path::default()
            .field("regions")
            .index(k)
            .field("shape")
            .field("path"),
        message: format!("{path}: {e}"),
    }
}

/// How many particles a (validated) scenario makes, without making them: a lattice region's
/// sites counted one at a time, a file region's from its header (an HDF5 file's dataset
/// shape, a CSV file's lines).
pub fn count<V: Vector>(s: &Scenario) -> Result<u64, InitError> {
    let mut total = 0;
    for (k, r) in s.regions.iter().enumerate() {
        total += match (&r.shape, r.spacing) {
            (Shape::FromFile { path }, _) => {
                crate::io::ics::inspect(std::path::Path::new(path))
                    .map_err(file_error(k, path))?
                    .count as u64
            }
            (_, Some(spacing)) => {
                let bounds = r.shape.bounds().expect("a lattice region has bounds");
                place::<V>(r, &bounds, spacing).0.count() as u64
            }
            (_, None) => 0,
        };
    }
    Ok(total)
}

/// The particles of a (validated) scenario whose ids are in `keep` (a rank's share: ids
/// number the particles in the order [`particles`] makes them), and how many it makes in all.
/// A lattice region's sites are made one at a time, so only the kept ones are held; a file
/// region is read whole.
pub fn particles_kept<V: Vector>(
    s: &Scenario,
    keep: &Range<u64>,
) -> Result<(Vec<ParticleInit<V>>, u64), InitError> {
    let root = Path::default();
    let defs = Definitions::new(&s.definitions).map_err(|e| InitError {
        path: root.field("definitions"),
        message: e.message,
    })?;
    let mut out = Vec::new();
    let mut next = 0;
    for (k, r) in s.regions.iter().enumerate() {
        let at = root.field("regions").index(k);
        let (made, count) = match &r.shape {
            Shape::FromFile { path } => {
                let all = file_particles::<V>(std::path::Path::new(path), s, next)
                    .map_err(file_error(k, path))?;
                let count = all.len() as u64;
                let kept = all.into_iter().filter(|p| keep.contains(&p.id)).collect();
                (kept, count)
            }
            _ => region_particles_kept::<V>(r, &defs, s.gamma, s.hydro.kernel_eta(), next, keep)
                .map_err(|e| InitError {
                    path: state_field(&at.field("state"), &e.field),
                    message: e.message,
                })?,
        };
        out.extend(made);
        next += count;
    }
    Ok((out, next))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::scenario::schema::{Perturbation, Quantity, Rotation, Shape, State};
    use glam::DVec2;

    fn region(min: Vec<f64>, max: Vec<f64>, spacing: f64) -> Region {
        let d = min.len();
        Region {
            shape: Shape::Box { min, max },
            spacing: Some(spacing),
            lattice: Lattice::Regular,
            state: Some(State {
                density: 2.0.into(),
                velocity: vec![0.5.into(); d],
                pressure: Some(0.8.into()),
                internal_energy: None,
                rotation: None,
                centre: Vec::new(),
            }),
            superpose: false,
        }
    }

    fn make<V: Vector>(r: &Region, gamma: f64, eta: f64, first: u64) -> Vec<ParticleInit<V>> {
        region_particles::<V>(r, &Definitions::default(), gamma, eta, first).unwrap()
    }

    #[test]
    fn regular_lattice_fills_the_box_with_the_region_density() {
        let ps = make::<DVec2>(&region(vec![0.0, 0.0], vec![1.0, 0.5], 0.1), 1.4, 1.2, 7);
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

    fn with(lattice: Lattice) -> Region {
        Region {
            lattice,
            ..region(vec![0.0, 0.0], vec![1.0, 1.0], 0.05)
        }
    }

    #[test]
    fn staggered_rows_alternate_by_half_a_spacing() {
        let ps = make::<DVec2>(&with(Lattice::Staggered), 1.4, 1.2, 0);
        assert_eq!(ps.len(), 400);
        let row = |y: f64| -> Vec<f64> {
            let mut xs: Vec<f64> = ps
                .iter()
                .filter(|p| (p.x.y - y).abs() < 1e-9)
                .map(|p| p.x.x)
                .collect();
            xs.sort_by(f64::total_cmp);
            xs
        };
        let (r0, r1) = (row(0.025), row(0.075));
        assert_eq!((r0.len(), r1.len()), (20, 20));
        assert!((r0[0] - 0.0125).abs() < 1e-12 && (r1[0] - 0.0375).abs() < 1e-12);
        assert!((r1[3] - r0[3] - 0.025).abs() < 1e-12);
        assert!((ps[0].m - 2.0 * 0.0025).abs() < 1e-15);
    }

    #[test]
    fn staggered_3d_shifts_alternate_rows_and_layers() {
        let mut r = with(Lattice::Staggered);
        r.shape = Shape::Box {
            min: vec![0.0; 3],
            max: vec![0.2; 3],
        };
        r.state.as_mut().unwrap().velocity = vec![0.0.into(); 3];
        let ps = make::<glam::DVec3>(&r, 1.4, 1.2, 0);
        assert_eq!(ps.len(), 64);
        let first_x = |y: f64, z: f64| {
            ps.iter()
                .filter(|p| (p.x.y - y).abs() < 0.01 && (p.x.z - z).abs() < 1e-9)
                .map(|p| p.x.x)
                .fold(f64::INFINITY, f64::min)
        };
        let dx = 0.05;
        // Layer 0: rows at y = dx/4 and 5dx/4 start at x = dx/4 and 3dx/4.
        assert!((first_x(0.25 * dx, 0.5 * dx) - 0.25 * dx).abs() < 1e-12);
        assert!((first_x(1.25 * dx, 0.5 * dx) - 0.75 * dx).abs() < 1e-12);
        // Layer 1 is shifted by half a spacing in x and in y.
        assert!((first_x(0.75 * dx, 1.5 * dx) - 0.75 * dx).abs() < 1e-12);
        assert!((first_x(1.75 * dx, 1.5 * dx) - 0.25 * dx).abs() < 1e-12);
    }

    #[test]
    fn staggered_random_shifts_are_bounded_and_seeded() {
        let lattice = Lattice::StaggeredRandom {
            fraction: 0.25,
            seed: 3,
        };
        let a = make::<DVec2>(&with(lattice), 1.4, 1.2, 0);
        let b = make::<DVec2>(&with(lattice), 1.4, 1.2, 0);
        let base = make::<DVec2>(&with(Lattice::Staggered), 1.4, 1.2, 0);
        let other = Lattice::StaggeredRandom {
            fraction: 0.25,
            seed: 4,
        };
        let c = make::<DVec2>(&with(other), 1.4, 1.2, 0);
        assert!(a.iter().zip(&b).all(|(p, q)| p.x == q.x));
        assert!(a.iter().zip(&c).any(|(p, q)| p.x != q.x));
        let mut largest: f64 = 0.0;
        for (p, q) in a.iter().zip(&base) {
            for axis in 0..2 {
                let d = p.x[axis] - q.x[axis];
                assert!((0.0..0.25 * 0.05).contains(&d));
                largest = largest.max(d);
            }
        }
        assert!(largest > 0.2 * 0.05);
    }

    #[test]
    fn random_lattice_keeps_the_mean_density() {
        let ps = make::<DVec2>(&with(Lattice::Random { seed: 1 }), 1.4, 1.2, 0);
        assert_eq!(ps.len(), 400);
        let mass: f64 = ps.iter().map(|p| p.m).sum();
        assert!((mass - 2.0).abs() < 1e-12);
        assert!(
            ps.iter()
                .all(|p| (0.0..1.0).contains(&p.x.x) && (0.0..1.0).contains(&p.x.y))
        );
    }

    #[test]
    fn spacing_is_kept_when_it_does_not_divide_the_box() {
        let ps = make::<DVec1>(&region(vec![0.5], vec![1.5], 0.0012514), 1.4, 1.2, 0);
        assert_eq!(ps.len(), 799);
        assert!((ps[1].x.0 - ps[0].x.0 - 0.0012514).abs() < 1e-15);
    }

    #[test]
    fn a_ball_keeps_the_lattice_sites_inside_it_with_the_lattice_mass() {
        let mut r = region(vec![0.0; 2], vec![0.0; 2], 0.01);
        r.shape = Shape::Ball {
            centre: vec![0.5, -0.5],
            radius: 0.3,
        };
        let ps = make::<DVec2>(&r, 1.4, 1.2, 0);
        let centre = DVec2::new(0.5, -0.5);
        assert!(ps.iter().all(|p| (p.x - centre).length() < 0.3));
        // One site per spacing^2 of the disk's area, to the lattice's edge discreteness.
        let expect = std::f64::consts::PI * 0.09 / 1e-4;
        assert!(
            (ps.len() as f64 - expect).abs() < 0.01 * expect,
            "{}",
            ps.len()
        );
        assert!((ps[0].m - 2.0 * 1e-4).abs() < 1e-16);
        // The regular lattice is centred on the ball: its centre of mass is the centre.
        let com = ps.iter().fold(DVec2::ZERO, |a, p| a + p.x) / ps.len() as f64;
        assert!((com - centre).length() < 1e-12);
    }

    #[test]
    fn rotation_adds_the_perturbed_solid_body_velocity() {
        let mut r = region(vec![-1.0; 2], vec![1.0; 2], 0.1);
        let st = r.state.as_mut().unwrap();
        st.velocity = vec![0.0.into(), 0.0.into()];
        st.rotation = Some(Rotation {
            omega: 2.0,
            centre: Vec::new(),
            perturbation: Some(Perturbation {
                amplitude: 0.1,
                m: 2,
            }),
        });
        for p in make::<DVec2>(&r, 1.4, 1.2, 0) {
            let phi = p.x.y.atan2(p.x.x);
            let omega = 2.0 * (1.0 + 0.1 * (2.0 * phi).sin());
            let expect = DVec2::new(-p.x.y, p.x.x) * omega;
            assert!((p.v - expect).length() < 1e-14);
        }
    }

    #[test]
    fn a_density_profile_sets_each_mass_and_the_energy_follows_the_pressure() {
        let mut r = region(vec![0.0; 2], vec![1.0; 2], 0.1);
        let st = r.state.as_mut().unwrap();
        st.density = Quantity::Expression("if(x < 0.5, 2, 1)".into());
        st.velocity = vec![
            Quantity::Expression("-(y - 0.5) * w".into()),
            Quantity::Expression("(x - 0.5) * w".into()),
        ];
        st.pressure = Some(Quantity::Expression("1 + r^2".into()));
        st.centre = vec![0.5, 0.5];
        let defs = Definitions::new(&[("w".to_string(), "3".to_string())].into()).unwrap();
        let ps = region_particles::<DVec2>(&r, &defs, 5.0 / 3.0, 1.2, 0).unwrap();
        assert_eq!(ps.len(), 100);
        for p in &ps {
            let rho = if p.x.x < 0.5 { 2.0 } else { 1.0 };
            assert!((p.m - rho * 0.01).abs() < 1e-15);
            let r2 = (p.x - DVec2::splat(0.5)).length_squared();
            assert!((p.u - (1.0 + r2) / (2.0 / 3.0 * rho)).abs() < 1e-13);
            let v = DVec2::new(-(p.x.y - 0.5), p.x.x - 0.5) * 3.0;
            assert!((p.v - v).length() < 1e-14);
        }
        // A negative density is refused at the first site that has one.
        r.state.as_mut().unwrap().density = Quantity::Expression("x - 0.5".into());
        let e = region_particles::<DVec2>(&r, &defs, 1.4, 1.2, 0).unwrap_err();
        assert_eq!(e.field, "density");
        assert_eq!(e.message, "density must be > 0, got -0.45 at (0.05, 0.05)");
    }

    #[test]
    fn an_annulus_and_a_shell_keep_the_sites_between_their_radii() {
        let mut r = region(vec![0.0; 2], vec![0.0; 2], 0.01);
        r.shape = Shape::Annulus {
            centre: vec![0.0, 0.0],
            inner: 0.5,
            outer: 1.0,
        };
        let ps = make::<DVec2>(&r, 1.4, 1.2, 0);
        assert!(ps.iter().all(|p| (0.5..1.0).contains(&p.x.length())));
        let expect = std::f64::consts::PI * 0.75 / 1e-4;
        assert!((ps.len() as f64 - expect).abs() < 0.01 * expect);
        let mut shell = region(vec![0.0; 3], vec![0.0; 3], 0.05);
        shell.shape = Shape::Shell {
            centre: vec![0.0; 3],
            inner: 0.5,
            outer: 1.0,
        };
        let ps = make::<glam::DVec3>(&shell, 1.4, 1.2, 0);
        assert!(ps.iter().all(|p| (0.5..1.0).contains(&p.x.length())));
        let expect = 4.0 / 3.0 * std::f64::consts::PI * 0.875 / 0.05f64.powi(3);
        assert!((ps.len() as f64 - expect).abs() < 0.02 * expect);
    }

    #[test]
    fn the_ranks_shares_made_apart_join_into_every_particle_and_the_count_is_theirs() {
        let text = r#"Scenario(name: "two", dimension: 2, end_time: 1.0, regions: [
            (shape: Ball(centre: [0.0, 0.0], radius: 0.3), spacing: 0.04,
             lattice: StaggeredRandom(fraction: 0.3, seed: 7),
             state: (density: "1 + x", velocity: [0.0, 0.0], pressure: 1.0)),
            (shape: Box(min: [0.5, -0.2], max: [0.9, 0.2]), spacing: 0.05,
             state: (density: 0.5, velocity: [1.0, 0.0], pressure: 0.1))])"#;
        let s: Scenario = ron::from_str(text).unwrap();
        let all = particles::<DVec2>(&s).unwrap();
        assert_eq!(count::<DVec2>(&s).unwrap(), all.len() as u64);
        assert!(all.len() > 200);
        let n = all.len() as u64;
        let mut joined = Vec::new();
        for r in 0..3 {
            let (mine, total) = particles_kept::<DVec2>(&s, &(r * n / 3..(r + 1) * n / 3)).unwrap();
            assert_eq!(total, n);
            joined.extend(mine);
        }
        // Debug prints every f64 to the bit.
        assert_eq!(format!("{joined:?}"), format!("{all:?}"));
    }
}
