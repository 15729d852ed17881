//! Runs on several ranks under `mpirun` (the `mpi` feature, with OpenMPI's `mpirun` on the
//! path): every snapshot and the diagnostics come out with the same bytes at 1, 2, 3 and 4
//! ranks (one thread each, oversubscribed) as from one process, with global and individual
//! time steps; a run stopped on some ranks (by `--max-steps` or SIGTERM to one rank) resumes
//! on others or alone to the same bytes; a rank that dies ends the run.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn nebula(ranks: Option<usize>) -> Command {
    let bin = env!("CARGO_BIN_EXE_nebula");
    let mut c = match ranks {
        None => Command::new(bin),
        Some(n) => {
            let mut c = Command::new("mpirun");
            c.args(["-np", &n.to_string(), "--oversubscribe", bin]);
            c
        }
    };
    // A CI machine runs as root, which mpirun refuses unless told.
    c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    c
}

/// The processes whose parent is `pid`, from `/proc`.
fn children(pid: u32) -> Vec<u32> {
    let mut out: Vec<u32> = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| {
            let child: u32 = e.ok()?.file_name().to_str()?.parse().ok()?;
            let stat = std::fs::read_to_string(format!("/proc/{child}/stat")).ok()?;
            // `pid (name) state ppid ...`: the name may hold spaces, not a ')'.
            let ppid: u32 = stat
                .rsplit_once(')')?
                .1
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            (ppid == pid).then_some(child)
        })
        .collect();
    out.sort();
    out
}

/// Send `signal` to the last rank `mpirun` (`job`) started.
fn signal_a_rank(job: &std::process::Child, signal: &str) {
    let victim = *children(job.id()).last().expect("mpirun runs the ranks");
    Command::new("kill")
        .args([signal, &victim.to_string()])
        .status()
        .unwrap();
}

fn scenario(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name)
}

/// `nebula run file --out out --quiet --threads 1` with `sets`, alone or on `ranks`.
fn run_command<S: AsRef<str>>(
    ranks: Option<usize>,
    file: &Path,
    sets: &[S],
    out: &Path,
) -> Command {
    let mut c = nebula(ranks);
    c.arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--threads", "1"]);
    for s in sets {
        c.args(["--set", s.as_ref()]);
    }
    c
}

/// Run `file` with `sets` into `out`, alone or on `ranks`.
fn run(ranks: Option<usize>, file: &Path, sets: &[&str], out: &Path) {
    let done = run_command(ranks, file, sets, out)
        .arg("--overwrite")
        .output()
        .expect("the run starts");
    assert!(
        done.status.success(),
        "{ranks:?} ranks: {}",
        String::from_utf8_lossy(&done.stderr)
    );
}

/// The outputs that must not depend on the rank count: the snapshots and the diagnostics.
fn outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files = vec![out.join("diagnostics.csv")];
    let mut snaps: Vec<PathBuf> = std::fs::read_dir(out.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    snaps.sort();
    files.extend(snaps);
    files
        .into_iter()
        .map(|f| {
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&f).unwrap())
        })
        .collect()
}

/// What a run's summary counts over every particle: the density solves, the neighbours, the
/// guards' counts and worst smoothing length.
fn summary_counts(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let s: serde_json::Value = serde_json::from_str(&text).unwrap();
    let g = &s["guards"];
    [
        "h_unconverged",
        "h_limited",
        "worst_h",
        "u_floored",
        "rho_floored",
    ]
    .iter()
    .map(|k| g[k].to_string())
    .chain([
        s["particle_updates"].to_string(),
        s["mean_neighbours"].to_string(),
    ])
    .collect()
}

/// The same files with the same bytes.
fn same(want: &[(String, Vec<u8>)], have: &[(String, Vec<u8>)], what: &str) {
    assert_eq!(want.len(), have.len(), "{what}");
    for ((name, w), (_, h)) in want.iter().zip(have) {
        assert!(w == h, "{name} differs, {what}");
    }
}

/// What the runs at every rank count showed besides their bytes.
struct Runs {
    /// By rank count: the evaluations run again with the ghosts widened.
    widened: Vec<u64>,
    /// The summary of the run alone.
    alone: serde_json::Value,
}

/// The same bytes at 1 to 4 ranks as alone.
fn same_at_every_rank_count(file: &Path, sets: &[&str]) -> Runs {
    let dir = tempfile_dir().join("runs");
    let alone = dir.join("alone");
    run(None, file, sets, &alone);
    let expected = outputs(&alone);
    assert!(expected.len() >= 3, "a snapshot at the start and the end");
    let counts = summary_counts(&alone);
    let text = std::fs::read_to_string(alone.join("summary.json")).unwrap();
    let summary = serde_json::from_str(&text).unwrap();
    let mut widened = Vec::new();
    for n in 1..=4 {
        let out = dir.join(format!("ranks{n}"));
        run(Some(n), file, sets, &out);
        let what = format!("{} at {n} ranks", file.display());
        same(&expected, &outputs(&out), &what);
        assert_eq!(summary_counts(&out), counts, "{what}: the summary's counts");
        widened.push(evaluations_widened(&out));
    }
    let _ = std::fs::remove_dir_all(dir);
    Runs {
        widened,
        alone: summary,
    }
}

/// The evaluations a run on several ranks took again with the ghosts at the wide reach.
fn evaluations_widened(out: &Path) -> u64 {
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let s: serde_json::Value = serde_json::from_str(&text).unwrap();
    s["ranks"][0]["evaluations_widened"].as_u64().unwrap_or(0)
}

/// Write a scenario `text` to `name` in `dir`; its path.
fn written(dir: &Path, name: &str, text: &str) -> PathBuf {
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

fn tempfile_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "nebula-ranks-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn toro5_in_1d_gives_the_same_bytes_at_any_rank_count() {
    same_at_every_rank_count(
        &scenario("toro5_800.ron"),
        &["end_time=0.002", "outputs.every=0.001"],
    );
}

#[test]
fn the_vacuum_fan_with_a_wall_and_a_period_gives_the_same_bytes_with_the_leapfrog() {
    same_at_every_rank_count(
        &scenario("vacuum_staggered_random.ron"),
        &[
            "regions.0.spacing=0.02",
            "end_time=0.02",
            "outputs.every=0.01",
            "outputs.maps=[]",
            "integrator=Leapfrog(courant: 0.6)",
        ],
    );
}

#[test]
fn the_vacuum_fan_gives_the_same_bytes_with_block_steps() {
    // An evaluation whose `h` grew past the narrow halo runs again with the wide one, and the
    // bytes stay one process's.
    let widened = same_at_every_rank_count(
        &scenario("vacuum_staggered_random.ron"),
        &[
            "regions.0.spacing=0.02",
            "end_time=0.05",
            "outputs.every=0.025",
            "outputs.maps=[]",
            "integrator=Leapfrog(courant: 0.6, block: true)",
        ],
    )
    .widened;
    assert!(widened[1..].iter().all(|&w| w >= 1), "widened {widened:?}");
}

#[test]
fn the_inactive_neighbours_fresh_density_gives_the_same_bytes() {
    // `limiter: 0`: an active particle's inactive neighbours have their density solved too,
    // each by its own rank, those that are ghosts elsewhere included.
    same_at_every_rank_count(
        &scenario("vacuum_staggered_random.ron"),
        &[
            "regions.0.spacing=0.01",
            "end_time=0.1",
            "outputs.every=0.05",
            "outputs.maps=[]",
            "integrator=Leapfrog(courant: 0.6, block: true, limiter: 0)",
        ],
    );
}

#[test]
fn a_periodic_shear_layer_with_the_cullen_dehnen_switch_gives_the_same_bytes() {
    same_at_every_rank_count(
        &scenario("kelvin_helmholtz.ron"),
        &[
            "regions.0.spacing=0.03125",
            "regions.1.spacing=0.022097086912079608",
            "regions.2.spacing=0.03125",
            "end_time=0.02",
            "outputs.every=0.01",
            "outputs.maps=[]",
            "hydro.viscosity.switch=CullenDehnen(alpha_min: 0.02)",
        ],
    );
}

#[test]
fn a_3d_blast_in_a_periodic_box_gives_the_same_bytes_with_global_and_block_steps() {
    let dir = tempfile_dir();
    let file = written(
        &dir,
        "blast.ron",
        r#"Scenario(name: "blast_3d", dimension: 3, gamma: 1.6666666666666667, end_time: 0.02,
 regions: [(shape: Box(min: [0.0, 0.0, 0.0], max: [1.0, 1.0, 1.0]), spacing: 0.0833333333333333,
   state: (density: 1.0, velocity: [0.0, 0.0, 0.0],
           internal_energy: "if((x-0.5)^2 + (y-0.5)^2 + (z-0.5)^2 < 0.03, 20.0, 1e-4)"))],
 boundaries: (x: Periodic(min: 0.0, max: 1.0), y: Periodic(min: 0.0, max: 1.0),
              z: Periodic(min: 0.0, max: 1.0)),
 integrator: Leapfrog(courant: 0.6),
 outputs: (every: Some(0.01)))"#,
    );
    same_at_every_rank_count(&file, &[]);
    // HDF5 alone: the snapshots stream from every rank into the file.
    let block = [
        "integrator=Leapfrog(courant: 0.6, block: true)",
        "outputs.format=Hdf5",
    ];
    same_at_every_rank_count(&file, &block);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_self_gravitating_disk_gives_the_same_bytes_with_rk2_and_block_steps() {
    // The paper's Fig. 4 at 100 particles across the disk (7 850).
    let disk = [
        "regions.0.spacing=0.02",
        "end_time=0.06",
        "outputs.every=0.03",
        "outputs.maps=[]",
    ];
    same_at_every_rank_count(&scenario("disk_collapse.ron"), &disk);
    let block = [
        &disk[..],
        &["integrator=Leapfrog(courant: 0.6, block: true)"],
    ]
    .concat();
    same_at_every_rank_count(&scenario("disk_collapse.ron"), &block);
}

#[test]
fn gas_around_a_live_point_mass_gives_the_same_bytes_with_block_steps() {
    // The paper's Fig. 5 at 100 particles across, the central mass not accreting.
    same_at_every_rank_count(
        &scenario("spirals.ron"),
        &[
            "regions.0.spacing=0.04",
            "end_time=0.04",
            "outputs.every=0.02",
            "outputs.maps=[]",
            "gravity.point_masses.0.accretion_radius=None",
            "integrator=Leapfrog(courant: 0.6, block: true)",
        ],
    );
}

#[test]
fn a_self_gravitating_3d_sphere_gives_the_same_bytes_with_block_steps() {
    let dir = tempfile_dir();
    let file = written(
        &dir,
        "sphere.ron",
        r#"Scenario(name: "sphere_3d", dimension: 3, gamma: 1.6666666666666667, end_time: 0.3,
 regions: [(shape: Ball(centre: [0.0, 0.0, 0.0], radius: 1.0), spacing: 0.1,
   lattice: StaggeredRandom(fraction: 0.25, seed: 3),
   state: (density: 1.0, velocity: [0.0, 0.0, 0.0], internal_energy: 0.05))],
 gravity: Some((opening: Relative(alpha: 0.0025))),
 integrator: Leapfrog(courant: 0.6, block: true),
 outputs: (every: Some(0.15), format: Hdf5))"#,
    );
    // The snapshots stream the gravity's fields from every rank too.
    same_at_every_rank_count(&file, &[]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_fast_multipole_method_gives_the_same_bytes_with_block_steps() {
    let dir = tempfile_dir();
    // The 3D default opening: the FMM, with its relative tolerance.
    let file = written(
        &dir,
        "fmm.ron",
        r#"Scenario(name: "fmm_3d", dimension: 3, gamma: 1.6666666666666667, end_time: 0.3,
 regions: [(shape: Ball(centre: [0.0, 0.0, 0.0], radius: 1.0), spacing: 0.1,
   lattice: StaggeredRandom(fraction: 0.25, seed: 3),
   state: (density: 1.0, velocity: [0.0, 0.0, 0.0], internal_energy: 0.05))],
 gravity: Some(()),
 integrator: Leapfrog(courant: 0.6, block: true),
 outputs: (every: Some(0.15), format: Hdf5))"#,
    );
    same_at_every_rank_count(&file, &[]);
    let _ = std::fs::remove_dir_all(dir);
}

/// The settings of the vacuum fan with individual time steps, at `spacing`, to `end`.
fn block_fan(spacing: f64, end: f64) -> Vec<String> {
    vec![
        format!("regions.0.spacing={spacing}"),
        format!("end_time={end}"),
        format!("outputs.every={}", end / 2.0),
        "outputs.maps=[]".into(),
        "integrator=Leapfrog(courant: 0.6, block: true)".into(),
    ]
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Resume the run in `dir`, alone or on `ranks`.
fn resume(ranks: Option<usize>, dir: &Path) {
    let done = nebula(ranks)
        .arg("resume")
        .arg(dir)
        .args(["--quiet", "--threads", "1"])
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "resume on {ranks:?} ranks: {}",
        String::from_utf8_lossy(&done.stderr)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn a_run_stopped_on_two_ranks_resumes_on_three_and_alone_to_the_same_bytes() {
    let dir = tempfile_dir();
    let file = scenario("vacuum_staggered_random.ron");
    let mut sets = block_fan(0.02, 0.05);
    // Checkpoints at t = 0.014 and 0.025 before the stop's, at 0.033: only its parts are kept.
    sets.push("outputs.checkpoint_every=Some(Time(0.01))".into());
    let full = dir.join("full");
    run(None, &file, &strs(&sets), &full);
    let stopped = dir.join("stopped");
    let mut c = run_command(Some(2), &file, &strs(&sets), &stopped);
    let done = c.args(["--max-steps", "12"]).output().unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let mut names: Vec<String> = std::fs::read_dir(&stopped)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("checkpoint"))
        .collect();
    names.sort();
    assert_eq!(names, ["checkpoint", "checkpoint.3.0", "checkpoint.3.1"]);
    let expected = outputs(&full);
    for ranks in [Some(2), Some(3), None] {
        let again = dir.join(format!("resumed_{ranks:?}"));
        copy_dir(&stopped, &again);
        resume(ranks, &again);
        same(
            &expected,
            &outputs(&again),
            &format!("resumed on {ranks:?} ranks"),
        );
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn sigterm_to_one_rank_stops_every_rank_with_a_checkpoint_that_resumes() {
    let dir = tempfile_dir();
    let file = scenario("vacuum_staggered_random.ron");
    let sets = block_fan(0.01, 0.5);
    let stopped = dir.join("stopped");
    let job = run_command(Some(2), &file, &sets, &stopped)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first snapshot is written after the ranks listen for signals.
    let start = Instant::now();
    while std::fs::read_dir(stopped.join("snapshots")).map_or(true, |mut d| d.next().is_none()) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no first snapshot"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    signal_a_rank(&job, "-TERM");
    let done = job.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&done.stdout);
    assert_eq!(done.status.code(), Some(143), "{text}");
    assert!(text.contains("nebula resume"), "{text}");
    resume(None, &stopped);
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let full = dir.join("full");
    run(None, &file, &sets, &full);
    same(&outputs(&full), &outputs(&stopped), "resumed alone");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_live_point_mass_accretes_across_the_domains_with_the_same_bytes() {
    // Fig. 5 at 100 particles across: the central mass takes the bound gas within 0.2.
    let runs = same_at_every_rank_count(
        &scenario("spirals.ron"),
        &[
            "regions.0.spacing=0.04",
            "end_time=0.04",
            "outputs.every=0.02",
            "outputs.maps=[]",
        ],
    );
    let taken = runs.alone["accreted_particles"].as_u64().unwrap();
    assert!(taken > 100, "{taken} particles accreted");
}

#[test]
fn sinks_form_and_accrete_across_the_domains_with_the_same_bytes_with_block_steps() {
    // The collapsing disk at 50 particles across: the ring passes 1.5 from t = 0.25 on and
    // sinks form along it, each taking the gas within 0.08.
    let runs = same_at_every_rank_count(
        &scenario("disk_collapse.ron"),
        &[
            "regions.0.spacing=0.04",
            "end_time=0.3",
            "outputs.every=0.15",
            "outputs.maps=[]",
            "collapse.sinks=Some((density: 1.5, radius: 0.08))",
            "integrator=Leapfrog(courant: 0.6, block: true)",
        ],
    );
    let formed = runs.alone["sinks_formed"].as_array().unwrap().len();
    let taken = runs.alone["accreted_particles"].as_u64().unwrap();
    assert!(formed > 5 && taken > 100, "{formed} sinks, {taken} taken");
}

#[test]
fn cooling_and_an_external_potential_give_the_same_bytes_with_block_steps() {
    // Cooling faster where the gas is denser, its limit setting each particle's bin.
    let runs = same_at_every_rank_count(
        &scenario("vacuum_staggered_random.ron"),
        &[
            "regions.0.spacing=0.02",
            "end_time=0.1",
            "outputs.every=0.05",
            "outputs.maps=[]",
            "physics=[Cooling(lambda: 3.0, density_exponent: 1.0, timestep: Some(0.02))]",
            "integrator=Leapfrog(courant: 0.6, block: true)",
        ],
    );
    assert!(runs.alone["steps"].as_u64().unwrap() > 10);
    let dir = tempfile_dir();
    let file = written(
        &dir,
        "halo.ron",
        r#"Scenario(name: "halo", dimension: 2, end_time: 0.3,
 regions: [(shape: Ball(centre: [0.0, 0.0], radius: 1.5), spacing: 0.04,
   state: (density: "0.04 / (r^2 + 0.04)", velocity: [0.1, 0.0],
           pressure: "0.02 / (r^2 + 0.04)"))],
 physics: [IsothermalSphere(velocity: 1.0, core_radius: 0.2, timestep: Some(0.05))],
 integrator: Leapfrog(courant: 0.6, block: true),
 outputs: (every: Some(0.1)))"#,
    );
    same_at_every_rank_count(&file, &[]);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_scenario_too_large_for_the_ranks_is_refused_before_any_work_starts() {
    // 6.4e7 particles in 2D, below the index limit: about 100 GB on the ranks' one machine.
    let available_gb = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            let line = t.lines().find(|l| l.starts_with("MemAvailable:"))?;
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(0.0, |kb| kb / 1e6);
    if available_gb > 90.0 {
        eprintln!("skipped: this machine holds the run ({available_gb:.0} GB available)");
        return;
    }
    let dir = tempfile_dir();
    let file = scenario("vacuum_staggered_random.ron");
    let sets = ["regions.0.spacing=0.000125"];
    let done = run_command(Some(2), &file, &sets, &dir.join("large"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(2), "{err}");
    assert!(
        err.contains("vacuum_staggered_random.ron:12:14: regions:"),
        "{err}"
    );
    assert!(
        err.contains("on 2 ranks, the 2 on the machine of rank 0 would need"),
        "{err}"
    );
    assert_eq!(err.matches("error:").count(), 1, "one rank says it: {err}");
    assert!(!dir.join("large").exists(), "no work started");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_rank_that_is_killed_ends_the_run_within_seconds() {
    let dir = tempfile_dir();
    let file = scenario("vacuum_staggered_random.ron");
    let sets = ["regions.0.spacing=0.005"];
    let mut job = run_command(Some(2), &file, &sets, &dir.join("killed"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    signal_a_rank(&job, "-KILL");
    let killed = Instant::now();
    let status = loop {
        if let Some(s) = job.try_wait().unwrap() {
            break s;
        }
        assert!(
            killed.elapsed() < Duration::from_secs(30),
            "the run went on 30 s after a rank died"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(!status.success());
    let _ = std::fs::remove_dir_all(dir);
}
