//! Checkpoints: a run stopped (by SIGINT, SIGTERM or --max-steps) and resumed, at another
//! thread count, ends with the same bytes as a run never stopped; a damaged or foreign
//! checkpoint is refused.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn nebula(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nebula"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scenario() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios/noh.ron")
        .to_string_lossy()
        .into_owned()
}

/// Noh's implosion at `spacing`, to t = 0.3 with snapshots every 0.1.
fn run_args(spacing: f64, out: &Path) -> Vec<String> {
    [
        "run",
        &scenario(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        &format!("regions.0.spacing={spacing}"),
        "--set",
        "end_time=0.3",
        "--set",
        "outputs.every=Some(0.1)",
        "--set",
        "outputs.maps=[]",
    ]
    .map(String::from)
    .to_vec()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// The files every run writes whose bytes must agree (summary.json holds wall times).
fn same_outputs(a: &Path, b: &Path) {
    for f in [
        "snapshots/snap_0003.csv",
        "snapshots/snap_0003.hdf5",
        "snapshots/snap_0002.csv",
        "diagnostics.csv",
        "measurements.csv",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between {a:?} and {b:?}");
    }
}

fn resume(dir: &Path, threads: &str) -> Output {
    nebula(&[
        "resume",
        dir.to_str().unwrap(),
        "--quiet",
        "--threads",
        threads,
    ])
}

/// `resume`, which must finish the run.
fn resumed(dir: &Path, threads: &str) -> Output {
    let out = resume(dir, threads);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Noh's implosion with `options`, once through and once stopped after `steps` steps and
/// resumed on `threads` threads: the same bytes. Gives the two output folders.
fn stopped_and_resumed(
    name: &str,
    options: &[&str],
    steps: u32,
    threads: &str,
) -> (PathBuf, PathBuf) {
    let dir = common::scratch(name);
    let options: Vec<String> = options
        .iter()
        .flat_map(|o| ["--set".to_string(), o.to_string()])
        .collect();
    let full = dir.join("full");
    let mut args = run_args(0.04, &full);
    args.extend(options.clone());
    assert_eq!(nebula(&strs(&args)).status.code(), Some(0));
    let part = dir.join("stopped");
    let mut args = run_args(0.04, &part);
    args.extend(options);
    args.extend(["--max-steps".into(), steps.to_string()]);
    assert_eq!(nebula(&strs(&args)).status.code(), Some(0));
    resumed(&part, threads);
    same_outputs(&full, &part);
    (full, part)
}

#[test]
fn a_run_with_a_viscosity_switch_and_conduction_resumes_to_the_same_bytes() {
    // The switch's alpha_i and d(div v)/dt carry over the stop.
    stopped_and_resumed(
        "checkpoint_switch",
        &[
            "hydro.viscosity.switch=CullenDehnen(alpha_min: 0.02)",
            "hydro.conductivity=Some((alpha_u: 1.0, signal: Velocity))",
        ],
        53,
        "2",
    );
}

#[test]
fn a_leapfrog_run_resumes_to_the_same_bytes() {
    // The derivatives the interrupted step opened with carry over the stop.
    stopped_and_resumed(
        "checkpoint_leapfrog",
        &[
            "integrator=Leapfrog(courant: 0.6)",
            "hydro.viscosity.switch=MorrisMonaghan(alpha_min: 0.1)",
        ],
        41,
        "1",
    );
}

#[test]
fn a_run_with_individual_time_steps_resumes_to_the_same_bytes() {
    // The stop waits for the end of a cycle; the bins and the block clock carry over.
    let (full, part) = stopped_and_resumed(
        "checkpoint_block",
        &[
            "integrator=Leapfrog(courant: 0.6, block: true)",
            "outputs.timesteps=true",
        ],
        37,
        "2",
    );
    // timesteps.csv: a line per step, the same steps whether resumed or not (the wall times
    // aside), each with its active particles among its density solves.
    let steps = |dir: &Path| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(dir.join("timesteps.csv")).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("step,t,dt,active,updates,wall"));
        lines
            .map(|l| l.split(',').take(5).map(String::from).collect())
            .collect()
    };
    let (a, b) = (steps(&full), steps(&part));
    assert_eq!(a, b);
    let summary = std::fs::read_to_string(full.join("summary.json")).unwrap();
    assert!(
        summary.contains(&format!("\"steps\": {}", a.len())),
        "{summary}"
    );
    let particles: u64 = a
        .iter()
        .map(|l| l[3].parse::<u64>().unwrap())
        .max()
        .unwrap();
    for (k, line) in a.iter().enumerate() {
        assert_eq!(line[0], (k + 1).to_string());
        let (active, updates): (u64, u64) = (line[3].parse().unwrap(), line[4].parse().unwrap());
        assert!(active >= 1 && active <= updates, "{line:?}");
    }
    assert!(
        a.iter()
            .any(|l| l[3].parse::<u64>().unwrap() < particles / 4)
    );
    assert!(full.join("timesteps.png").exists());
}

#[test]
fn a_run_stopped_at_any_step_and_resumed_ends_with_the_same_bytes() {
    let dir = common::scratch("checkpoint_steps");
    let full = dir.join("full");
    let out = nebula(&strs(&run_args(0.04, &full)));
    assert_eq!(out.status.code(), Some(0));
    for (steps, threads) in [(1, "1"), (37, "2"), (140, "1")] {
        let part = dir.join(format!("stopped_{steps}"));
        let mut args = run_args(0.04, &part);
        args.extend([
            "--threads".into(),
            "2".into(),
            "--max-steps".into(),
            steps.to_string(),
        ]);
        let first = nebula(&strs(&args));
        assert_eq!(
            first.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&first.stderr)
        );
        assert!(part.join("checkpoint").exists());
        let text = std::fs::read_to_string(part.join("summary.json")).unwrap();
        assert!(text.contains("step limit reached"), "{text}");
        let second = resumed(&part, threads);
        assert!(String::from_utf8_lossy(&second.stdout).contains("noh: completed"));
        same_outputs(&full, &part);
    }
}

/// Start a run, send `signal` once `delay` has passed, and wait for it.
fn interrupted(args: &[String], signal: &str, delay: Duration) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_nebula"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while start.elapsed() < delay {
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = child.id().to_string();
    Command::new("kill").args([signal, &pid]).status().unwrap();
    child.wait_with_output().unwrap()
}

#[test]
fn sigint_and_sigterm_stop_with_a_checkpoint_that_resumes_to_the_same_bytes() {
    let dir = common::scratch("checkpoint_signals");
    let full = dir.join("full");
    // 40 000 particles: about 4 s with block steps, so that the signals come mid-run.
    let spacing = 0.01;
    assert_eq!(
        nebula(&strs(&run_args(spacing, &full))).status.code(),
        Some(0)
    );
    let mut stopped = 0;
    for (k, (signal, code, ms)) in [
        ("-INT", 130, 400),
        ("-TERM", 143, 1200),
        ("-INT", 130, 2500),
    ]
    .into_iter()
    .enumerate()
    {
        let part: PathBuf = dir.join(format!("signal_{k}"));
        let out = interrupted(&run_args(spacing, &part), signal, Duration::from_millis(ms));
        if out.status.code() == Some(0) {
            // The run finished before the signal came: nothing to resume.
            continue;
        }
        stopped += 1;
        let text = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(code), "{text}");
        assert!(
            text.contains("interrupted by SIG") && text.contains("nebula resume"),
            "{text}"
        );
        let summary = std::fs::read_to_string(part.join("summary.json")).unwrap();
        assert!(summary.contains("interrupted by SIG"), "{summary}");
        resumed(&part, if k % 2 == 0 { "1" } else { "2" });
        same_outputs(&full, &part);
    }
    assert!(
        stopped >= 2,
        "only {stopped} runs were still going when signalled"
    );
}

#[test]
fn a_damaged_or_foreign_checkpoint_is_refused() {
    let dir = common::scratch("checkpoint_damaged");
    let part = dir.join("part");
    let mut args = run_args(0.04, &part);
    args.extend(["--max-steps".into(), "5".into()]);
    assert_eq!(nebula(&strs(&args)).status.code(), Some(0));
    let file = part.join("checkpoint");
    let good = std::fs::read(&file).unwrap();
    let refused = |bytes: &[u8], expect: &str| {
        std::fs::write(&file, bytes).unwrap();
        let out = resume(&part, "1");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains("checkpoint: ") && err.contains(expect),
            "`{expect}` not in {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    };
    let mut flipped = good.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 1;
    refused(&flipped, "damaged: the checksum does not match");
    refused(&good[..good.len() - 100], "damaged");
    refused(&good[..10], "not a nebula checkpoint");
    refused(b"a text file\n", "not a nebula checkpoint");
    let version = env!("CARGO_PKG_VERSION").as_bytes();
    let at = good
        .windows(version.len())
        .position(|w| w == version)
        .unwrap();
    let mut other = good.clone();
    other[at] = b'9';
    refused(&other, "written by nebula 9");
    std::fs::remove_file(&file).unwrap();
    let out = resume(&part, "1");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the checkpoint"));
    // The good one still resumes.
    std::fs::write(&file, &good).unwrap();
    resumed(&part, "2");
}

#[test]
fn a_gravitating_disk_with_a_point_mass_resumes_to_the_same_bytes() {
    gravitating_disk_resumes("checkpoint_gravity", "Rk2(courant: 0.3)");
    gravitating_disk_resumes("checkpoint_gravity_leapfrog", "Leapfrog(courant: 0.6)");
    gravitating_disk_resumes(
        "checkpoint_gravity_block",
        "Leapfrog(courant: 0.6, block: true)",
    );
}

/// The spirals' disk and its point mass with `integrator`, stopped and resumed.
fn gravitating_disk_resumes(name: &str, integrator: &str) {
    let dir = common::scratch(name);
    let spirals = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/spirals.ron");
    let integrator = format!("integrator={integrator}");
    let args = |out: &Path| -> Vec<String> {
        [
            "run",
            spirals.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "regions.0.spacing=0.08",
            "--set",
            "end_time=0.1",
            "--set",
            "outputs.every=Some(0.05)",
            "--set",
            "outputs.maps=[]",
            "--set",
            &integrator,
        ]
        .map(String::from)
        .to_vec()
    };
    let (full, part) = (dir.join("full"), dir.join("part"));
    assert_eq!(nebula(&strs(&args(&full))).status.code(), Some(0));
    let mut stop = args(&part);
    stop.extend(["--max-steps".into(), "23".into()]);
    assert_eq!(nebula(&strs(&stop)).status.code(), Some(0));
    resumed(&part, "1");
    for f in [
        "snapshots/snap_0002.csv",
        "snapshots/snap_0002_bodies.csv",
        "snapshots/snap_0002.hdf5",
        "diagnostics.csv",
        "measurements.csv",
    ] {
        let (x, y) = (
            std::fs::read(full.join(f)).unwrap(),
            std::fs::read(part.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs");
    }
}

/// A rotating gas disk under its own gravity (relative opening: the last `|g|` is kept) in
/// an isothermal halo, cooling: two force plug-ins that add, and a source with a ledger.
const TWO_FORCES: &str = r#"Scenario(
    name: "two_forces", dimension: 2, end_time: 0.4,
    regions: [(shape: Ball(centre: [0.0, 0.0], radius: 1.0), spacing: 0.03,
               lattice: StaggeredRandom(fraction: 0.25, seed: 3),
               state: (density: 1.0, velocity: [0.0, 0.0], pressure: 0.2,
                       rotation: Some((omega: 0.8))))],
    gravity: Some((constant: 0.3, opening: Relative(alpha: 0.0025), self_gravity: true)),
    physics: [IsothermalSphere(velocity: 0.7, core_radius: 0.2),
              Cooling(lambda: 0.5, u_min: 0.05)],
    outputs: (every: Some(0.1)),
)"#;

#[test]
fn self_gravity_a_halo_and_cooling_interrupted_by_sigint_resume_to_the_same_bytes() {
    let dir = common::scratch("checkpoint_two_forces");
    let file = dir.join("two_forces.ron");
    std::fs::write(&file, TWO_FORCES).unwrap();
    let args = |out: &Path| -> Vec<String> {
        [
            "run",
            file.to_str().unwrap(),
            "--quiet",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let full = dir.join("full");
    let out = nebula(&strs(&args(&full)));
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = std::fs::read_to_string(full.join("summary.json")).unwrap();
    for plugin in ["self-gravity", "isothermal sphere", "cooling"] {
        assert!(summary.contains(plugin), "{plugin} not in {summary}");
    }
    let mut stopped = 0;
    for (k, ms) in [300u64, 900, 1800].into_iter().enumerate() {
        let part = dir.join(format!("interrupted_{k}"));
        let out = interrupted(&args(&part), "-INT", Duration::from_millis(ms));
        if out.status.code() == Some(0) {
            continue;
        }
        assert_eq!(
            out.status.code(),
            Some(130),
            "{}",
            String::from_utf8_lossy(&out.stdout)
        );
        stopped += 1;
        resumed(&part, if k % 2 == 0 { "1" } else { "2" });
        for f in [
            "snapshots/snap_0004.csv",
            "snapshots/snap_0004.hdf5",
            "snapshots/snap_0003.hdf5",
            "diagnostics.csv",
        ] {
            let (x, y) = (
                std::fs::read(full.join(f)).unwrap(),
                std::fs::read(part.join(f)).unwrap(),
            );
            assert!(x == y, "{f} differs after the stop at {ms} ms");
        }
    }
    assert!(stopped >= 1, "no run was still going when signalled");
    // The same run stopped at a fixed step, for a machine too fast for the signals.
    let part = dir.join("stepped");
    let mut stop = args(&part);
    stop.extend(["--max-steps".into(), "17".into()]);
    assert_eq!(nebula(&strs(&stop)).status.code(), Some(0));
    resumed(&part, "1");
    assert!(
        std::fs::read(full.join("snapshots/snap_0004.hdf5")).unwrap()
            == std::fs::read(part.join("snapshots/snap_0004.hdf5")).unwrap()
    );
}
