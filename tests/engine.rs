//! The engine as a whole: run conditions, plug-ins, determinism, boundaries and clean stops.

mod common;

use bevy_ecs::prelude::*;
use glam::DVec2;
use nebula::components::{EnergyRate, InternalEnergy};
use nebula::dim::DVec1;
use nebula::plugin::Plugin;
use nebula::resources::Timings;
use nebula::run::{RunError, Simulation, run_scenario};
use nebula::schedule::Phase;
use std::path::Path;
use std::time::Instant;

use common::{parse, quiet};

/// A 2D box of uniform gas with a sound wave along x, periodic in both axes.
const WAVE_2D: &str = r#"Scenario(
    name: "wave",
    dimension: 2,
    end_time: 0.02,
    regions: [
        (shape: Box(min: [0.0, 0.0], max: [1.0, 1.0]), spacing: 0.016667,
         state: (density: 1.0, velocity: [0.0, 0.0], pressure: 0.714285714)),
    ],
    boundaries: (x: Periodic(min: 0.0, max: 1.0), y: Periodic(min: 0.0, max: 1.0)),
    outputs: (every: Some(0.01)),
)"#;

/// Give the wave scenario a velocity field (the scenario has no such lattice yet).
fn perturb(sim: &mut Simulation<DVec2>) {
    let mut q = sim.world.query::<(
        &nebula::components::Position<DVec2>,
        &mut nebula::components::Velocity<DVec2>,
    )>();
    for (x, mut v) in q.iter_mut(&mut sim.world) {
        let phase = 2.0 * std::f64::consts::PI * x.0.x;
        v.0 = DVec2::new(0.01 * phase.sin(), 0.005 * (phase + x.0.y * 6.0).cos());
    }
}

fn run_wave(threads: usize, out: &Path) -> nebula::run::Report {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::<DVec2>::new(parse(WAVE_2D, &[]), &[]).unwrap();
        perturb(&mut sim);
        sim.run(&quiet(Some(out.to_path_buf()))).unwrap()
    })
}

#[test]
fn one_and_two_threads_give_identical_snapshots() {
    let a = common::scratch("threads_1");
    let b = common::scratch("threads_2");
    let ra = run_wave(1, &a);
    let rb = run_wave(2, &b);
    assert!(
        ra.particles > 3000,
        "large enough to run the pair loops in parallel"
    );
    assert_eq!(ra.steps, rb.steps);
    for k in 0..ra.snapshots.len() {
        let name = format!("snapshots/snap_{k:04}.csv");
        let sa = std::fs::read(a.join(&name)).unwrap();
        let sb = std::fs::read(b.join(&name)).unwrap();
        assert!(sa == sb, "{name} differs between 1 and 2 threads");
    }
    assert_eq!(
        std::fs::read(a.join("diagnostics.csv")).unwrap(),
        std::fs::read(b.join("diagnostics.csv")).unwrap()
    );
    // Periodic and isolated: momentum is conserved to round-off.
    assert!(
        ra.drift.momentum < 1e-12,
        "momentum drift {}",
        ra.drift.momentum
    );
}

#[test]
fn run_conditions_skip_what_the_scene_does_not_use() {
    let open_no_switch = common::shipped(
        "sod.ron",
        &[
            "end_time=0.01",
            "hydro.viscosity.switch=None",
            "outputs.profile_plot=false",
        ],
    );
    let r = run_scenario(open_no_switch, &quiet(None)).unwrap();
    let calls = |name: &str| {
        r.systems
            .iter()
            .find(|s| s.name == name)
            .map_or(0, |s| s.calls)
    };
    assert_eq!(calls("boundaries"), 0);
    assert_eq!(calls("viscosity_switch"), 0);
    assert_eq!(calls("density"), 2 * r.steps + 1);
    assert_eq!(calls("timestep"), r.steps);

    let periodic = parse(WAVE_2D, &["end_time=0.002"]);
    let r = run_scenario(periodic, &quiet(None)).unwrap();
    let calls = |name: &str| {
        r.systems
            .iter()
            .find(|s| s.name == name)
            .map_or(0, |s| s.calls)
    };
    assert_eq!(calls("boundaries"), 2 * r.steps + 1);
    assert_eq!(calls("viscosity_switch"), 2 * r.steps + 1);
}

/// A test plug-in: optically thin cooling `du/dt -= u / tau` in the `Sources` set.
struct Cooling {
    tau: f64,
}

#[derive(Resource)]
struct CoolingTime(f64);

fn cool(
    mut q: Query<(&InternalEnergy, &mut EnergyRate)>,
    tau: Res<CoolingTime>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    for (u, mut du) in q.iter_mut() {
        du.0 -= u.0 / tau.0;
    }
    timings.record("cooling", start);
}

impl Plugin<DVec1> for Cooling {
    fn name(&self) -> &'static str {
        "cooling"
    }

    fn setup(&self, world: &mut World) {
        world.insert_resource(CoolingTime(self.tau));
    }

    fn build(&self, derivatives: &mut Schedule) {
        derivatives.add_systems(cool.in_set(Phase::Sources));
    }
}

#[test]
fn a_plugin_adds_its_system_to_the_derivatives() {
    // Uniform gas at rest: hydrodynamics does nothing, so only the cooling acts.
    let uniform = r#"Scenario(
        name: "cooling", dimension: 1, end_time: 0.1,
        regions: [(shape: Box(min: [0.0], max: [1.0]), spacing: 0.01,
                   state: (density: 1.0, velocity: [0.0], pressure: 0.4))],
        boundaries: (x: Periodic(min: 0.0, max: 1.0)),
    )"#;
    let plugins: Vec<Box<dyn Plugin<DVec1>>> = vec![Box::new(Cooling { tau: 0.05 })];
    let mut sim = Simulation::<DVec1>::new(parse(uniform, &[]), &plugins).unwrap();
    let r = sim.run(&quiet(None)).unwrap();
    let cooling = r.systems.iter().find(|s| s.name == "cooling").unwrap();
    assert_eq!(cooling.calls, 2 * r.steps + 1);
    // u0 = p / ((gamma - 1) rho) = 1 decays as exp(-t / tau). Each RK2 step multiplies u by
    // 1 - x + x^2/2 > exp(-x), x = dt / tau <= 0.12 here, so the result lies a little above
    // the exact value, by about (t / tau) x^2 / 6 relative.
    let u: Vec<f64> = sim
        .world
        .query::<&InternalEnergy>()
        .iter(&sim.world)
        .map(|u| u.0)
        .collect();
    let exact = (-0.1f64 / 0.05).exp();
    for ui in u {
        assert!(
            ui > exact && ui - exact < 5e-3 * exact,
            "u = {ui}, exact {exact}"
        );
    }
}

#[test]
fn walls_hold_a_uniform_gas_at_rest() {
    let boxed = r#"Scenario(
        name: "walls", dimension: 2, end_time: 0.05,
        regions: [(shape: Box(min: [0.0, 0.0], max: [1.0, 0.5]), spacing: 0.025,
                   state: (density: 1.0, velocity: [0.0, 0.0], pressure: 1.0))],
        boundaries: (x: Wall(min: Some(0.0), max: Some(1.0)), y: Periodic(min: 0.0, max: 0.5)),
    )"#;
    let mut sim = Simulation::<DVec2>::new(parse(boxed, &[]), &[]).unwrap();
    sim.run(&quiet(None)).unwrap();
    let rows = sim.rows();
    let vmax = rows.iter().map(|r| r.v.length()).fold(0.0, f64::max);
    let rho_spread = rows
        .iter()
        .map(|r| (r.rho - rows[0].rho).abs())
        .fold(0.0, f64::max);
    // Sound speed 1.18: without the mirror images the edges would expand at that speed.
    assert!(vmax < 1e-6, "max |v| = {vmax}");
    assert!(rho_spread < 1e-6, "density spread {rho_spread}");
    assert!(rows.iter().all(|r| r.x.x > 0.0 && r.x.x < 1.0));
}

#[test]
fn a_collapsing_time_step_stops_the_run_with_a_final_snapshot() {
    let dir = common::scratch("collapse");
    let s = common::shipped(
        "sod.ron",
        &["integrator.min_dt=0.01", "outputs.profile_plot=false"],
    );
    let err = run_scenario(s, &quiet(Some(dir.clone()))).unwrap_err();
    let RunError::Unphysical(report) = &err else {
        panic!("expected an unphysical stop, got {err}");
    };
    let failure = report.failure.clone().unwrap();
    assert_eq!(failure.system, "timestep");
    assert_eq!(failure.time, 0.0);
    let message = err.to_string();
    assert!(
        message.contains("timestep") && message.contains("particle"),
        "{message}"
    );
    let last = report.snapshots.last().unwrap();
    assert!(last.exists(), "final snapshot {}", last.display());
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("stopped: timestep"), "{summary}");
}
