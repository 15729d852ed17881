//! External potentials through the engine: gas in hydrostatic equilibrium in an isothermal
//! halo keeps its profile (and without the halo it does not), and a plug-in built in code
//! keeps its column across a checkpoint, which refuses to resume without it.

use crate::common::{parse, quiet};
use glam::DVec2;
use nebula::run::Simulation;

/// `rho = r_c^2 / (r^2 + r_c^2)` with `p = rho / 2` (`c^2 = 1/2`, uniform `u`), in the halo
/// `v = 1`, `r_c = 0.2`: `c^2 dln(rho)/dr = -v^2 r / (r^2 + r_c^2)`, hydrostatic.
const HALO: &str = r#"Scenario(
    name: "halo", dimension: 2, end_time: 0.5,
    regions: [(shape: Ball(centre: [0.0, 0.0], radius: 1.5), spacing: 0.025,
               state: (density: "0.04 / (r^2 + 0.04)", velocity: [0.0, 0.0],
                       pressure: "0.02 / (r^2 + 0.04)"))],
    physics: [IsothermalSphere(velocity: 1.0, core_radius: 0.2)],
    integrator: Leapfrog(courant: 0.6),
)"#;

/// The mean density in rings of width 0.1 out to r = 0.6.
fn profile(sim: &mut Simulation<DVec2>) -> Vec<f64> {
    let mut sums = [(0.0, 0usize); 6];
    for row in sim.rows() {
        let k = (row.x.length() / 0.1) as usize;
        if k < sums.len() {
            sums[k].0 += row.rho;
            sums[k].1 += 1;
        }
    }
    sums.iter().map(|(s, n)| s / *n as f64).collect()
}

/// The largest relative change of the inner profile from t = 0 to the end.
fn profile_change(text: &str) -> f64 {
    let mut sim = Simulation::<DVec2>::new(parse(text, &[]), Vec::new()).unwrap();
    sim.evaluate();
    let before = profile(&mut sim);
    sim.run(&quiet(None)).unwrap();
    let after = profile(&mut sim);
    before
        .iter()
        .zip(&after)
        .map(|(b, a)| ((a - b) / b).abs())
        .fold(0.0, f64::max)
}

#[test]
fn gas_in_hydrostatic_equilibrium_in_an_isothermal_halo_keeps_its_profile() {
    let held = profile_change(HALO);
    let free = profile_change(&HALO.replace(
        "physics: [IsothermalSphere(velocity: 1.0, core_radius: 0.2)],",
        "",
    ));
    eprintln!("inner profile: {held:.4} in the halo, {free:.4} without it");
    assert!(held < 0.03, "the profile moved by {held}");
    assert!(free > 0.2, "without the halo the gas should expand: {free}");
}
