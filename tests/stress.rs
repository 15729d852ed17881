//! The numerical-stability stress suite at CI sizes (the cases are in `stress/cases.rs`; the
//! same cases at full size: `full_size`, run by `benches/stress.sh`). Each must end as
//! expected, with no non-finite value, positive densities and energies, and every figure
//! within its bound.

mod cases;

use cases::{CASES, Size};

fn case(name: &str) {
    let (_, run) = CASES
        .iter()
        .find(|(n, _)| *n == name)
        .expect("a case of that name");
    let outcome = run(Size::Ci);
    println!("{}\n{}", cases::TABLE_HEADER, outcome.row());
    let failures = outcome.failures();
    assert!(failures.is_empty(), "{name}: {}", failures.join("; "));
}

/// Every case (or those named, space-separated, in `NEBULA_STRESS_CASES`) at full size,
/// printed as a Markdown table; fails if any case does.
#[test]
#[ignore = "minutes per case: run by benches/stress.sh"]
fn full_size() {
    let chosen = std::env::var("NEBULA_STRESS_CASES").unwrap_or_default();
    let chosen: Vec<&str> = chosen.split_whitespace().collect();
    if let Some(unknown) = chosen.iter().find(|c| !CASES.iter().any(|(n, _)| n == *c)) {
        panic!("no stress case `{unknown}`");
    }
    println!("{}", cases::TABLE_HEADER);
    let mut failures = Vec::new();
    for (name, run) in CASES {
        if chosen.is_empty() || chosen.contains(name) {
            let outcome = run(Size::Full);
            println!("{}", outcome.row());
            failures.extend(
                outcome
                    .failures()
                    .into_iter()
                    .map(|f| format!("{name}: {f}")),
            );
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

macro_rules! stress_tests {
    ($($name:ident),* $(,)?) => {
        $(#[test] fn $name() { case(stringify!($name)); })*

        #[test]
        fn every_case_has_a_test() {
            let tested = [$(stringify!($name)),*];
            for (name, _) in CASES {
                assert!(tested.contains(name), "{name} has no test");
            }
        }
    };
}

stress_tests!(
    toro1,
    toro2,
    toro3,
    toro4,
    toro5,
    mach_shock,
    vacuum_123,
    colliding_slabs,
    sedov_2d,
    sedov_2d_e1000,
    sedov_3d,
    noh_2d,
    random_velocities,
    wall_flow,
    cold_collapse,
    plummer,
);
