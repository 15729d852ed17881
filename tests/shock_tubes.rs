//! The shock-tube scenarios end to end at small particle counts.

use crate::common;

use common::quiet;
use nebula::run::run_scenario;
use nebula::scenario::{ConductionSignal, Conductivity, CourantSignal, Integrator, SwitchKind};
use nebula::verify::L1;

/// Momentum to round-off, and energy to `energy` of the total.
fn conserves(r: &nebula::run::Report, energy: f64) {
    assert!(
        r.drift.momentum < 1e-12,
        "momentum drift {}",
        r.drift.momentum
    );
    assert!(r.drift.energy < energy, "energy drift {}", r.drift.energy);
}

#[test]
fn toro5_converges_and_conserves_momentum() {
    let coarse = run_scenario(common::toro5(200, 0.035), &quiet(None)).unwrap();
    let fine = run_scenario(common::toro5(400, 0.035), &quiet(None)).unwrap();
    let (c, f) = (
        coarse.verify.as_ref().unwrap().l1,
        fine.verify.as_ref().unwrap().l1,
    );
    // Errors shrink with resolution on every variable ...
    assert!(
        f.rho < c.rho && f.v < c.v && f.p < c.p && f.u < c.u,
        "{c:?} -> {f:?}"
    );
    // ... and at 400 per unit length they are small against the star state
    // (p* = 1691.64, rho*_R = 31.04, u* = 8.69); measured: 0.077, 0.043, 5.5, 0.52.
    assert!(
        f.rho < 0.09 && f.v < 0.05 && f.p < 6.5 && f.u < 0.6,
        "{f:?}"
    );
    for r in [&coarse, &fine] {
        assert_eq!(r.end_time, 0.035);
        conserves(r, 1e-3);
        assert_eq!(r.drift.mass, 0.0);
    }
}

#[test]
fn the_leapfrog_matches_rk2_on_toro5_with_half_the_evaluations() {
    let rk2 = run_scenario(common::toro5(400, 0.035), &quiet(None)).unwrap();
    let mut s = common::toro5(400, 0.035);
    s.integrator = Integrator::Leapfrog {
        courant: 0.6,
        acceleration: 0.25,
        energy: 0.3,
        min_dt: 1e-12,
        signal: CourantSignal::Pairwise,
        block: false,
        limiter: 2,
    };
    let lf = run_scenario(s, &quiet(None)).unwrap();
    let (a, b) = (
        rk2.verify.as_ref().unwrap().l1,
        lf.verify.as_ref().unwrap().l1,
    );
    // Measured at 400: L1 rho 0.0764 against 0.0769, p 5.45 against 5.49 (6539 and 5273 steps).
    assert!(
        b.rho < 1.05 * a.rho && b.p < 1.05 * a.p && b.u < 1.05 * a.u && b.v < 1.05 * a.v,
        "{a:?} -> {b:?}"
    );
    let calls = |r: &nebula::run::Report| {
        r.systems
            .iter()
            .find(|s| s.name == "density")
            .unwrap()
            .calls
    };
    // One evaluation per step (and the first) against two.
    assert_eq!(calls(&lf), lf.steps + 1);
    assert_eq!(calls(&rk2), 2 * rk2.steps + 1);
    conserves(&lf, 1e-3);
}

/// A shipped two-region tube with both lattices `k` times as coarse (`spacings` as shipped),
/// without snapshots.
fn coarser_tube(file: &str, spacings: [f64; 2], k: f64) -> nebula::run::Report {
    let s = common::shipped(
        file,
        &[
            &format!("regions.0.spacing={}", k * spacings[0]),
            &format!("regions.1.spacing={}", k * spacings[1]),
            "outputs.every=null",
        ],
    );
    run_scenario(s, &quiet(None)).unwrap()
}

/// The L1s of a tube at 4 and 2 times its spacing, with their runs.
fn tube_at_4_and_2(file: &str, spacings: [f64; 2]) -> [(L1, nebula::run::Report); 2] {
    [4.0, 2.0].map(|k| {
        let r = coarser_tube(file, spacings, k);
        (r.verify.as_ref().unwrap().l1, r)
    })
}

#[test]
fn the_2d_sod_tube_converges_with_the_leapfrog() {
    let [(c, coarse), (f, fine)] = tube_at_4_and_2("sod_2d.ron", [1.0 / 396.0, 1.0 / 140.0]);
    // Measured: rho 0.0191 -> 0.0142, p 0.0197 -> 0.0153 (2790 and 10 892 particles).
    assert!(c.rho < 0.021 && c.p < 0.022, "{c:?}");
    assert!(
        f.rho < 0.8 * c.rho && f.p < 0.85 * c.p && f.u < c.u,
        "{c:?} -> {f:?}"
    );
    for r in [&coarse, &fine] {
        conserves(r, 1e-4);
    }
}

#[test]
fn the_3d_sod_tube_converges_on_individual_time_steps() {
    // The shipped 3D tube runs the default integrator.
    let [(c, coarse), (f, fine)] = tube_at_4_and_2("sod_3d.ron", [1.0 / 64.0, 1.0 / 32.0]);
    assert_eq!((coarse.particles, fine.particles), (1152, 9216));
    // Measured: rho 0.0316 -> 0.0268, p 0.0477 -> 0.0364 (the full 73 728: 0.0258, 0.0327).
    assert!(c.rho < 0.035 && c.p < 0.053, "{c:?}");
    assert!(
        f.rho < 0.9 * c.rho && f.p < 0.85 * c.p && f.u < c.u,
        "{c:?} -> {f:?}"
    );
    // Individual time steps keep momentum to the bins' splitting only (CHANGELOG.md);
    // measured: energy 1.2e-4 and 6.8e-5, momentum 2.7e-6 and 6.6e-7.
    for r in [&coarse, &fine] {
        assert!(r.drift.energy < 3e-4, "energy drift {}", r.drift.energy);
        assert!(
            r.drift.momentum < 1e-5,
            "momentum drift {}",
            r.drift.momentum
        );
    }
}

#[test]
fn sod_matches_the_exact_solution() {
    let s = common::shipped("sod.ron", &["outputs.profile_plot=false"]);
    let r = run_scenario(s, &quiet(None)).unwrap();
    let l1 = r.verify.unwrap().l1;
    // Measured: 4.3e-3, 8.6e-3, 5.1e-3.
    assert!(l1.rho < 5e-3 && l1.v < 1e-2 && l1.p < 6e-3, "{l1:?}");
    assert!(r.drift.momentum < 1e-12);
}

#[test]
fn outputs_follow_the_contract() {
    let dir = common::scratch("outputs_contract");
    let s = common::shipped("sod.ron", &["end_time=0.1"]);
    let r = run_scenario(s.clone(), &quiet(Some(dir.clone()))).unwrap();
    // t = 0, 0.05 and the end time 0.1.
    assert_eq!(r.snapshots.len(), 3);
    let last = std::fs::read_to_string(dir.join("snapshots/snap_0002.csv")).unwrap();
    let mut lines = last.lines();
    assert_eq!(lines.next(), Some("id,x,vx,m,h,rho,p,u"));
    assert_eq!(lines.count(), r.particles);
    let diag = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    let mut rows = diag.lines();
    assert!(
        rows.next()
            .unwrap()
            .starts_with("t,dt,e_kin,e_int,e_pot,e_acc,e_rad,e_tot,px,lz")
    );
    let final_row = rows.last().unwrap();
    assert!(final_row.starts_with("0.1,"), "{final_row}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["steps"].as_u64(), Some(r.steps));
    assert_eq!(summary["particles"].as_u64(), Some(r.particles as u64));
    assert!(summary["verify"]["L1"]["rho"].as_f64().unwrap() > 0.0);
    assert!(summary["systems"]["density"]["calls"].as_u64().unwrap() > 0);
    let png = std::fs::read(dir.join("profiles.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // The resolved scenario is the one that ran, every setting included.
    let again = nebula::scenario::load(&dir.join("scenario.ron"), &[]).unwrap();
    assert_eq!(again, s);
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

/// The highest pressure near Toro 5's contact (x = 0.80 at t = 0.035) in a run's last snapshot.
fn contact_peak(dir: &std::path::Path) -> f64 {
    let rows: Vec<nebula::io::snapshot::Row<nebula::dim::DVec1>> =
        nebula::io::snapshot::read_csv(&dir.join("snapshots/snap_0001.csv")).unwrap();
    rows.iter()
        .filter(|r| (0.7..0.9).contains(&r.x.0))
        .map(|r| r.p)
        .fold(0.0, f64::max)
}

#[test]
fn conduction_removes_the_contact_pressure_blip_and_conserves_energy() {
    let mut peaks = Vec::new();
    let mut l1 = Vec::new();
    let velocity = Conductivity {
        alpha_u: 1.0,
        signal: ConductionSignal::Velocity,
    };
    for (name, conduction) in [("paper", None), ("conduction", Some(velocity))] {
        let dir = common::scratch(&format!("toro5_{name}"));
        let mut s = common::toro5(400, 0.035);
        s.hydro.conductivity = conduction;
        let r = run_scenario(s, &quiet(Some(dir.clone()))).unwrap();
        assert!(
            r.drift.momentum < 1e-12 && r.drift.energy < 1e-3,
            "{:?}",
            r.drift
        );
        peaks.push(contact_peak(&dir));
        l1.push(r.verify.unwrap().l1);
    }
    // p* = 1691.64; measured at 400 per unit length: peaks 2312 and 1877, L1 p 5.51 and 5.02,
    // energy drift 6.2e-5 and 4.8e-5.
    assert!(peaks[0] > 1.25 * 1691.64, "{peaks:?}");
    assert!(peaks[1] < 1.15 * 1691.64, "{peaks:?}");
    assert!(l1[1].p < 0.95 * l1[0].p, "{l1:?}");
}

#[test]
fn individual_time_steps_solve_toro5_near_the_global_steps_error() {
    let leapfrog = |block, limiter| Integrator::Leapfrog {
        courant: 0.3,
        acceleration: 0.25,
        energy: 0.3,
        min_dt: 1e-12,
        signal: CourantSignal::Pairwise,
        block,
        limiter,
    };
    let mut s = common::toro5(400, 0.035);
    s.integrator = leapfrog(false, 2);
    let global = run_scenario(s.clone(), &quiet(None)).unwrap();
    s.integrator = leapfrog(true, 2);
    let block = run_scenario(s.clone(), &quiet(None)).unwrap();
    s.integrator = leapfrog(true, 0);
    let shared = run_scenario(s, &quiet(None)).unwrap();
    let l1 = |r: &nebula::run::Report| r.verify.as_ref().unwrap().l1;
    let (a, b, c) = (l1(&global), l1(&block), l1(&shared));
    for run in [&block, &shared] {
        assert_eq!(run.end_time, 0.035);
        assert!(run.drift.energy < 1e-3, "energy drift {}", run.drift.energy);
        assert!(
            run.drift.momentum < 1e-3,
            "momentum drift {}",
            run.drift.momentum
        );
    }
    // Measured at 400 (13 080 global steps; 19 289 and 18 878 of the deepest bin):
    // limiter 2: L1 rho 0.0778 against 0.0731, p 6.72 against 5.43, energy drift 1.0e-4 against
    // 7.2e-6 (pairs across bins integrate their force with different quadratures: the star
    // state comes out hot); limiter 0: rho 0.0730, p 5.46, energy 1.2e-5, momentum 1.4e-5.
    assert!(b.rho < 1.35 * a.rho && b.p < 1.35 * a.p, "{a:?} -> {b:?}");
    assert!(c.rho < 1.02 * a.rho && c.p < 1.02 * a.p, "{a:?} -> {c:?}");
    assert!(c.p < 0.9 * b.p, "{b:?} -> {c:?}");
    assert!(
        shared.drift.energy < 5e-5,
        "energy drift {}",
        shared.drift.energy
    );
}

#[test]
fn the_cullen_dehnen_switch_works_under_individual_time_steps() {
    let leapfrog = |block| Integrator::Leapfrog {
        courant: 0.6,
        acceleration: 0.25,
        energy: 0.3,
        min_dt: 1e-12,
        signal: CourantSignal::Pairwise,
        block,
        limiter: 2,
    };
    let mut s = common::toro5(400, 0.035);
    s.hydro.viscosity.switch = SwitchKind::CullenDehnen {
        alpha_min: 0.0,
        decay: 0.1,
        balsara: false,
    };
    s.integrator = leapfrog(false);
    let global = run_scenario(s.clone(), &quiet(None)).unwrap();
    s.integrator = leapfrog(true);
    let block = run_scenario(s, &quiet(None)).unwrap();
    let l1 = |r: &nebula::run::Report| r.verify.as_ref().unwrap().l1;
    let (a, b) = (l1(&global), l1(&block));
    // Measured at 400: L1 rho 0.0907 against 0.1008, p 7.71 against 7.47, for 1.21e6 particle
    // updates against 7.66e6. Each switch moves at the end of its particle's own steps.
    assert!(b.rho < 1.05 * a.rho && b.p < 1.1 * a.p, "{a:?} -> {b:?}");
    assert!(block.particle_updates() < global.particle_updates() / 4);
    assert!(
        block.drift.energy < 1e-3,
        "energy drift {}",
        block.drift.energy
    );
}

/// The Sod tube with the gas law `eos` (of the density alone): its report and its L1 errors
/// in `rho` and `v` against the exact isothermal solution at `c_s = 1` over `0 <= x <= 1`.
fn sod_against_the_isothermal_solution(
    eos: &str,
    sets: &[&str],
) -> (nebula::run::Report, f64, f64) {
    use nebula::exact::isothermal::{IsothermalRiemann, State};
    let eos = format!("eos=Some({eos})");
    let mut all = vec![
        eos.as_str(),
        "outputs.profile_plot=false",
        "outputs.every=null",
    ];
    all.extend(sets);
    let s = common::shipped("sod.ron", &all);
    let mut sim = nebula::run::Simulation::<nebula::dim::DVec1>::new(s, Vec::new()).unwrap();
    let r = sim.run(&quiet(None)).unwrap();
    assert!(r.drift.momentum < 1e-12, "{:?}", r.drift);
    let exact = IsothermalRiemann::new(
        State {
            density: 1.0,
            velocity: 0.0,
        },
        State {
            density: 0.125,
            velocity: 0.0,
        },
        1.0,
    );
    let (mut l1_rho, mut l1_v, mut n) = (0.0, 0.0, 0);
    for row in sim.rows() {
        let x = row.x.0;
        if (0.0..=1.0).contains(&x) {
            let e = exact.at(x, 0.5, r.end_time);
            l1_rho += (row.rho - e.density).abs();
            l1_v += (row.v.0 - e.velocity).abs();
            n += 1;
        }
        // No energy equation: u is where it started.
        let u0 = if row.id < 400 { 2.5 } else { 2.0 };
        assert!((row.u - u0).abs() < 1e-12, "u = {} at {x}", row.u);
    }
    let (l1_rho, l1_v) = (l1_rho / n as f64, l1_v / n as f64);
    eprintln!("{eos}: L1 rho {l1_rho:.3e}, v {l1_v:.3e} over {n} particles");
    (r, l1_rho, l1_v)
}

#[test]
fn the_isothermal_sod_tube_matches_the_exact_isothermal_solution() {
    let (r, l1_rho, l1_v) = sod_against_the_isothermal_solution("Isothermal(c_s: 1.0)", &[]);
    // Measured: 5.97e-3 and 1.24e-2 (the ideal-gas tube: 4.3e-3 and 8.6e-3).
    assert!(
        l1_rho < 7.5e-3 && l1_v < 1.6e-2,
        "L1 rho {l1_rho}, v {l1_v}"
    );
    // `verify: Riemann` measures the same against the same solution.
    let v = r.verify.expect("verify solves the isothermal tube");
    assert_eq!(v.solution, "exact isothermal Riemann solution");
    assert!(
        (v.l1.rho - l1_rho).abs() < 1e-15 && (v.l1.v - l1_v).abs() < 1e-15,
        "{v:?}"
    );
}

#[test]
fn a_barotropic_tube_far_below_rho_crit_is_the_isothermal_tube() {
    // p = c_s^2 rho [1 + (rho / rho_crit)^0.4]: at rho <= 1 the stiff term is at most 1e-4 of
    // the pressure. `verify` has no barotropic solution, so it is off.
    let law = "Barotropic(c_s: 1.0, rho_crit: 1e10)";
    let (r, l1_rho, l1_v) = sod_against_the_isothermal_solution(law, &["verify=null"]);
    let (_, iso_rho, iso_v) = sod_against_the_isothermal_solution("Isothermal(c_s: 1.0)", &[]);
    assert!(r.verify.is_none());
    assert!(
        (l1_rho - iso_rho).abs() < 0.01 * iso_rho && (l1_v - iso_v).abs() < 0.01 * iso_v,
        "barotropic L1 rho {l1_rho}, v {l1_v}; isothermal {iso_rho}, {iso_v}"
    );
}

#[test]
fn a_gas_without_an_energy_equation_refuses_what_changes_u() {
    let e = nebula::scenario::parse(
        std::path::Path::new("iso.ron"),
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sod.ron"),
        )
        .unwrap(),
        &[
            "eos=Some(Polytropic(k: -1.0, gamma: 2.0))".into(),
            "hydro.conductivity=Some((alpha_u: 1.0, signal: Velocity))".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    for expect in [
        "k must be > 0",
        "conduction diffuses u",
        "verify's exact solutions",
    ] {
        assert!(e.contains(expect), "`{expect}` not in {e}");
    }
}
