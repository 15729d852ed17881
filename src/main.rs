//! The `nebula` command: run, resume or check a scenario, or draw a snapshot.

mod render_command;

use clap::{Parser, Subcommand};
use nebula::ranks::Ranks;
use nebula::run::{ProgressMode, RunError, RunOptions, run_scenario};
use nebula::scenario::{self, init};
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The heap counted, for the memory figures of every run's summary.
#[global_allocator]
static HEAP: nebula::heap::Counting = nebula::heap::Counting;

#[derive(Parser)]
#[command(
    name = "nebula",
    version,
    about = "Smoothed particle hydrodynamics for gravitational gas dynamics"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario to its end time.
    Run {
        scenario: PathBuf,
        /// Output folder (default: runs/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a setting: --set hydro.viscosity.alpha=0.5 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Refuse a scenario estimated to make more particles (default: what the memory
        /// available holds at 1.5 KB per particle in 1D and 2D, 3 KB in 3D; on several ranks,
        /// what every machine's ranks need, ghosts included).
        #[arg(long)]
        max_particles: Option<usize>,
        /// Stop cleanly after this many steps, with a final snapshot and the summary.
        #[arg(long)]
        max_steps: Option<u64>,
        /// Clear a previous run's outputs in the output folder first (a folder that is not
        /// empty is refused otherwise).
        #[arg(long)]
        overwrite: bool,
    },
    /// Go on with a run from the checkpoint in its output folder, to its end time.
    Resume {
        dir: PathBuf,
        /// Worker threads (default: all cores); need not be the run's.
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        quiet: bool,
        /// Stop cleanly after this many steps in all (counting the run's before).
        #[arg(long)]
        max_steps: Option<u64>,
    },
    /// Validate a scenario and say what it would run.
    Check {
        scenario: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// As for `run`.
        #[arg(long)]
        max_particles: Option<usize>,
    },
    /// Draw a 2D snapshot (CSV, or HDF5: nebula's or SWIFT's) as a map by SPH interpolation, with cuts.
    Render(render_command::Request),
}

/// Exit code for a scenario that cannot be run as written.
const BAD_INPUT: u8 = 2;

/// Most worker threads a run may ask for.
const MAX_THREADS: usize = 1024;

/// Where `path` is in the scenario file, as `:line:col` (empty when it cannot be found).
fn place(file: &std::path::Path, path: &scenario::locate::Path) -> String {
    std::fs::read_to_string(file)
        .ok()
        .and_then(|src| scenario::locate::locate(&src, path))
        .map_or(String::new(), |(line, col)| format!(":{line}:{col}"))
}

/// Load a scenario and refuse it, before any particle is made, when its regions would make
/// more than `max_particles`.
fn load(
    file: &std::path::Path,
    sets: &[String],
    max_particles: Option<usize>,
) -> Result<scenario::Scenario, String> {
    let s = scenario::load(file, sets).map_err(|e| e.to_string())?;
    let ranks = Ranks::default();
    if ranks.shared() && max_particles.is_none() {
        return fits_the_ranks(file, s, &ranks);
    }
    let d = usize::from(s.dimension);
    let (limit, why) = match max_particles {
        Some(n) => (n, "--max-particles".to_string()),
        None => (
            nebula::run::default_max_particles(d),
            format!(
                "the memory available at {} KB per particle in {d}D; see --max-particles",
                nebula::run::memory::kb_per_particle(d)
            ),
        ),
    };
    let estimate = scenario::validate::estimated_total(&s);
    if estimate > limit as f64 {
        let at = place(file, &scenario::locate::Path::default().field("regions"));
        return Err(format!(
            "{}{at}: regions: the regions would make about {estimate:.3e} particles, above {limit} ({why})",
            file.display()
        ));
    }
    Ok(s)
}

/// On several ranks, refuse a scenario whose ranks would need more memory than one of their
/// machines has (every rank takes part, and gives the same answer).
fn fits_the_ranks(
    file: &std::path::Path,
    s: scenario::Scenario,
    ranks: &Ranks,
) -> Result<scenario::Scenario, String> {
    use nebula::run::memory;
    let total = scenario::validate::estimated_total(&s);
    let hydro = &s.hydro;
    let d = s.dimension as usize;
    // The widest import, which an evaluation whose `h` grew past the narrow one takes.
    let reach = nebula::halo::WIDE
        * hydro.kernel.support(d)
        * (1.0 + hydro.neighbour_margin)
        * hydro.kernel_eta();
    let at = place(file, &scenario::locate::Path::default().field("regions"));
    let from_files: f64 = s
        .regions
        .iter()
        .filter(|r| matches!(r.shape, scenario::Shape::FromFile { .. }))
        .map(|r| scenario::validate::estimated_particles(r, d))
        .sum();
    let gathered = nebula::run::gathers(&s);
    let need = memory::rank_bytes(
        (total, from_files),
        (ranks.rank(), ranks.size()),
        d,
        (reach, gathered),
    );
    let mine = (
        memory::machine(),
        memory::available().unwrap_or(u64::MAX),
        need,
    );
    let Some(m) = memory::short(&ranks.gather_one(mine)).first().copied() else {
        return Ok(s);
    };
    let gib = |b: f64| b / f64::from(1u32 << 30);
    Err(format!(
        "{}{at}: regions: the regions would make about {total:.3e} particles; on {} ranks, \
         the {} on the machine of rank {} would need {:.1} GiB (their shares with ghosts \
         and initial conditions, files read whole, rank 0's gathered rows if the outputs \
         read them together), above the \
         {:.1} GiB available there: run on more machines, or see --max-particles",
        file.display(),
        ranks.size(),
        m.ranks,
        m.first,
        gib(m.need),
        gib(m.available as f64),
    ))
}

/// A region that cannot make its particles, with its place in the scenario file.
fn region_error(file: &std::path::Path, e: &init::InitError) -> String {
    format!("{}{}: {e}", file.display(), place(file, &e.path))
}

/// The particle count and the plug-ins of a scenario, without running it: every particle made
/// (so that every profile is evaluated) and none kept.
fn described<V: nebula::dim::Vector>(
    s: &scenario::Scenario,
) -> Result<(usize, Vec<&'static str>), init::InitError> {
    let plugins = nebula::run::registry::plugins::<V>(s);
    Ok((
        init::particles_kept::<V>(s, &(0..0))?.1 as usize,
        plugins.iter().map(|p| p.name()).collect(),
    ))
}

/// Size rayon's pool (default: all cores).
fn start_threads(threads: Option<usize>) -> Result<(), ExitCode> {
    let Some(n) = threads else { return Ok(()) };
    if !(1..=MAX_THREADS).contains(&n) {
        eprintln!("error: --threads {n}: expected 1..={MAX_THREADS}");
        return Err(ExitCode::from(BAD_INPUT));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .map_err(|e| {
            eprintln!("error: cannot start {n} threads: {e}");
            ExitCode::FAILURE
        })
}

/// The options of a run into `out`, listening for SIGINT and SIGTERM: the first finishes the
/// step and stops with a checkpoint, a second one ends the process at once.
fn options(out: &std::path::Path, quiet: bool, max_steps: Option<u64>) -> RunOptions {
    let progress = if quiet {
        ProgressMode::Quiet
    } else if std::io::stderr().is_terminal() {
        ProgressMode::Bar
    } else {
        ProgressMode::Lines
    };
    let signal = Arc::new(AtomicUsize::new(0));
    let pending = Arc::new(AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Registration fails only for a forbidden signal; without it the signal keeps its
        // default action, which ends the run as before.
        let _ = flag::register_conditional_shutdown(sig, 128 + sig, pending.clone());
        let _ = flag::register(sig, pending.clone());
        let _ = flag::register_usize(sig, signal.clone(), sig as usize);
    }
    RunOptions {
        out: Some(out.to_path_buf()),
        progress,
        max_steps,
        interrupt: Some(signal),
    }
}

/// Print a run's report and give its exit status: 0 completed or stopped at a bound, 1
/// unphysical or unwritable, 2 bad input, 128 + the signal when interrupted.
fn finish(
    result: Result<nebula::run::Report, RunError>,
    opts: &RunOptions,
    input: &std::path::Path,
) -> ExitCode {
    let out = opts.out.as_deref().unwrap_or(std::path::Path::new("."));
    let ranks = Ranks::default();
    let signal = opts
        .interrupt
        .as_ref()
        .map_or(0, |s| s.load(Ordering::SeqCst));
    // A signal to any rank stopped them all: every one exits as that rank does.
    let signal = if ranks.shared() {
        ranks.gather_one(signal).into_iter().max().unwrap_or(0)
    } else {
        signal
    };
    if !ranks.is_root() {
        // The first rank prints for all of them, and every rank gives the same status.
        return match result {
            Ok(report) if signal != 0 && report.failure.is_some() => {
                ExitCode::from(128 + signal as u8)
            }
            Ok(_) => ExitCode::SUCCESS,
            Err(RunError::Region(_) | RunError::Input(_)) => ExitCode::from(BAD_INPUT),
            Err(RunError::Unphysical(_) | RunError::Setup(_)) => ExitCode::FAILURE,
            Err(e) => {
                eprintln!("error: rank {}: {e}", ranks.rank());
                ranks.0.abort(1)
            }
        };
    }
    if ranks.shared()
        && let Err(e @ RunError::Output { .. }) = &result
    {
        // An output the first rank cannot write stops the others, which wait for it.
        eprintln!("error: {e}");
        ranks.0.abort(1)
    }
    match result {
        Ok(report) => {
            print!("{}", report.text());
            println!("  outputs in {}", out.display());
            if signal != 0 && report.failure.is_some() {
                println!(
                    "  checkpoint in {}: `nebula resume {}` goes on",
                    out.join(nebula::run::checkpoint::FILE).display(),
                    out.display()
                );
                return ExitCode::from(128 + signal as u8);
            }
            ExitCode::SUCCESS
        }
        Err(RunError::Unphysical(report)) => {
            print!("{}", report.text());
            eprintln!("error: {}", RunError::Unphysical(report));
            ExitCode::FAILURE
        }
        Err(RunError::Region(e)) => {
            eprintln!("error: {}", region_error(input, &e));
            ExitCode::from(BAD_INPUT)
        }
        Err(RunError::Input(e)) => {
            eprintln!("error: {}: {e}", input.display());
            ExitCode::from(BAD_INPUT)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `nebula check`: validate a scenario and make its particles, without running it.
fn check(scenario: &std::path::Path, sets: &[String], max_particles: Option<usize>) -> ExitCode {
    match load(scenario, sets, max_particles) {
        Ok(s) => {
            // Making the particles reads the files and evaluates the profiles.
            let made = match s.dimension {
                1 => described::<nebula::dim::DVec1>(&s),
                2 => described::<glam::DVec2>(&s),
                _ => described::<glam::DVec3>(&s),
            };
            let (n, plugins) = match made {
                Ok(m) => m,
                Err(e) => {
                    eprintln!("error: {}", region_error(scenario, &e));
                    return ExitCode::from(BAD_INPUT);
                }
            };
            println!(
                "{}: ok: {} particles in {}D, t = 0 to {}, {} output times, kernel {}, plug-ins: {}",
                scenario.display(),
                n,
                s.dimension,
                s.end_time,
                s.output_times().len(),
                s.hydro.kernel.name(),
                if plugins.is_empty() {
                    "none".to_string()
                } else {
                    plugins.join(", ")
                }
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(BAD_INPUT)
        }
    }
}

/// Prepare the output folder `out` on the first rank, which writes the outputs; whether
/// every rank may go on.
fn prepare(out: &std::path::Path, overwrite: bool) -> Result<(), ExitCode> {
    let ranks = Ranks::default();
    let prepared = if ranks.is_root() {
        nebula::run::prepare_output(out, overwrite)
    } else {
        Ok(())
    };
    if let Err(e) = &prepared {
        eprintln!("error: {e}");
    }
    if ranks.any(prepared.is_err()) {
        return Err(ExitCode::from(BAD_INPUT));
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    #[cfg(feature = "mpi")]
    let _universe = match nebula::mpi::start() {
        Ok(u) => u,
        Err(e) => {
            eprintln!("error: MPI: {e}");
            return ExitCode::FAILURE;
        }
    };
    match cli.command {
        Command::Render(request) => match render_command::command(&request) {
            Ok(path) => {
                println!("{}", path.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(BAD_INPUT)
            }
        },
        Command::Check {
            scenario,
            sets,
            max_particles,
        } => check(&scenario, &sets, max_particles),
        Command::Run {
            scenario,
            out,
            sets,
            threads,
            quiet,
            max_particles,
            max_steps,
            overwrite,
        } => {
            let s = match load(&scenario, &sets, max_particles) {
                Ok(s) => s,
                Err(e) => {
                    if Ranks::default().is_root() {
                        eprintln!("error: {e}");
                    }
                    return ExitCode::from(BAD_INPUT);
                }
            };
            if let Err(code) = start_threads(threads) {
                return code;
            }
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&s.name));
            if let Err(code) = prepare(&out, overwrite) {
                return code;
            }
            let opts = options(&out, quiet, max_steps);
            finish(run_scenario(s, &opts), &opts, &scenario)
        }
        Command::Resume {
            dir,
            threads,
            quiet,
            max_steps,
        } => {
            if let Err(code) = start_threads(threads) {
                return code;
            }
            let opts = options(&dir, quiet, max_steps);
            let file = dir.join(nebula::run::checkpoint::FILE);
            finish(nebula::run::resume(&file, &opts), &opts, &file)
        }
    }
}
