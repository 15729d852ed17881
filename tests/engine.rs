//! The engine as a whole: run conditions, plug-ins, determinism, boundaries and clean stops.

use crate::common;

use bevy_ecs::prelude::*;
use glam::DVec2;
use nebula::components::{Column, EnergyRate, InternalEnergy, ParticleId};
use nebula::dim::DVec1;
use nebula::io::binary::{Reader, Writer};
use nebula::io::fields::{FieldInfo, FieldValues, OutputField, scalars};
use nebula::plugins::persist::Persist;
use nebula::plugins::{App, Plugin};
use nebula::resources::{SimTime, StepLimit, Timings};
use nebula::run::checkpoint::Checkpoint;
use nebula::run::{RunError, Simulation, run_scenario};
use nebula::sets::{Phase, StepPhase};
use nebula::table::Gas;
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
        let mut sim = Simulation::<DVec2>::new(parse(WAVE_2D, &[]), Vec::new()).unwrap();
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
    // Once per evaluation, whatever the integrator.
    assert!(calls("density") > r.steps);
    assert_eq!(calls("boundaries"), calls("density"));
    assert_eq!(calls("viscosity_switch"), calls("density"));
}

/// A plug-in written outside the crate, using every hook: constant heating `du/dt += q` (a
/// rate in `Phase::Sources`), a step limit, its own per-particle column (the heat received,
/// accumulated in `StepPhase::Sources`), kept in checkpoints, and a snapshot field of it.
struct Heating {
    q: f64,
    max_dt: f64,
}

#[derive(Resource, Clone, Copy)]
struct HeatingRate(f64, f64);

#[derive(Component, Copy, Clone)]
#[repr(transparent)]
struct Heat(f64);

// SAFETY: `repr(transparent)` over `f64`.
unsafe impl Column for Heat {
    type Value = f64;
}

fn heat(mut q: Query<&mut EnergyRate, Gas>, rate: Res<HeatingRate>, mut t: ResMut<Timings>) {
    let start = Instant::now();
    for mut du in q.iter_mut() {
        du.0 += rate.0;
    }
    t.record("heat", start);
}

fn heat_limit(rate: Res<HeatingRate>, mut limit: ResMut<StepLimit>) {
    limit.lower(rate.1, 99);
}

fn count_heat(mut q: Query<&mut Heat, Gas>, rate: Res<HeatingRate>, time: Res<SimTime>) {
    for mut h in q.iter_mut() {
        h.0 += rate.0 * time.dt;
    }
}

impl Plugin<DVec1> for Heating {
    fn name(&self) -> &'static str {
        "heating"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec!["heat"]
    }

    fn build(&self, app: &mut App<DVec1>) {
        app.world.insert_resource(HeatingRate(self.q, self.max_dt));
        app.column(Heat(0.0));
        app.keep_column::<Heat>();
        app.field(OutputField {
            info: FieldInfo {
                name: "Heat",
                description: "Heat received per unit mass",
                units: (0.0, 2.0, -2.0),
            },
            read: scalars::<Heat>,
        });
        app.derivatives.add_systems(heat.in_set(Phase::Sources));
        app.step.add_systems((
            heat_limit.in_set(StepPhase::Limit),
            count_heat.in_set(StepPhase::Sources),
        ));
    }
}

impl Persist for Heat {
    const SECTION: &'static str = "heating: heat";
    const VERSION: u32 = 1;
    fn save(&self, w: &mut Writer) {
        w.f64(self.0);
    }
    fn load(r: &mut Reader) -> Result<Self, String> {
        r.f64().map(Heat)
    }
}

#[test]
fn a_plugin_from_outside_uses_every_hook() {
    // Uniform gas at rest: hydrodynamics does nothing, so only the heating acts, and RK2 is
    // exact for a constant rate.
    let uniform = r#"Scenario(
        name: "heating", dimension: 1, end_time: 0.1,
        regions: [(shape: Box(min: [0.0], max: [1.0]), spacing: 0.01,
                   state: (density: 1.0, velocity: [0.0], pressure: 0.4))],
        boundaries: (x: Periodic(min: 0.0, max: 1.0)),
    )"#;
    let plugins: Vec<Box<dyn Plugin<DVec1>>> = vec![Box::new(Heating {
        q: 3.0,
        max_dt: 1e-3,
    })];
    let mut sim = Simulation::<DVec1>::new(parse(uniform, &[]), plugins).unwrap();
    assert_eq!(sim.plugins, vec!["heating"]);
    let r = sim.run(&quiet(None)).unwrap();
    let calls = |name: &str| r.systems.iter().find(|s| s.name == name).unwrap().calls;
    assert!(calls("density") > r.steps);
    assert_eq!(calls("heat"), calls("density"));
    assert!(
        r.steps >= 100,
        "the plug-in's limit holds: {} steps",
        r.steps
    );
    // u0 = p / ((gamma - 1) rho) = 1, heated at 3 for 0.1.
    for (u, id) in sim
        .world
        .query::<(&InternalEnergy, &ParticleId)>()
        .iter(&sim.world)
    {
        assert!((u.0 - 1.3).abs() < 1e-12, "particle {}: u = {}", id.0, u.0);
    }
    let extras = sim.snapshot();
    let (info, values) = &extras.fields[0];
    assert_eq!(info.name, "Heat");
    let FieldValues::Scalars(v) = values else {
        panic!("a scalar field")
    };
    assert_eq!(v.len(), 100);
    assert!(v.iter().all(|h| (h - 0.3).abs() < 1e-12), "{:?}", &v[..3]);
}

#[test]
fn a_plugin_built_in_code_keeps_its_column_across_a_checkpoint() {
    let uniform = r#"Scenario(
        name: "heating", dimension: 1, end_time: 0.05,
        regions: [(shape: Box(min: [0.0], max: [1.0]), spacing: 0.01,
                   state: (density: 1.0, velocity: [0.0], pressure: 0.4))],
        boundaries: (x: Periodic(min: 0.0, max: 1.0)),
    )"#;
    let heating = || -> Vec<Box<dyn Plugin<DVec1>>> {
        vec![Box::new(Heating {
            q: 3.0,
            max_dt: 1e-3,
        })]
    };
    let heat = |sim: &mut Simulation<DVec1>| -> Vec<u64> {
        sim.world
            .query::<&Heat>()
            .iter(&sim.world)
            .map(|h| h.0.to_bits())
            .collect()
    };
    let mut full = Simulation::<DVec1>::new(parse(uniform, &[]), heating()).unwrap();
    full.run(&quiet(None)).unwrap();
    let dir = common::scratch("engine_plugin_checkpoint");
    let mut part = Simulation::<DVec1>::new(parse(uniform, &[]), heating()).unwrap();
    let mut opts = quiet(Some(dir.clone()));
    opts.max_steps = Some(20);
    part.run(&opts).unwrap();
    let bytes = std::fs::read(dir.join("checkpoint")).unwrap();
    let c = Checkpoint::<DVec1>::from_bytes(&bytes).unwrap();
    assert_eq!(c.sections.len(), 1);
    assert_eq!(c.sections[0].name, "heating: heat");
    let Err(RunError::Input(e)) = Simulation::<DVec1>::from_checkpoint(&c, Vec::new()) else {
        panic!("a checkpoint whose plug-in is missing must be refused");
    };
    assert!(
        e.contains("`heating: heat` that no plug-in of this run keeps"),
        "{e}"
    );
    let (mut resumed, ledger) = Simulation::<DVec1>::from_checkpoint(&c, heating()).unwrap();
    resumed.resume(&quiet(Some(dir)), ledger).unwrap();
    assert_eq!(heat(&mut resumed), heat(&mut full));
}

/// A uniform gas at rest between two walls, periodic along y.
const WALLED_BOX: &str = r#"Scenario(
    name: "walls", dimension: 2, end_time: 0.05,
    regions: [(shape: Box(min: [0.0, 0.0], max: [1.0, 0.5]), spacing: 0.025,
               state: (density: 1.0, velocity: [0.0, 0.0], pressure: 1.0))],
    boundaries: (x: Wall(min: Some(0.0), max: Some(1.0)), y: Periodic(min: 0.0, max: 0.5)),
)"#;

#[test]
fn walls_hold_a_uniform_gas_at_rest() {
    let mut sim = Simulation::<DVec2>::new(parse(WALLED_BOX, &[]), Vec::new()).unwrap();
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

#[test]
fn a_step_lets_go_of_the_rows_despawned_before_it() {
    // RK2 builds its neighbour lists afresh at every evaluation; block steps start a step
    // on the lists of the last, which rows despawned from outside a step leave stale.
    let rk2 = parse(WALLED_BOX, &["integrator=Rk2(courant: 0.3)"]);
    let mut sim = Simulation::<DVec2>::new(rk2, Vec::new()).unwrap();
    sim.evaluate();
    let gone: Vec<Entity> = sim
        .world
        .query_filtered::<Entity, Gas>()
        .iter(&sim.world)
        .take(10)
        .collect();
    for e in gone {
        sim.world.despawn(e);
    }
    let kept = |sim: &Simulation<DVec2>| -> usize {
        let removed = sim.world.removed_components();
        removed.iter().map(|(_, m)| m.len()).sum()
    };
    assert!(kept(&sim) >= 10, "bevy records the removals");
    // A removal is kept for one clearing of the trackers (bevy's double buffer); what the last
    // step removed itself is kept until the next.
    sim.step(0.05);
    sim.step(0.05);
    assert!(kept(&sim) < 10, "{} removals kept", kept(&sim));
    assert!(sim.failure().is_none());
}
