//! Gravity through the whole engine: conservation, point masses, sinks, clean stops, the
//! gravity fields in the snapshots, and the paper's Figs. 4 and 5 at small particle counts.

use crate::common;

use glam::{DVec2, DVec3};
use nebula::components::{Acceleration, Mass, PointMass, Position, Velocity};
use nebula::io::fields::FieldValues;
use nebula::run::{Simulation, run_scenario};

use common::{parse, quiet};

/// A cold, lumpy self-gravitating cloud in vacuum, moving as a whole.
const CLOUD: &str = r#"Scenario(
    name: "cloud",
    dimension: 2,
    end_time: 0.05,
    regions: [
        (shape: Ball(centre: [0.0, 0.0], radius: 0.5), spacing: 0.025,
         lattice: StaggeredRandom(fraction: 0.25, seed: 2),
         state: (density: 1.0, velocity: [0.3, -0.1], pressure: 0.05,
                 rotation: Some((omega: 1.0, perturbation: Some((amplitude: 0.3, m: 3)))))),
        (shape: Ball(centre: [0.3, 0.2], radius: 0.15), spacing: 0.0125,
         lattice: StaggeredRandom(fraction: 0.25, seed: 3),
         state: (density: 4.0, velocity: [0.0, 0.0], pressure: 0.05), superpose: true),
    ],
    gravity: Some(()),
    // A global step: under individual steps two ends of a pair kick over different steps,
    // and momentum is kept to the steps' mismatch only (the stress suite's bound).
    integrator: Rk2(courant: 0.3),
    outputs: (snapshots: false),
)"#;

/// Total momentum drift over sum m |v| and angular momentum drift of a run.
/// Gas particles the sinks took, as the run reports it.
fn accreted_particles(report: &nebula::run::Report) -> u64 {
    report
        .entry("accreted_particles")
        .and_then(|n| n.as_u64())
        .unwrap_or(0)
}

fn drift(sets: &[&str]) -> (f64, f64, f64) {
    let report = run_scenario(parse(CLOUD, sets), &quiet(None)).unwrap();
    (
        report.drift.momentum,
        report.drift.angular_momentum,
        report.drift.energy,
    )
}

#[test]
fn an_isolated_cloud_keeps_its_momentum() {
    // theta = 0 sums every pair directly: the pair forces cancel to round-off.
    let (p_direct, l_direct, e_direct) = drift(&["gravity.opening=Geometric(theta: 0.0)"]);
    assert!(
        p_direct < 1e-13,
        "momentum drift {p_direct:e} with direct sums"
    );
    assert!(l_direct < 1e-4, "angular momentum drift {l_direct:e}");
    // The tree's multipoles are not pairwise symmetric: the drift is at the force-error level.
    let (p_tree, _, e_tree) = drift(&[]);
    assert!(p_tree < 3e-4, "momentum drift {p_tree:e} with the tree");
    assert!(p_tree > p_direct);
    // Measured 5.9e-4 and 6.4e-4 (3.6e-3 without the adaptive-softening term).
    assert!(
        e_direct < 2e-3 && e_tree < 2e-3,
        "energy drift {e_direct:e}, {e_tree:e}"
    );
    // Fixed softening: 7e-5.
    let (_, _, e_fixed) = drift(&["gravity.softening={\"Fixed\": 0.0125}"]);
    assert!(
        e_fixed < 3e-4,
        "energy drift {e_fixed:e} with fixed softening"
    );
}

/// The cloud in 3D, where the default opening is the fast multipole method.
const CLOUD_3D: &str = r#"Scenario(
    name: "cloud-3d",
    dimension: 3,
    end_time: 0.2,
    regions: [
        (shape: Ball(centre: [0.0, 0.0, 0.0], radius: 0.5), spacing: 0.0625,
         lattice: StaggeredRandom(fraction: 0.25, seed: 2),
         state: (density: 1.0, velocity: [0.3, -0.1, 0.2], pressure: 0.05)),
        (shape: Ball(centre: [0.3, 0.2, 0.0], radius: 0.15), spacing: 0.03125,
         lattice: StaggeredRandom(fraction: 0.25, seed: 3),
         state: (density: 4.0, velocity: [0.0, 0.0, 0.0], pressure: 0.05), superpose: true),
    ],
    gravity: Some(()),
    // A global step: under individual steps two ends of a pair kick over different steps,
    // and momentum is kept to the steps' mismatch only (the stress suite's bound).
    integrator: Rk2(courant: 0.3),
    outputs: (snapshots: false),
)"#;

#[test]
fn a_3d_cloud_keeps_its_momentum_to_round_off_with_the_default_fmm() {
    let run = |sets: &[&str]| {
        run_scenario(parse(CLOUD_3D, sets), &quiet(None))
            .unwrap()
            .drift
    };
    // The FMM's interactions are equal and opposite on both ends. Measured over 20 steps:
    // momentum 1.6e-14 and energy 4.1e-5 (direct sums: 1.6e-14 and 3.9e-5).
    let fmm = run(&[]);
    assert!(fmm.momentum < 1e-13, "momentum drift {:e}", fmm.momentum);
    assert!(fmm.energy < 2e-4, "energy drift {:e}", fmm.energy);
    // The walk's multipoles are not: the same run with the 2D default drifts 3.1e-5.
    let walk = run(&["gravity.opening=Relative(alpha: 0.0025)"]);
    assert!(walk.momentum > 1e3 * fmm.momentum, "{:e}", walk.momentum);
}

/// One gas particle on a circular orbit around a fixed point mass.
const ORBIT: &str = r#"Scenario(
    name: "orbit",
    dimension: 2,
    end_time: 1.0,
    regions: [
        (shape: Box(min: [0.99, -0.01], max: [1.01, 0.01]), spacing: 0.02,
         state: (density: 1.0e-6, velocity: [0.0, 1.0], pressure: 0.0)),
    ],
    gravity: Some((self_gravity: false,
                   point_masses: [(mass: 1.0, position: [0.0, 0.0], softening: 0.01)])),
    integrator: Rk2(acceleration: 0.05),
    outputs: (snapshots: false),
)"#;

#[test]
fn a_test_particle_orbits_a_fixed_point_mass() {
    let mut sim = Simulation::<DVec2>::new(parse(ORBIT, &[]), Vec::new()).unwrap();
    let period = 2.0 * std::f64::consts::PI;
    sim.scenario.end_time = period;
    let report = sim.run(&quiet(None)).unwrap();
    let rows = sim.rows();
    assert_eq!(rows.len(), 1);
    let r = rows[0].x.length();
    assert!((r - 1.0).abs() < 2e-3, "radius after one period {r}");
    assert!(
        (rows[0].x - DVec2::new(1.0, 0.0)).length() < 2e-2,
        "{:?}",
        rows[0].x
    );
    assert!(
        report.drift.energy < 1e-3,
        "energy drift {}",
        report.drift.energy
    );
    assert!(report.drift.angular_momentum < 1e-3);
    let mut q = sim.world.query::<(&PointMass, &Position<DVec2>)>();
    let (_, x) = q.single(&sim.world).unwrap();
    assert_eq!(x.0, DVec2::ZERO, "a fixed point mass stays put");
}

#[test]
fn a_live_point_mass_and_the_gas_exchange_momentum_exactly() {
    let text = CLOUD.replace(
        "gravity: Some(()),",
        "gravity: Some((self_gravity: false, point_masses: [(mass: 3.0, position: [0.1, 0.0],
            velocity: [0.0, 0.5], softening: 0.05, live: true)])),",
    );
    let mut sim = Simulation::<DVec2>::new(parse(&text, &[]), Vec::new()).unwrap();
    let report = sim.run(&quiet(None)).unwrap();
    assert!(report.drift.momentum < 1e-13, "{:e}", report.drift.momentum);
    assert!(report.drift.energy < 1e-3, "{:e}", report.drift.energy);
    let mut q = sim
        .world
        .query::<(&PointMass, &Velocity<DVec2>, &Acceleration<DVec2>)>();
    let (_, v, a) = q.single(&sim.world).unwrap();
    assert!(
        v.0 != DVec2::new(0.0, 0.5) && a.0.length() > 0.0,
        "the body moved"
    );
}

/// A cold uniform disk that collapses fast.
const COLLAPSE: &str = r#"Scenario(
    name: "collapse",
    dimension: 2,
    end_time: 0.8,
    regions: [
        (shape: Ball(centre: [0.0, 0.0], radius: 1.0), spacing: 0.05,
         lattice: StaggeredRandom(fraction: 0.25, seed: 1),
         state: (density: 1.0, velocity: [0.0, 0.0], pressure: 0.01)),
    ],
    gravity: Some(()),
    outputs: (every: Some(0.4)),
)"#;

#[test]
fn a_density_bound_stops_the_run_cleanly_with_a_final_snapshot() {
    let out = common::scratch("collapse_stop");
    let report = run_scenario(
        parse(COLLAPSE, &["collapse.max_density=20.0"]),
        &quiet(Some(out.clone())),
    )
    .expect("a bound set by the scenario is a clean stop");
    let stop = report.failure.as_ref().expect("the bound was crossed");
    assert!(stop.limit && stop.system == "collapse_guard", "{stop}");
    assert!(stop.what.contains("collapse.max_density"), "{stop}");
    assert!(report.end_time < 0.8);
    let last = report.snapshots.last().unwrap();
    let rows = nebula::io::snapshot::read_csv::<DVec2>(last).unwrap();
    assert!(rows.iter().any(|r| r.rho > 20.0));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("stopped: collapse_guard"), "{summary}");
}

#[test]
fn a_sink_takes_the_collapsing_peak_and_the_run_goes_on() {
    for integrator in [
        "integrator=Rk2(courant: 0.3)",
        "integrator=Leapfrog(courant: 0.6)",
        "integrator=Leapfrog(courant: 0.6, block: true)",
    ] {
        sink_run(integrator);
    }
}

fn sink_run(integrator: &str) {
    let scenario = common::shipped(
        "disk_collapse.ron",
        &[
            "regions.0.spacing=0.05",
            "end_time=0.6",
            "collapse.max_density=null",
            "collapse.sinks={\"density\": 30.0, \"radius\": 0.05}",
            "outputs.maps=[]",
            "outputs.snapshots=false",
            integrator,
        ],
    );
    let mut sim = Simulation::<DVec2>::new(scenario, Vec::new()).unwrap();
    let gas_mass: f64 = sim.rows().iter().map(|r| r.m).sum();
    let report = sim.run(&quiet(None)).unwrap();
    assert!(report.failure.is_none(), "{integrator}");
    assert_eq!(report.end_time, 0.6);
    assert_eq!(
        report
            .entry("sinks_formed")
            .and_then(|f| f.as_array())
            .map(Vec::len),
        Some(1),
        "{integrator}: one central sink: {:?}",
        report.summaries
    );
    assert!(accreted_particles(&report) > 0);
    let mut q = sim.world.query::<(&PointMass, &Mass)>();
    let sink_mass: f64 = q.iter(&sim.world).map(|(_, m)| m.0).sum();
    let left: f64 = sim.rows().iter().map(|r| r.m).sum();
    assert!((left + sink_mass - gas_mass).abs() < 1e-12 * gas_mass);
    let accreted_mass = report.entry("accreted_mass").and_then(|m| m.as_f64());
    assert!((sink_mass - accreted_mass.unwrap()).abs() < 1e-12 * gas_mass);
    let drift = report.drift.clone();
    // Individual steps exchange momentum exactly only between particles active together, and
    // gas accreted mid-step brings its predicted velocity without its closing kick: measured
    // momentum 9e-6 and angular momentum 5.3e-5 with global leapfrog steps, 5.4e-4 and 9.8e-4
    // with block steps.
    let (p_bound, l_bound) = if integrator.contains("block: true") {
        (1e-3, 2e-3)
    } else {
        (3e-4, 1e-3)
    };
    assert!(
        drift.momentum < p_bound,
        "{integrator}: {:e}",
        drift.momentum
    );
    assert!(
        drift.angular_momentum < l_bound,
        "{integrator}: {:e}",
        drift.angular_momentum
    );
    println!(
        "{integrator}: {} steps, momentum drift {:e}, angular momentum {:e}, accreted {}",
        report.steps,
        drift.momentum,
        drift.angular_momentum,
        accreted_particles(&report)
    );
}

#[test]
fn hdf5_snapshots_hold_the_gravity_fields_and_the_point_masses() {
    let out = common::scratch("gravity_hdf5");
    let text = CLOUD.replace(
        "gravity: Some(()),",
        "gravity: Some((point_masses: [(mass: 1.0, position: [0.0, 0.0], softening: 0.05)])),",
    );
    let text = text.replace("outputs: (snapshots: false)", "outputs: (format: Both)");
    let mut sim = Simulation::<DVec2>::new(parse(&text, &[]), Vec::new()).unwrap();
    let report = sim.run(&quiet(Some(out.clone()))).unwrap();
    let extras = sim.snapshot();
    let field = |name: &str| {
        extras
            .fields
            .iter()
            .find(|(info, _)| info.name == name)
            .map(|(_, v)| v.clone())
            .expect("gravity is on")
    };
    let (FieldValues::Scalars(potentials), FieldValues::Vectors(accelerations)) =
        (field("Potentials"), field("GravitationalAccelerations"))
    else {
        panic!("a scalar potential and a vector acceleration")
    };
    let rows = sim.rows();
    let hdf5 = report.snapshots.last().unwrap().with_extension("hdf5");
    let file = hdf5_pure::File::open(&hdf5).unwrap();
    let phi = file
        .dataset("PartType0/Potentials")
        .unwrap()
        .read_f64()
        .unwrap();
    let acc = file
        .dataset("PartType0/GravitationalAccelerations")
        .unwrap()
        .read_f64()
        .unwrap();
    assert_eq!(phi.len(), rows.len());
    for (k, (g, f)) in accelerations.iter().zip(&potentials).enumerate() {
        assert_eq!(phi[k], *f);
        assert_eq!(
            (acc[3 * k], acc[3 * k + 1], acc[3 * k + 2]),
            (g[0], g[1], g[2])
        );
        assert!(*f < 0.0);
    }
    let masses = file
        .dataset("PartType3/Masses")
        .unwrap()
        .read_f64()
        .unwrap();
    assert_eq!(masses, vec![1.0]);
    let bodies = std::fs::read_to_string(out.join("snapshots/snap_0001_bodies.csv")).unwrap();
    assert!(
        bodies.starts_with("id,x,y,vx,vy,m\n0,0.0,0.0,0.0,0.0,1.0\n"),
        "{bodies}"
    );
}

/// The paper's Fig. 4 at 40 particles across the disk.
#[test]
fn disk_collapse_forms_a_ring_and_stays_round() {
    let scenario = common::shipped(
        "disk_collapse.ron",
        &[
            "regions.0.spacing=0.05",
            "end_time=0.3",
            "outputs.maps=[]",
            "outputs.snapshots=false",
        ],
    );
    let report = run_scenario(scenario, &quiet(None)).unwrap();
    let at = |t: f64, key: &str| {
        let rec = report
            .measurements
            .iter()
            .find(|r| (r.t - t).abs() < 1e-9)
            .unwrap();
        rec.values.iter().find(|(k, _)| k == key).unwrap().1
    };
    // The ring: the peak density rises above the centre's.
    assert!(at(0.3, "peak_density") > 1.2 * at(0.3, "central_density"));
    for t in [0.0, 0.1, 0.2, 0.3] {
        assert!(
            at(t, "worst_rms") < 0.05,
            "t = {t}: rms {}",
            at(t, "worst_rms")
        );
    }
    assert!(report.drift.energy < 5e-3, "{:e}", report.drift.energy);
}

/// A point mass that swallows all the gas at once; the run must still reach its end.
#[test]
fn a_run_whose_gas_is_all_accreted_goes_on_to_the_end() {
    const SWALLOWED: &str = r#"Scenario(
        name: "swallowed",
        dimension: 2,
        end_time: 0.1,
        regions: [
            (shape: Ball(centre: [0.0, 0.0], radius: 0.1), spacing: 0.02,
             state: (density: 1.0, velocity: [0.0, 0.0], pressure: 0.001)),
        ],
        gravity: Some((point_masses: [(mass: 100.0, position: [0.0, 0.0], softening: 0.1,
                                       live: true, accretion_radius: Some(0.5))])),
        outputs: (snapshots: false),
    )"#;
    for integrator in [
        "integrator=Rk2(courant: 0.3)",
        "integrator=Leapfrog(courant: 0.6)",
        "integrator=Leapfrog(courant: 0.6, block: true)",
    ] {
        let report = run_scenario(parse(SWALLOWED, &[integrator]), &quiet(None)).unwrap();
        assert!(
            report.failure.is_none(),
            "{integrator}: {:?}",
            report.failure
        );
        assert_eq!(report.end_time, 0.1, "{integrator}");
        assert_eq!((report.particles, accreted_particles(&report)), (0, 80));
        assert!(report.steps < 10, "{integrator}: {} steps", report.steps);
    }
}

/// The paper's Fig. 5 at 80 particles across the disk, with the paper's integrator and with
/// individual time steps.
#[test]
fn spirals_grow_two_arms() {
    let rk2 = spirals(&[]);
    let block = spirals(&["integrator=Leapfrog(courant: 0.6, block: true)"]);
    // The same arms: measured A2 0.0411 (RK2) and 0.0366 (block steps) at t = 0.9. The
    // block steps' A2 moves with round-off: a central mass larger by 6e-16 of itself gives
    // 0.0362-0.0384 (two builds), so the band is wider than that spread.
    let (a, b) = (rk2.0[1], block.0[1]);
    assert!((b / a - 1.0).abs() < 0.15, "A2 {a} against {b}");
    // Fewer particle updates: the pile-up at the point mass no longer sets every step
    // (measured 3.74e6 against 5.8e5).
    assert!(block.1 < rk2.1 / 2, "updates {} against {}", block.1, rk2.1);
}

/// `(A1..A4 at t = 0.9, density evaluations of particles)` of a small Fig. 5 run, checking
/// that A2 dominates, grew from nothing, and the angular momentum held.
fn spirals(sets: &[&str]) -> ([f64; 4], u64) {
    let mut all = vec![
        "regions.0.spacing=0.05",
        "outputs.maps=[]",
        "outputs.snapshots=false",
    ];
    all.extend(sets);
    let scenario = common::shipped("spirals.ron", &all);
    let report = run_scenario(scenario, &quiet(None)).unwrap();
    let last = report.measurements.last().unwrap();
    let a: [f64; 4] = std::array::from_fn(|m| {
        last.values
            .iter()
            .find(|(k, _)| *k == format!("A{}", m + 1))
            .unwrap()
            .1
    });
    assert!(a[1] > a[0] && a[1] > a[2] && a[1] > a[3], "{sets:?}: {a:?}");
    let first = &report.measurements[0];
    assert!(
        first.values[1].1 < 0.01,
        "no m = 2 at the start: {:?}",
        first.values
    );
    assert!(
        report.drift.angular_momentum < 1e-3,
        "{sets:?}: {:e}",
        report.drift.angular_momentum
    );
    println!(
        "{sets:?}: A1-A4 {a:?}, {} particle updates, {} steps",
        report.particle_updates(),
        report.steps
    );
    (a, report.particle_updates())
}

/// An `n = 1` polytrope (`p = k rho^2`) of radius 1 under its own gravity: `rho = sin(pi r) /
/// (pi r)` for `k = 2 G / pi` (Lane-Emden), in 3D.
const POLYTROPE: &str = r#"Scenario(
    name: "polytrope", dimension: 3, end_time: 1.0,
    eos: Some(Polytropic(k: 0.6366197723675814, gamma: 2.0)),
    regions: [(shape: Ball(centre: [0.0, 0.0, 0.0], radius: 1.0), spacing: 0.1,
               state: (density: "if(r < 1e-9, 1, sin(pi * r) / (pi * r))",
                       velocity: [0.0, 0.0, 0.0], pressure: 1.0))],
    gravity: Some((constant: 1.0)),
    integrator: Leapfrog(courant: 0.6),
)"#;

/// The radius holding half the mass, at the start and at the end of `text`'s run.
fn half_mass_radius(text: &str) -> (f64, f64) {
    let mut sim = Simulation::<DVec3>::new(parse(text, &[]), Vec::new()).unwrap();
    let radius = |sim: &mut Simulation<DVec3>| {
        let mut rows: Vec<(f64, f64)> = sim.rows().iter().map(|r| (r.x.length(), r.m)).collect();
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total: f64 = rows.iter().map(|r| r.1).sum();
        let mut inside = 0.0;
        rows.iter()
            .find(|r| {
                inside += r.1;
                inside >= 0.5 * total
            })
            .map_or(0.0, |r| r.0)
    };
    let before = radius(&mut sim);
    sim.run(&quiet(None)).unwrap();
    (before, radius(&mut sim))
}

#[test]
fn a_polytrope_in_hydrostatic_equilibrium_keeps_its_radius() {
    let (r0, r1) = half_mass_radius(POLYTROPE);
    let soft = POLYTROPE.replace("k: 0.6366197723675814", "k: 0.15915494309189535");
    let (s0, s1) = half_mass_radius(&soft);
    eprintln!("half-mass radius {r0:.4} -> {r1:.4}; with k / 4: {s0:.4} -> {s1:.4}");
    assert!((r1 - r0).abs() < 0.02 * r0, "{r0} -> {r1}");
    assert!(
        s1 < 0.9 * s0,
        "with a quarter of the pressure it must contract: {s0} -> {s1}"
    );
}

#[test]
fn a_barotropic_gas_far_above_rho_crit_holds_the_polytrope() {
    // p = c_s^2 rho + (c_s^2 / rho_crit) rho^2 with gamma = 2: the n = 1 polytrope's
    // `k = c_s^2 / rho_crit`, plus an isothermal term 1e-4 / rho of it.
    let polytrope = "Polytropic(k: 0.6366197723675814, gamma: 2.0)";
    let barotropic = |rho_crit: &str| {
        POLYTROPE.replace(
            polytrope,
            &format!("Barotropic(c_s: 0.007978845608028654, rho_crit: {rho_crit}, gamma: 2.0)"),
        )
    };
    let (r0, r1) = half_mass_radius(&barotropic("1e-4"));
    // rho_crit 4 times higher is a quarter of the stiff branch's pressure.
    let (s0, s1) = half_mass_radius(&barotropic("4e-4"));
    eprintln!("barotropic: half-mass radius {r0:.4} -> {r1:.4}; rho_crit x 4: {s0:.4} -> {s1:.4}");
    assert!((r1 - r0).abs() < 0.02 * r0, "{r0} -> {r1}");
    assert!(s1 < 0.9 * s0, "{s0} -> {s1}");
}
