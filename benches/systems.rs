//! One derivative evaluation (tree rebuild, neighbours, density, EOS, switch, forces) on the
//! paper's 1D start state and on a uniform 2D periodic box, and with self-gravity on the
//! start of the paper's Fig. 4 disk at 100 particles across (7860 particles).
//!
//! `cargo bench --bench systems`

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec2;
use nebula::dim::DVec1;
use nebula::run::Simulation;
use nebula::scenario;
use std::path::Path;

fn load(name: &str, sets: &[String]) -> scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    scenario::load(&path, sets).expect("a shipped scenario")
}

fn derivatives(c: &mut Criterion) {
    let mut group = c.benchmark_group("derivatives");
    group.sample_size(20);

    let mut toro = Simulation::<DVec1>::new(load("toro5_3200.ron", &[]), Vec::new()).unwrap();
    toro.evaluate();
    group.bench_function("toro5_3200_1d_9276", |b| b.iter(|| toro.evaluate()));

    let box_2d = r#"Scenario(
        name: "box", dimension: 2, end_time: 1.0,
        regions: [(shape: Box(min: [0.0, 0.0], max: [1.0, 1.0]), spacing: 0.005,
                   state: (density: 1.0, velocity: [0.0, 0.0], pressure: 1.0))],
        boundaries: (x: Periodic(min: 0.0, max: 1.0), y: Periodic(min: 0.0, max: 1.0)),
    )"#;
    let s = scenario::parse(Path::new("box.ron"), box_2d, &[]).unwrap();
    let mut plane = Simulation::<DVec2>::new(s, Vec::new()).unwrap();
    plane.evaluate();
    group.bench_function("periodic_box_2d_40000", |b| b.iter(|| plane.evaluate()));

    let disk = load("disk_collapse.ron", &["regions.0.spacing=0.02".to_string()]);
    let mut disk = Simulation::<DVec2>::new(disk, Vec::new()).unwrap();
    disk.evaluate();
    group.bench_function("disk_collapse_gravity_2d_7855", |b| {
        b.iter(|| disk.evaluate())
    });
    group.finish();
}

criterion_group!(benches, derivatives);
criterion_main!(benches);
