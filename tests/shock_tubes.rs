//! The shock-tube scenarios end to end at small particle counts.

mod common;

use common::quiet;
use nebula::run::run_scenario;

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
        assert!(
            r.drift.momentum < 1e-12,
            "momentum drift {}",
            r.drift.momentum
        );
        assert!(r.drift.energy < 1e-3, "energy drift {}", r.drift.energy);
        assert_eq!(r.drift.mass, 0.0);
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
