//! The paper's Figs. 2 and 3 at 50 x 50 particles: expansion into vacuum, the three initial
//! arrangements, HDF5 snapshots and maps.

use crate::common;

use nebula::run::{ProgressMode, RunOptions, run_scenario};

fn small(name: &str, out: Option<std::path::PathBuf>) -> nebula::run::Report {
    let s = common::shipped(
        name,
        &[
            "regions.0.spacing=0.02",
            "verify.bins=65",
            "outputs.maps=[]",
            "outputs.format=Csv",
        ],
    );
    run_scenario(
        s,
        &RunOptions {
            out,
            progress: ProgressMode::Quiet,
            max_steps: None,
            interrupt: None,
        },
    )
    .unwrap()
}

#[test]
fn expansion_into_vacuum_at_50_by_50() {
    let reports: Vec<_> = [
        "vacuum_rows.ron",
        "vacuum_staggered.ron",
        "vacuum_staggered_random.ron",
    ]
    .iter()
    .map(|name| small(name, None))
    .collect();
    for r in &reports {
        assert_eq!(r.particles, 2500);
        let v = r.verify.as_ref().unwrap();
        let head = v.head.unwrap();
        // At 50 x 50 the kernel (2h = 0.048) smooths the head's kink: measured 0.369-0.375
        // against 0.4155 where the exact density is 1% down.
        assert!(
            (head.measured - head.exact).abs() < 0.05,
            "{}: {head:?}",
            r.name
        );
        assert!(v.l1.rho < 0.03, "{}: {:?}", r.name, v.l1);
        assert!(
            r.drift.mass == 0.0 && r.drift.energy < 1e-3,
            "{}: {:?}",
            r.name,
            r.drift
        );
    }
    let spread: Vec<f64> = reports
        .iter()
        .map(|r| r.verify.as_ref().unwrap().y_spread.unwrap())
        .collect();
    let l1: Vec<f64> = reports
        .iter()
        .map(|r| r.verify.as_ref().unwrap().l1.rho)
        .collect();
    // Rows are the worst arrangement on both counts (measured: spread 0.89% / 0.36% / 0.64%,
    // L1 0.027 / 0.0096 / 0.011); the staggered ones keep the flow one-dimensional to < 1%.
    assert!(spread[0] > spread[1] && spread[0] > spread[2], "{spread:?}");
    assert!(l1[0] > 2.0 * l1[1] && l1[0] > 2.0 * l1[2], "{l1:?}");
    assert!(spread[1] < 0.01 && spread[2] < 0.01, "{spread:?}");
}

#[test]
fn hdf5_snapshots_hold_every_field_in_swift_layout() {
    let dir = common::scratch("vacuum_hdf5");
    let s = common::shipped(
        "vacuum_staggered_random.ron",
        &[
            "regions.0.spacing=0.05",
            "end_time=0.05",
            "outputs.every=null",
            "verify.bins=20",
        ],
    );
    let r = run_scenario(
        s,
        &RunOptions {
            out: Some(dir.clone()),
            progress: ProgressMode::Quiet,
            max_steps: None,
            interrupt: None,
        },
    )
    .unwrap();
    let csv = nebula::io::snapshot::read_csv::<glam::DVec2>(&dir.join("snapshots/snap_0001.csv"))
        .unwrap();
    let file = hdf5_pure::File::open(dir.join("snapshots/snap_0001.hdf5")).unwrap();
    let n = r.particles;
    let header = file.group("Header").unwrap().attrs().unwrap();
    let triple = |name: &str| match header.get(name) {
        Some(hdf5_pure::AttrValue::F64Array(v)) => [v[0], v[1], v[2]],
        other => panic!("{name}: {other:?}"),
    };
    let (size, shift) = (triple("BoxSize"), triple("Shift"));
    assert!(header.contains_key("Time"));
    // y is periodic on [0, 1): the box is the period; x (a wall at 0, gas streaming out) spans
    // the wall and every particle with 1% to spare.
    assert_eq!((size[1], shift[1]), (1.0, 0.0));
    let x_max = csv.iter().map(|r| r.x.x).fold(0.0, f64::max);
    assert!((size[0] - 1.02 * x_max).abs() < 1e-12 && (shift[0] - 0.01 * x_max).abs() < 1e-12);
    let coords = file.dataset("PartType0/Coordinates").unwrap();
    assert_eq!(coords.shape().unwrap(), vec![n as u64, 3]);
    let x = coords.read_f64().unwrap();
    let ids = file
        .dataset("PartType0/ParticleIDs")
        .unwrap()
        .read_u64()
        .unwrap();
    let rho = file
        .dataset("PartType0/Densities")
        .unwrap()
        .read_f64()
        .unwrap();
    let h = file
        .dataset("PartType0/SmoothingLengths")
        .unwrap()
        .read_f64()
        .unwrap();
    for (k, row) in csv.iter().enumerate() {
        assert_eq!(ids[k], row.id);
        assert_eq!(
            (x[3 * k], x[3 * k + 1], x[3 * k + 2]),
            (row.x.x + shift[0], row.x.y + shift[1], 0.0)
        );
        for a in 0..2 {
            assert!(
                (0.0..size[a]).contains(&x[3 * k + a]),
                "{k}: outside the box"
            );
        }
        assert_eq!(rho[k], row.rho);
        // SWIFT's convention: the kernel reaches gamma_K times SmoothingLengths, i.e. 2h.
        let gamma = nebula::kernel::KernelKind::CubicSpline.gamma(2);
        assert!((h[k] * gamma - 2.0 * row.h).abs() < 1e-12 * row.h);
    }
    for name in ["Velocities", "Masses", "InternalEnergies", "Pressures"] {
        let ds = file.dataset(&format!("PartType0/{name}")).unwrap();
        assert_eq!(ds.shape().unwrap()[0], n as u64, "{name}");
        assert!(ds.attrs().unwrap().contains_key("U_L exponent"), "{name}");
    }
    for group in ["Units", "Cosmology", "Parameters", "HydroScheme"] {
        assert!(file.group(group).is_ok(), "{group}");
    }
}

#[test]
fn maps_are_drawn_at_every_snapshot() {
    let dir = common::scratch("vacuum_maps");
    let s = common::shipped(
        "vacuum_staggered.ron",
        &[
            "regions.0.spacing=0.05",
            "end_time=0.02",
            "outputs.every=null",
            "verify.bins=20",
        ],
    );
    run_scenario(
        s,
        &RunOptions {
            out: Some(dir.clone()),
            progress: ProgressMode::Quiet,
            max_steps: None,
            interrupt: None,
        },
    )
    .unwrap();
    for name in [
        "map_0000.png",
        "particles_0000.png",
        "map_0001.png",
        "particles_0001.png",
    ] {
        let png = std::fs::read(dir.join("maps").join(name)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{name}");
    }
}
