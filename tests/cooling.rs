//! The cooling plug-in on its shipped scenario: exponential cooling of gas at rest follows
//! `u0 exp(-t / tau)` at every output, and the energy it radiates closes the budget.

use crate::common;

use nebula::io::snapshot::read_csv;
use nebula::run::run_scenario;

#[test]
fn uniform_gas_cools_on_the_exact_curve() {
    cools_on_the_exact_curve("cooling", &[]);
}

#[test]
fn uniform_gas_cools_on_the_exact_curve_under_individual_time_steps() {
    // The cooling limit (a tenth of the cooling time) sets the bins.
    cools_on_the_exact_curve(
        "cooling_block",
        &[
            "integrator=Leapfrog(block: true)",
            "physics=[Cooling(lambda: 2.0, timestep: Some(0.1))]",
        ],
    );
}

fn cools_on_the_exact_curve(name: &str, extra: &[&str]) {
    let dir = common::scratch(name);
    // 20 x 20 particles, the shipped tau = 1 / lambda = 0.5, u0 = 1 / ((5/3 - 1) 1) = 1.5.
    let mut sets = vec!["regions.0.spacing=0.05"];
    sets.extend_from_slice(extra);
    let s = common::shipped("cooling.ron", &sets);
    let times = s.output_times();
    let report = run_scenario(s, &common::quiet(Some(dir.clone()))).unwrap();
    assert_eq!(report.plugins, vec!["cooling"]);
    assert_eq!(report.snapshots.len(), times.len() + 1);
    let mut worst: f64 = 0.0;
    for (k, t) in std::iter::once(0.0).chain(times).enumerate() {
        let path = dir.join(format!("snapshots/snap_{k:04}.csv"));
        let rows = read_csv::<glam::DVec2>(&path).unwrap();
        assert_eq!(rows.len(), 400);
        let exact = 1.5 * (-t / 0.5f64).exp();
        for r in &rows {
            worst = worst.max((r.u / exact - 1.0).abs());
        }
    }
    assert!(worst < 1e-6, "worst relative error of u: {worst:e}");
    // u fell by e^-4: the radiated energy is logged and the total stays put.
    assert!(
        report.drift.energy < 1e-9,
        "energy drift {}",
        report.drift.energy
    );
    let log = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
    let last: Vec<f64> = log
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    let (e_int, e_rad) = (last[3], last[6]);
    assert!((e_int - 1.5 * (-4f64).exp()).abs() < 1e-6 * e_int);
    assert!((e_int + e_rad - 1.5).abs() < 1e-9);
}
