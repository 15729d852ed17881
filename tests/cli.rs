//! The `nebula` command on good and bad input: bad input gets a clear message naming the
//! file, the place and the problem, and a non-zero exit, never a panic.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const GOOD: &str = r#"Scenario(
    name: "tiny",
    dimension: 1,
    end_time: 0.01,
    regions: [
        (shape: Box(min: [0.0], max: [0.5]), spacing: 0.01,
         state: (density: 1.0, velocity: [0.0], pressure: 1.0)),
        (shape: Box(min: [0.5], max: [1.0]), spacing: 0.02,
         state: (density: 0.5, velocity: [0.0], pressure: 0.5)),
    ],
)
"#;

fn nebula(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nebula"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Run `nebula` with `args`, which must succeed; its standard output.
fn succeeds(args: &[&str]) -> String {
    let out = nebula(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The command's error text, after checking that it exits with status 2 (a refused input).
fn refused_with_usage(args: &[&str]) -> String {
    let out = nebula(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    err
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Run `check` and `run` on a bad file; both must fail cleanly with `expect` in the message.
fn refused(name: &str, text: &str, expect: &[&str]) {
    let dir = common::scratch(&format!("cli_{name}"));
    let file = write(&dir, &format!("{name}.ron"), text);
    let out_dir = dir.join("out");
    for args in [
        vec!["check", file.to_str().unwrap()],
        vec![
            "run",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ],
    ] {
        let out = nebula(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(
            err.contains(&format!("{name}.ron:")),
            "{name}: no file in {err}"
        );
        for e in expect {
            assert!(err.contains(e), "{name}: `{e}` not in {err}");
        }
    }
    assert!(!out_dir.exists(), "{name}: a refused run wrote output");
}

#[test]
fn a_name_too_long_for_a_file_name_is_refused_at_its_place() {
    let name = "a".repeat(300);
    refused(
        "long_name",
        &format!(
            "Scenario(\n    name: \"{name}\",\n    dimension: 1, end_time: 0.1,\n    regions: [(shape: Box(min: [0.0], max: [1.0]), spacing: 0.1,\n               state: (density: 1.0, velocity: [0.0], pressure: 1.0))])"
        ),
        &["long_name.ron:2:11", "name is 300 bytes long, at most 255"],
    );
}

#[test]
fn syntax_error() {
    refused(
        "syntax",
        &GOOD.replace("end_time: 0.01,", "end_time: 0.01"),
        &[":5:"],
    );
}

#[test]
fn unknown_key() {
    refused(
        "unknown",
        &GOOD.replace("spacing: 0.02", "spaceing: 0.02"),
        &[":8:", "spaceing"],
    );
}

#[test]
fn negative_density() {
    refused(
        "negative",
        &GOOD.replace("density: 0.5", "density: -0.5"),
        &[":9:27:", "regions[1].state.density", "must be > 0"],
    );
}

#[test]
fn gamma_at_most_one() {
    refused(
        "gamma",
        &GOOD.replace("dimension: 1,", "dimension: 1,\n    gamma: 1.0,"),
        &[":4:12:", "gamma must be > 1"],
    );
}

#[test]
fn empty_region() {
    refused(
        "empty",
        &GOOD.replace("min: [0.5], max: [1.0]", "min: [0.5], max: [0.505]"),
        &[":8:", "regions[1].shape", "empty region"],
    );
}

#[test]
fn integrator_settings_are_checked() {
    let with = |rest: &str| GOOD.replace("    ],\n)", &format!("    ],\n{rest}\n)"));
    refused(
        "leapfrog_bounds",
        &with("    integrator: Leapfrog(courant: 1.5, energy: 1.0),"),
        &["courant must be <= 1", "energy must be < 1"],
    );
    refused(
        "block_switch",
        &with(
            "    integrator: Leapfrog(block: true),\n    hydro: (viscosity: (switch: MorrisMonaghan(alpha_min: 0.1))),",
        ),
        &["integrator.block", "Morris-Monaghan switch", "CullenDehnen"],
    );
    refused(
        "leapfrog_signal",
        &with("    integrator: Leapfrog(signal: Fastest),"),
        &[
            "Unexpected variant named `Fastest`",
            "`Viscous` or `Pairwise`",
        ],
    );
}

#[test]
fn gravity_settings_are_checked() {
    let with = |gravity: &str| {
        GOOD.replace(
            "    ],\n)",
            &format!("    ],\n    boundaries: (x: Periodic(min: 0.0, max: 1.0)),\n    gravity: Some({gravity}),\n)"),
        )
    };
    refused(
        "gravity_periodic",
        &with("()"),
        &["gravity", "periodic (no Ewald sums)"],
    );
    refused(
        "gravity_theta",
        &with("(opening: Geometric(theta: 1.5))"),
        &["gravity.opening", "theta must be in [0, 1], got 1.5"],
    );
    refused(
        "gravity_fmm",
        &with("(opening: Fmm(alpha: 0.0, theta: 1.0))"),
        &[
            "gravity.opening",
            "alpha must be > 0",
            "theta must be in (0, 1), got 1",
        ],
    );
    refused(
        "point_mass",
        &with("(point_masses: [(mass: -1.0, position: [0.5, 0.5], softening: 0.0)])"),
        &[
            "gravity.point_masses[0].mass",
            "mass must be > 0",
            "position needs 1 entries",
            "softening must be > 0",
        ],
    );
}

#[test]
fn plugins_are_checked() {
    let with =
        |physics: &str| GOOD.replace("    ],\n)", &format!("    ],\n    physics: {physics},\n)"));
    refused(
        "plugin_unknown",
        &with("[Heating(rate: 1.0)]"),
        &[
            ":11:15:",
            "Unexpected variant named `Heating` in enum `Physics`",
        ],
    );
    refused(
        "plugin_twice",
        &with("[Cooling(lambda: 1.0), Cooling(lambda: 2.0)]"),
        &["physics[1]", "Cooling is given twice (first as physics[0])"],
    );
    refused(
        "plugin_settings",
        &with("[Cooling(lambda: 0.0, u_min: -1.0, timestep: Some(3.0))]"),
        &[
            ":11:31: physics[0].lambda: lambda must be > 0, got 0",
            "physics[0].u_min: u_min must be >= 0",
            "physics[0].timestep: timestep must be in (0, 1], got 3",
        ],
    );
    refused(
        "plugin_field",
        &with("[Cooling(lambda: 1.0, tau: 2.0)]"),
        &["Unexpected field named `tau` in `Cooling`"],
    );
}

#[test]
fn end_time_and_missing_value() {
    refused(
        "end",
        &GOOD.replace("end_time: 0.01", "end_time: -1.0"),
        &["end_time must be > 0"],
    );
    refused(
        "missing",
        &GOOD.replace("    end_time: 0.01,\n", ""),
        &["end_time"],
    );
}

#[test]
fn bad_override() {
    let dir = common::scratch("cli_override");
    let file = write(&dir, "good.ron", GOOD);
    let out = nebula(&["check", file.to_str().unwrap(), "--set", "hydro.etta=2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("unknown field `etta`"), "{err}");
}

#[test]
fn sizes_and_counts_are_bounded_before_any_work() {
    check_refuses(&[
        (
            "vacuum_rows.ron",
            &["regions.0.shape.Box.max=[1e308,1]"],
            "a region is too large for its spacing",
        ),
        (
            "vacuum_rows.ron",
            &["regions.0.spacing=1e-4"],
            "about 1.000e8 particles: at most 67108864",
        ),
        (
            "sod.ron",
            &["end_time=1e9"],
            "asks for 2.000e10 snapshots: at most 100000",
        ),
        (
            "vacuum_rows.ron",
            &["outputs.every=1e-15"],
            "asks for 5.000e14 snapshots",
        ),
        (
            "vacuum_staggered_random.ron",
            &["verify.VacuumFan.bins=100000000000"],
            "verify.bins: bins must be in 1..=1000000",
        ),
        (
            "sedov_2d.ron",
            &["verify.Sedov.bins=0"],
            "verify.bins: bins must be in 1..=1000000",
        ),
        (
            "sedov_2d.ron",
            &["verify.Sedov.centre=[0.0]"],
            "verify.centre: centre must be 2 finite coordinates, got 1",
        ),
        (
            "disk_collapse.ron",
            &["measure.1.Isotropy.rings=4000000000"],
            "rings x sectors at most 1000000",
        ),
        (
            "spirals.ron",
            &["measure.0.Modes.m_max=4000000000"],
            "m_max must be in 1..=1000",
        ),
    ]);
}

#[test]
fn names_ranges_and_placements_are_checked_before_any_work() {
    check_refuses(&[
        (
            "sod.ron",
            &["name=\"../../escape\""],
            "it names the output folder",
        ),
        ("sod.ron", &["name=\".hidden\""], "not starting with '.'"),
        ("sod.ron", &["hydro.eta=0.6"], "eta must be in [0.8, 3]"),
        (
            "vacuum_staggered_random.ron",
            &["regions.0.lattice.StaggeredRandom.fraction=1e308"],
            "fraction must be in [0, 1] (of a spacing), got 1e308",
        ),
        (
            "vacuum_rows.ron",
            &["regions.0.shape.Box.max=[1,2]"],
            "spans [0, 2] along y, outside its periodic box [0, 1]",
        ),
        (
            "vacuum_rows.ron",
            &["regions.0.shape.Box.min=[-0.5,0]"],
            "outside its walls [0, open]",
        ),
        (
            "sod.ron",
            &["regions.1.shape.Box.min=[0.4]"],
            "regions[1].shape: overlaps regions[0]",
        ),
        (
            "vacuum_rows.ron",
            &["integrator.Rk2.energy=1"],
            "energy must be < 1",
        ),
        ("vacuum_rows.ron", &["hydro.u_min=-1"], "u_min must be > 0"),
    ]);
}

/// `nebula check` of each shipped scenario with its `--set`s fails with the file's name and
/// the expected message.
fn check_refuses(cases: &[(&str, &[&str], &str)]) {
    for (file, sets, expect) in cases.iter().copied() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(file);
        let mut args = vec!["check".to_string(), path.to_string_lossy().to_string()];
        for set in sets {
            args.extend(["--set".to_string(), set.to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = nebula(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{file} {sets:?}: {err}");
        assert!(
            err.contains(expect),
            "{file} {sets:?}: `{expect}` not in {err}"
        );
        assert!(
            err.contains(&format!("{file}:")),
            "{file}: no place in {err}"
        );
    }
}

#[test]
fn a_superposed_overlap_passes_and_the_command_line_bounds_hold() {
    let sod = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sod.ron");
    let sod = sod.to_str().unwrap();
    let superposed = [
        "check",
        sod,
        "--set",
        "regions.1.shape.Box.min=[0.4]",
        "--set",
        "regions.1.superpose=true",
    ];
    assert_eq!(nebula(&superposed).status.code(), Some(0));
    let out = nebula(&["check", sod, "--max-particles", "100"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("above 100 (--max-particles)"), "{err}");
    let out = nebula(&["run", "scenarios/sod.ron", "--threads", "99999999999"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 1..=1024"));
}

#[test]
fn unknown_fields_in_variants_bad_bytes_and_underflowing_masses_are_refused() {
    refused(
        "variant_field",
        &GOOD.replace(
            "    ],\n)",
            "    ],\n    integrator: Rk2(courant: 0.3, cournat: 5.0),\n)",
        ),
        &[":11:35:", "Unexpected field named `cournat` in `Rk2`"],
    );
    refused(
        "tiny_mass",
        &GOOD.replace("density: 1.0,", "density: 5e-324,"),
        &[
            "regions[0].state.density",
            "is not a normal positive number",
        ],
    );
    refused(
        "infinite_shape",
        &GOOD.replace("max: [0.5]", "max: [inf]"),
        &["regions[0].shape", "bounds must be finite"],
    );
    let dir = common::scratch("cli_bytes");
    let file = dir.join("bytes.ron");
    std::fs::write(&file, b"Scenario(\n  name: \"x\xff\",\n)").unwrap();
    let out = nebula(&["check", file.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("bytes.ron:2:11: the file is not UTF-8 text"),
        "{err}"
    );
}

#[test]
fn every_shipped_scenario_checks() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "ron") {
            let out = nebula(&["check", path.to_str().unwrap()]);
            assert!(
                out.status.success(),
                "{}: {}",
                path.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            n += 1;
        }
    }
    assert!(n >= 3);
}

#[test]
fn a_run_writes_its_outputs_and_prints_the_summary() {
    let dir = common::scratch("cli_run");
    let file = write(&dir, "good.ron", GOOD);
    let out_dir = dir.join("out");
    let out = nebula(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--threads",
        "1",
        "--set",
        "hydro.viscosity.alpha=0.8",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("tiny: completed") && text.contains("drift: energy"),
        "{text}"
    );
    assert!(
        text.contains("viscosity_switch") && text.contains("boundaries         skipped"),
        "{text}"
    );
    let resolved = std::fs::read_to_string(out_dir.join("scenario.ron")).unwrap();
    assert!(resolved.contains("alpha: 0.8"), "{resolved}");
    assert!(out_dir.join("snapshots/snap_0001.csv").exists());
    memory_is_accounted(&text, &out_dir);

    // The folder now holds a run: a second run into it is refused, nothing touched ...
    let again = |extra: &[&str]| {
        let mut args = vec![
            "run",
            file.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--quiet",
            "--set",
            "outputs.every=None",
        ];
        args.extend_from_slice(extra);
        nebula(&args)
    };
    let refused = again(&[]);
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(2), "{err}");
    assert!(err.contains("the output folder is not empty"), "{err}");
    assert!(!err.contains("  "), "{err}");
    assert!(out_dir.join("snapshots/snap_0001.csv").exists());
    // ... and with --overwrite the old outputs go first: no stale snapshot, nor a part of a
    // checkpoint taken on several ranks, stays beside the new.
    let stale = out_dir.join("snapshots/snap_0099.csv");
    std::fs::write(&stale, "id,x\n").unwrap();
    let part = out_dir.join("checkpoint.3.1");
    std::fs::write(&part, "part").unwrap();
    assert!(again(&["--overwrite"]).status.success());
    assert!(!stale.exists() && out_dir.join("snapshots/snap_0001.csv").exists());
    assert!(!part.exists());
    // A folder holding something a run does not write is never cleared.
    std::fs::write(out_dir.join("notes.txt"), "mine").unwrap();
    let kept = again(&["--overwrite"]);
    let err = String::from_utf8_lossy(&kept.stderr);
    assert_eq!(kept.status.code(), Some(2), "{err}");
    assert!(err.contains("`notes.txt` is not one"), "{err}");
    assert!(out_dir.join("notes.txt").exists());
}

/// The summary's memory: the structures the run holds at its end are live heap the
/// allocator counted, and the run of `GOOD` (the default leapfrog) holds no RK2 state.
fn memory_is_accounted(text: &str, out: &Path) {
    assert!(
        text.contains("memory, bytes per particle: accounted"),
        "{text}"
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&summary).unwrap();
    let memory = &json["memory"];
    let bytes = |v: &serde_json::Value| v.as_u64().unwrap();
    let parts = memory["structures"].as_array().unwrap();
    let part = |name: &str| {
        parts
            .iter()
            .find(|p| p["name"] == name)
            .map_or(0, |p| bytes(&p["bytes"]))
    };
    let accounted: u64 = parts.iter().map(|p| bytes(&p["bytes"])).sum();
    let (live, peak) = (
        bytes(&memory["heap_bytes"]),
        bytes(&memory["heap_peak_bytes"]),
    );
    assert!(
        0 < accounted && accounted <= live && live <= peak,
        "{memory}"
    );
    assert!(bytes(&memory["rss_peak_bytes"]) > 0, "{memory}");
    // A row in 1D: the 23 core columns, 208 bytes, with a pair of ticks each.
    let rows = bytes(&memory["rows"]);
    assert_eq!(rows, json["particles"].as_u64().unwrap());
    let capacity = bytes(&memory["capacity"]);
    assert!(capacity >= rows, "{memory}");
    assert_eq!(part("change ticks"), capacity * 8 * 23, "{memory}");
    assert_eq!(part("columns"), capacity * 208, "{memory}");
    assert!(part("neighbour lists") > 0 && part("tree") > 0, "{memory}");
    assert!(!memory["heap_peak_in"].as_str().unwrap().is_empty());
}

#[test]
fn set_takes_ron_values_and_switches_sections_on() {
    let sod = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/sod.ron");
    let sod = sod.to_str().unwrap();
    let spirals = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/spirals.ron");
    let ok = |args: &[&str], expect: &str| {
        let out = nebula(args);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains(expect), "{args:?}: {text}");
    };
    ok(
        &[
            "check",
            spirals.to_str().unwrap(),
            "--set",
            "gravity.opening=Relative(alpha: 0.0025)",
        ],
        "self-gravity",
    );
    ok(
        &["check", sod, "--set", "gravity=Some((constant: 1.0))"],
        "plug-ins: self-gravity",
    );
    ok(
        &["check", sod, "--set", "gravity.constant=2"],
        "plug-ins: self-gravity",
    );
    ok(
        &["check", sod, "--set", "outputs.every=Some(0.1)"],
        "2 output times",
    );
    ok(
        &["check", sod, "--set", r#"gravity={"constant": 1.0}"#],
        "plug-ins: self-gravity",
    );
    ok(
        &["check", sod, "--set", "hydro.viscosity.switch=None"],
        "ok",
    );
    let out = nebula(&["check", sod, "--set", "hydro.eta=inf"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("finite numbers only"));
}

/// A small vacuum fan's output folder in `dir`, with its t = 0.01 snapshot in CSV and HDF5.
fn vacuum_outputs(dir: &Path) -> PathBuf {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/vacuum_staggered.ron");
    let out_dir = dir.join("out");
    let run = nebula(&[
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--quiet",
        "--set",
        "regions.0.spacing=0.05",
        "--set",
        "end_time=0.01",
        "--set",
        "outputs.every=null",
        "--set",
        "outputs.maps=[]",
        "--set",
        "verify.bins=20",
        "--set",
        "outputs.format=Both",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out_dir
}

#[test]
fn render_draws_a_2d_snapshot_from_csv_and_hdf5_with_cuts() {
    let dir = common::scratch("cli_render");
    let out_dir = vacuum_outputs(&dir);
    let snap = out_dir.join("snapshots/snap_0001.csv");
    // The HDF5 snapshot draws the same map (its coordinates shifted back); without cuts the
    // picture is the map alone.
    let (from_csv, from_h5) = (dir.join("plain_csv.png"), dir.join("plain_h5.png"));
    let h5 = out_dir.join("snapshots/snap_0001.hdf5");
    for (input, png) in [(&snap, &from_csv), (&h5, &from_h5)] {
        succeeds(&[
            "render",
            input.to_str().unwrap(),
            "--out",
            png.to_str().unwrap(),
        ]);
    }
    let size = |p: &Path| {
        let b = std::fs::read(p).unwrap();
        let word = |k: usize| u32::from_be_bytes(b[k..k + 4].try_into().unwrap());
        (word(16), word(20))
    };
    assert_eq!(size(&from_csv), size(&from_h5));
    let (w, h) = size(&from_csv);
    assert!(w <= 800 && h <= 800, "{w} x {h}: room left for cuts");
    let png = dir.join("map.png");
    let ok = nebula(&[
        "render",
        snap.to_str().unwrap(),
        "--cut",
        "y=0.5",
        "--cut",
        "x=0.7",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
}

#[test]
fn render_refuses_bad_arguments_and_files() {
    let dir = common::scratch("cli_render_refusals");
    let snap = vacuum_outputs(&dir).join("snapshots/snap_0001.csv");
    let ics = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/swift_sod.hdf5");
    let err = refused_with_usage(&["render", ics.to_str().unwrap()]);
    assert!(
        err.contains("swift_sod.hdf5: the file is 1-dimensional"),
        "{err}"
    );
    for (args, expect) in [
        (vec!["--cut", "z=1"], "the axis is x or y"),
        (
            vec!["--field", "temperature"],
            "expected rho, p, u, vx or vy",
        ),
        (vec!["--window", "1,0,0,1"], "x0 < x1"),
        (
            vec!["--window=-1e308,1e308,0,1"],
            "expected finite x0,x1,y0,y1",
        ),
        (vec!["--cut", "y=NaN"], "`NaN` is not a finite number"),
        (vec!["--max", "0"], "--max 0: expected a number > 0"),
    ] {
        let mut all = vec!["render", snap.to_str().unwrap()];
        all.extend(args);
        let err = refused_with_usage(&all);
        assert!(err.contains(expect) && !err.contains("panicked"), "{err}");
    }
    let text = std::fs::read_to_string(&snap).unwrap();
    let cut = dir.join("cut.csv");
    std::fs::write(&cut, &text[..text.len() - 3]).unwrap();
    let err = refused_with_usage(&["render", cut.to_str().unwrap()]);
    assert!(
        err.contains("cut.csv:") && err.contains("cut short"),
        "{err}"
    );
    let missing = nebula(&["render", dir.join("nothing.csv").to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("nothing.csv"));
}

fn file_scenario(dir: &Path, name: &str, file: &str, end: f64) -> PathBuf {
    write(
        dir,
        &format!("{name}.ron"),
        &format!(
            r#"Scenario(
    name: "{name}",
    dimension: 1,
    gamma: 1.6666666666666667,
    end_time: {end},
    regions: [(shape: FromFile(path: "{file}"))],
    boundaries: (x: Periodic(min: 0.0, max: 2.0)),
    outputs: (format: Both),
)
"#
        ),
    )
}

#[test]
fn a_swift_layout_file_and_nebula_snapshots_are_initial_conditions() {
    let dir = common::scratch("cli_file_region");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/swift_sod.hdf5");
    std::fs::copy(&fixture, dir.join("swift_sod.hdf5")).unwrap();
    // The relative path is taken from the scenario's folder, not the working directory.
    let first = file_scenario(&dir, "from_swift", "swift_sod.hdf5", 0.02);
    let text = succeeds(&["check", first.to_str().unwrap()]);
    assert!(text.contains("ok: 90 particles in 1D"), "{text}");
    let run_dir = dir.join("run1");
    succeeds(&[
        "run",
        first.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
        "--quiet",
    ]);
    let resolved = std::fs::read_to_string(run_dir.join("scenario.ron")).unwrap();
    let absolute = dir.join("swift_sod.hdf5");
    assert!(resolved.contains(absolute.to_str().unwrap()), "{resolved}");
    // Both of the run's final snapshots start a new run with the same particles.
    let csv = run_dir.join("snapshots/snap_0001.csv");
    let h5 = run_dir.join("snapshots/snap_0001.hdf5");
    let rows = |p: &Path| -> Vec<Vec<f64>> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect()
    };
    let last = rows(&csv);
    for (k, snap) in [csv.clone(), h5].iter().enumerate() {
        let again = file_scenario(&dir, &format!("again{k}"), snap.to_str().unwrap(), 1e-9);
        let next = dir.join(format!("run2_{k}"));
        succeeds(&[
            "run",
            again.to_str().unwrap(),
            "--out",
            next.to_str().unwrap(),
            "--quiet",
        ]);
        let start = rows(&next.join("snapshots/snap_0000.csv"));
        assert_eq!(start.len(), last.len());
        // id, x, vx, m, h, rho, p, u: positions, velocities, masses and energies carried over
        // (HDF5 through its shift), h the density solver's again.
        for (a, b) in start.iter().zip(&last) {
            for c in [1, 2, 3, 7] {
                assert!(
                    (a[c] - b[c]).abs() <= 1e-12 * b[c].abs().max(1.0),
                    "{k}: {a:?} vs {b:?}"
                );
            }
            assert!((a[5] - b[5]).abs() < 1e-6 * b[5], "{k}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn file_regions_are_refused_with_the_file_and_the_problem() {
    let dir = common::scratch("cli_file_refused");
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/swift_sod.hdf5");
    let fixture = fixture.to_str().unwrap();
    let missing = file_scenario(&dir, "missing", "nowhere.hdf5", 0.1);
    let out = nebula(&["check", missing.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("missing.ron:6:38: regions[0].shape.path:"),
        "{err}"
    );
    assert!(err.contains("nowhere.hdf5: cannot read"), "{err}");
    let cases: [(&[&str], &str); 4] = [
        (
            &["boundaries.x.Periodic.max=3"],
            "BoxSize along x is 2, the periodic box [0, 3) is 3 long",
        ),
        (
            &["dimension=2", "boundaries.y=Open"],
            "the file is 1-dimensional, the scenario 2-dimensional",
        ),
        (
            &["regions.0.spacing=0.1"],
            "a file region takes its particles from the file: `spacing` is not used",
        ),
        (
            &[
                "boundaries.x.Periodic.min=0.5",
                "boundaries.x.Periodic.max=2.5",
            ],
            "particle 0 lies at 0.00625 on axis 0, outside the periodic box [0.5, 2.5)",
        ),
    ];
    let good = file_scenario(&dir, "good", fixture, 0.1);
    for (sets, expect) in cases {
        let mut args = vec!["check", good.to_str().unwrap()];
        for s in sets {
            args.extend(["--set", s]);
        }
        let out = nebula(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{sets:?}: {err}");
        assert!(err.contains(expect), "{sets:?}: `{expect}` not in {err}");
        assert!(err.contains("good.ron"), "{err}");
    }
    let text = dir.join("text.csv");
    std::fs::write(&text, "id,x,vx,m,h,rho,p,u\n0,0.5,0,1,1,1,1,-2\n").unwrap();
    let bad = file_scenario(&dir, "bad_values", text.to_str().unwrap(), 0.1);
    let out = nebula(&["check", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("regions[0].shape.path: ")
            && err.contains(
                "text.csv: particle 0 (row 0 of the file): internal energy must be >= 0, got -2"
            ),
        "{err}"
    );
}

#[test]
fn profiles_are_read_evaluated_and_their_errors_placed() {
    let dir = common::scratch("cli_profiles");
    let profiled = GOOD.replace(
        "state: (density: 1.0, velocity: [0.0], pressure: 1.0)",
        "state: (density: \"1 + x\", velocity: [\"0.1 * sin(2 * pi * x)\"], internal_energy: \"k\")",
    ).replace("    ],\n)", "    ],\n    definitions: {\"k\": \"2 * r\"},\n)");
    let file = write(&dir, "profiled.ron", &profiled);
    succeeds(&["check", file.to_str().unwrap()]);
    refused(
        "bad_expression",
        &GOOD.replace("density: 1.0,", "density: \"1 + * x\","),
        &[
            ":7:27:",
            "regions[0].state.density: cannot read the expression \"1 + * x\": at character 5: expected a number",
        ],
    );
    refused(
        "negative_profile",
        &GOOD.replace("density: 1.0,", "density: \"0.25 - x\","),
        &[
            "regions[0].state.density: density must be > 0, got -0.005",
            "at (0.255)",
        ],
    );
    refused(
        "both_energies",
        &GOOD.replace("pressure: 1.0)", "pressure: 1.0, internal_energy: 2.0)"),
        &["regions[0].state.internal_energy: give pressure or internal_energy, not both"],
    );
    refused(
        "cyclic_definitions",
        &GOOD.replace(
            "    ],\n)",
            "    ],\n    definitions: {\"a\": \"b\", \"b\": \"a + 1\"},\n)",
        ),
        &["definitions: a: `a` is defined in terms of itself"],
    );
}
