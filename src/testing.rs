//! Worlds for the systems' unit tests.

use crate::components::*;
use crate::dim::{DVec1, Vector};
use crate::domain::Domain;
use crate::hydro::settings::EquationOfState;
use crate::hydro::settings::Hydro;
use crate::integrator::Integrator;
use crate::resources::{SimTime, Timings};
use crate::systems::insert_core_resources;
use crate::table::ParticleColumns;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// The next number in `[0, 1)` of a reproducible stream (a 64-bit LCG's top 53 bits), for test
/// data: the same numbers on every machine.
pub fn lcg(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*s >> 11) as f64 / (1u64 << 53) as f64
}

/// A world holding `init` and every resource the systems need, with default settings but
/// the paper's global RK2 step ([`Integrator::paper`]), which each system's tests take.
pub fn world_with<V: Vector>(init: &[ParticleInit<V>], domain: Domain<V>) -> World {
    let mut world = World::new();
    let rk2 = Integrator::paper();
    spawn_particles(&mut world, init, 1.0, &rk2);
    let columns = ParticleColumns::core::<V>(&mut world, &rk2);
    world.insert_resource(columns);
    insert_core_resources(
        &mut world,
        domain,
        EquationOfState::default(),
        &Hydro::default(),
        &rk2,
        1.0,
    );
    world
}

/// Put `world` in the middle of a cycle of block steps with `limiter`: at tick 8, the
/// particles `active(id)` picks end their step there, the others at tick 16.
pub fn block_mid_cycle(world: &mut World, limiter: u32, active: impl Fn(u64) -> bool) {
    use crate::blocks::{BlockClock, BlockStep};
    world.insert_resource(block_leapfrog(0.6, limiter));
    *world.resource_mut::<BlockClock>() = BlockClock {
        tick: 8,
        synchronised: false,
        ..BlockClock::new(true)
    };
    for (id, mut s) in world
        .query::<(&ParticleId, &mut BlockStep)>()
        .iter_mut(world)
    {
        s.end = if active(id.0) { 8 } else { 16 };
    }
}

/// The leapfrog with individual time steps and the given `limiter`, at the default factors.
pub fn block_leapfrog(courant: f64, limiter: u32) -> Integrator {
    Integrator::Leapfrog {
        courant,
        acceleration: 0.25,
        energy: 0.3,
        min_dt: 1e-12,
        signal: crate::integrator::CourantSignal::Pairwise,
        block: true,
        limiter,
    }
}

/// The particle table's columns, copied out in row (tree) order for assertions.
#[derive(Clone, Debug, Default)]
pub struct Table<V: Vector> {
    pub id: Vec<u64>,
    pub x: Vec<V>,
    pub v: Vec<V>,
    pub m: Vec<f64>,
    pub u: Vec<f64>,
    pub h: Vec<f64>,
    pub rho: Vec<f64>,
    pub omega: Vec<f64>,
    pub div_v: Vec<f64>,
    pub curl_v: Vec<f64>,
    pub p: Vec<f64>,
    pub c: Vec<f64>,
    pub f: Vec<f64>,
    pub acc: Vec<V>,
    pub du: Vec<f64>,
}

impl<V: Vector> Table<V> {
    pub fn of(world: &mut World) -> Self {
        let mut t = Table::default();
        let mut q = world.query::<(
            (
                &ParticleId,
                &Position<V>,
                &Velocity<V>,
                &Mass,
                &InternalEnergy,
                &SmoothingLength,
                &Density,
                &GradH,
            ),
            (
                &VelocityDivergence,
                &VelocityCurl,
                &Pressure,
                &SoundSpeed,
                &SwitchFactor,
                &Acceleration<V>,
                &EnergyRate,
            ),
        )>();
        for ((id, x, v, m, u, h, rho, omega), (div, curl, p, c, f, a, du)) in q.iter(world) {
            t.id.push(id.0);
            t.x.push(x.0);
            t.v.push(v.0);
            t.m.push(m.0);
            t.u.push(u.0);
            t.h.push(h.0);
            t.rho.push(rho.0);
            t.omega.push(omega.0);
            t.div_v.push(div.0);
            t.curl_v.push(curl.0);
            t.p.push(p.0);
            t.c.push(c.0);
            t.f.push(f.0);
            t.acc.push(a.0);
            t.du.push(du.0);
        }
        t
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }
}

/// `n` particles at `(k + 1/2) dx` with density `rho` and specific energy `u`, `h = 1.2 dx`.
/// Gas particles at rest at `points`, ids from `first`, of mass `mass(k)`, `u = 1`, `h = 0.1`.
pub fn at_rest(
    first: u64,
    points: &[DVec2],
    mass: impl Fn(usize) -> f64,
) -> Vec<ParticleInit<DVec2>> {
    points
        .iter()
        .enumerate()
        .map(|(k, &x)| ParticleInit {
            id: first + k as u64,
            x,
            v: DVec2::ZERO,
            m: mass(k),
            u: 1.0,
            h: 0.1,
        })
        .collect()
}

pub fn lattice_1d(n: usize, dx: f64, rho: f64, u: f64) -> Vec<ParticleInit<DVec1>> {
    (0..n)
        .map(|k| ParticleInit {
            id: k as u64,
            x: DVec1((k as f64 + 0.5) * dx),
            v: DVec1(0.0),
            m: rho * dx,
            u,
            h: 1.2 * dx,
        })
        .collect()
}

/// An `n x n` square lattice of spacing `dx` filling `[0, n dx]^2`, velocities from `vel`.
pub fn lattice_2d(
    n: usize,
    dx: f64,
    rho: f64,
    u: f64,
    vel: impl Fn(DVec2) -> DVec2,
) -> Vec<ParticleInit<DVec2>> {
    let mut out = Vec::with_capacity(n * n);
    for a in 0..n {
        for b in 0..n {
            let x = DVec2::new((a as f64 + 0.5) * dx, (b as f64 + 0.5) * dx);
            out.push(ParticleInit {
                id: out.len() as u64,
                x,
                v: vel(x),
                m: rho * dx * dx,
                u,
                h: 1.2 * dx,
            });
        }
    }
    out
}

/// The harmonic oscillator `a = -x` of the integrators' tests: one particle at rest at
/// `x = 1`, the clock taking steps of `1/steps` towards `t = 1`.
pub fn oscillator(steps: u32) -> World {
    let mut world = World::new();
    spawn_particles(
        &mut world,
        &[ParticleInit {
            id: 0,
            x: DVec1(1.0),
            v: DVec1(0.0),
            m: 1.0,
            u: 1.0,
            h: 1.0,
        }],
        1.0,
        &Integrator::paper(),
    );
    world.insert_resource(SimTime {
        dt: 1.0 / steps as f64,
        next_stop: 1.0,
        ..Default::default()
    });
    world.insert_resource(Timings::default());
    world
}

/// The oscillator's force `a = -x / m`.
pub fn oscillator_force(mut q: Query<(&Position<DVec1>, &mut Acceleration<DVec1>, &Mass)>) {
    for (x, mut a, m) in q.iter_mut() {
        a.0 = -x.0 * (1.0 / m.0);
    }
}

/// Run `schedule` `steps` times on the oscillator; its `(x, v)` then, which must be at t = 1.
pub fn run_oscillator(world: &mut World, schedule: &mut Schedule, steps: u32) -> (f64, f64) {
    for _ in 0..steps {
        schedule.run(world);
    }
    assert!((world.resource::<SimTime>().t - 1.0).abs() < 1e-12);
    world
        .query::<(&Position<DVec1>, &Velocity<DVec1>)>()
        .single(world)
        .map(|(x, v)| (x.0.0, v.0.0))
        .expect("one particle")
}

/// Set every particle's `dv/dt` and `du/dt`.
pub fn set_rates<V: Vector>(world: &mut World, a: V, du: f64) {
    for (mut acc, mut rate) in world
        .query::<(&mut Acceleration<V>, &mut EnergyRate)>()
        .iter_mut(world)
    {
        acc.0 = a;
        rate.0 = du;
    }
}

/// A softened Kepler field of `gm` about the origin, the external law of the systems' tests:
/// `a = -gm d / (r^2 + s^2)^(3/2)`, `phi = -gm / sqrt(r^2 + s^2)`, and the orbital time
/// `sqrt(r^3 / gm)` at `max(r, s)`.
#[derive(Clone)]
pub struct Kepler {
    pub gm: f64,
    pub softening: f64,
    pub timestep: Option<f64>,
}

impl crate::gravity::external::Law for Kepler {
    const NAME: &'static str = "kepler";

    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64) {
        let r2 = x.norm2() + self.softening * self.softening;
        let gm = g * self.gm;
        (x * (-gm / (r2 * r2.sqrt())), -gm / r2.sqrt())
    }

    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64 {
        let r = x.norm2().sqrt().max(self.softening);
        (r * r * r / (g * self.gm)).sqrt()
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

/// Ranks that are threads of one test, exchanging through shared memory: the collective
/// operations of several processes, without MPI.
pub struct ThreadRanks {
    rank: usize,
    size: usize,
    hub: std::sync::Arc<Hub>,
}

pub struct Hub {
    barrier: std::sync::Barrier,
    slots: std::sync::Mutex<Vec<Vec<crate::ranks::Bytes>>>,
}

impl ThreadRanks {
    /// `size` ranks, to be handed one to each thread.
    pub fn team(size: usize) -> Vec<crate::ranks::Ranks> {
        let hub = std::sync::Arc::new(Hub {
            barrier: std::sync::Barrier::new(size),
            slots: std::sync::Mutex::new(vec![Vec::new(); size]),
        });
        (0..size)
            .map(|rank| {
                crate::ranks::Ranks(std::sync::Arc::new(ThreadRanks {
                    rank,
                    size,
                    hub: hub.clone(),
                }))
            })
            .collect()
    }
}

impl crate::ranks::Collective for ThreadRanks {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn all_gather(&self, mine: &[std::mem::MaybeUninit<u8>]) -> Vec<crate::ranks::Bytes> {
        self.all_to_all(vec![mine.to_vec(); self.size])
    }
    fn all_to_all(&self, to: Vec<crate::ranks::Bytes>) -> Vec<crate::ranks::Bytes> {
        self.hub.slots.lock().unwrap()[self.rank] = to;
        self.hub.barrier.wait();
        let got = {
            let slots = self.hub.slots.lock().unwrap();
            (0..self.size)
                .map(|r| slots[r][self.rank].clone())
                .collect()
        };
        self.hub.barrier.wait();
        got
    }
    fn abort(&self, code: i32) -> ! {
        panic!("rank {} aborted with {code}", self.rank)
    }
}

/// Run `each(rank, ranks)` on a thread per rank of a team of `size`; the results by rank.
pub fn on_ranks<T: Send>(
    size: usize,
    each: impl Fn(usize, crate::ranks::Ranks) -> T + Sync,
) -> Vec<T> {
    let team = ThreadRanks::team(size);
    std::thread::scope(|s| {
        let each = &each;
        let jobs: Vec<_> = team
            .into_iter()
            .enumerate()
            .map(|(r, ranks)| s.spawn(move || each(r, ranks)))
            .collect();
        jobs.into_iter().map(|j| j.join().unwrap()).collect()
    })
}

/// `init` in thirds on three in-process ranks, each world after one domain exchange (so
/// holding its ghosts), then `each(world)`; the results by rank.
pub fn with_ghosts_on_three_ranks<V: Vector, T: Send>(
    init: &[ParticleInit<V>],
    domain: Domain<V>,
    each: impl Fn(&mut World) -> T + Sync,
) -> Vec<T> {
    use crate::halo::Halo;
    use crate::kernel::CubicSpline;
    use crate::systems::exchange_domains::exchange_domains;
    let n = init.len();
    on_ranks(3, |r, ranks| {
        let mut world = world_with(&init[r * n / 3..(r + 1) * n / 3], domain.clone());
        world.insert_resource(ranks);
        world.insert_resource(Halo::default());
        let mut s = Schedule::default();
        s.add_systems(exchange_domains::<V, CubicSpline>);
        s.run(&mut world);
        let ghosts = world.resource::<Halo>().ghosts();
        assert!(ghosts > 0, "rank {r} holds no ghosts");
        each(&mut world)
    })
}
