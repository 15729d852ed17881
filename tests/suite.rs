//! The integration tests, built as one binary so that the engine is compiled for them once:
//! `cargo test --release --test suite` runs them all, `... --test suite fuzz::` one file's.

mod checkpoint;
mod cli;
mod common;
mod cooling;
mod engine;
mod fuzz;
mod gravity;
mod layers;
mod manifest;
mod potentials;
#[cfg(feature = "mpi")]
mod ranks;
mod shock_tubes;
mod stress;
mod vacuum;

/// A file under `tests/` that no `mod` line names would silently never build or run.
#[test]
fn every_test_file_is_a_module_of_the_suite() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let suite = std::fs::read_to_string(dir.join("suite.rs")).unwrap();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
        let module = path.extension().is_some_and(|e| e == "rs") || path.join("mod.rs").exists();
        if module && stem != "suite" {
            assert!(
                suite.contains(&format!("mod {stem};")),
                "tests/{stem} is not a module of tests/suite.rs: add `mod {stem};`"
            );
        }
    }
}
