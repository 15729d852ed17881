//! The `nebula` command: run or check a scenario, or draw a snapshot.

mod render_command;

use clap::{Parser, Subcommand};
use nebula::run::{ProgressMode, RunError, RunOptions, run_scenario};
use nebula::scenario::{self, init};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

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
        /// available holds at 1.5 KB per particle).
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

/// Load a scenario and refuse it, before any particle is made, when its regions would make
/// more than `max_particles`.
fn load(
    file: &std::path::Path,
    sets: &[String],
    max_particles: Option<usize>,
) -> Result<scenario::Scenario, String> {
    let s = scenario::load(file, sets).map_err(|e| e.to_string())?;
    let (limit, why) = match max_particles {
        Some(n) => (n, "--max-particles"),
        None => (
            nebula::run::default_max_particles(),
            "the memory available at 1.5 KB per particle; see --max-particles",
        ),
    };
    let estimate = scenario::validate::estimated_total(&s);
    if estimate > limit as f64 {
        let place = std::fs::read_to_string(file)
            .ok()
            .and_then(|src| {
                scenario::locate::locate(&src, &scenario::locate::Path::default().field("regions"))
            })
            .map_or(String::new(), |(line, col)| format!(":{line}:{col}"));
        return Err(format!(
            "{}{place}: regions: the regions would make about {estimate:.3e} particles, above {limit} ({why})",
            file.display()
        ));
    }
    Ok(s)
}

/// The particle count and the plug-ins of a scenario, without running it.
fn described<V: nebula::dim::Vector>(
    s: &scenario::Scenario,
) -> Result<(usize, Vec<&'static str>), String> {
    let plugins = nebula::run::registry::plugins::<V>(s);
    Ok((
        init::particles::<V>(s)?.len(),
        plugins.iter().map(|p| p.name()).collect(),
    ))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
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
        } => match load(&scenario, &sets, max_particles) {
            Ok(s) => {
                let made = match s.dimension {
                    1 => described::<nebula::dim::DVec1>(&s),
                    2 => described::<glam::DVec2>(&s),
                    _ => described::<glam::DVec3>(&s),
                };
                let (n, plugins) = match made {
                    Ok(m) => m,
                    Err(e) => {
                        eprintln!("error: {}: {e}", scenario.display());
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
        },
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
                    eprintln!("error: {e}");
                    return ExitCode::from(BAD_INPUT);
                }
            };
            if let Some(n) = threads {
                if !(1..=MAX_THREADS).contains(&n) {
                    eprintln!("error: --threads {n}: expected 1..={MAX_THREADS}");
                    return ExitCode::from(BAD_INPUT);
                }
                if let Err(e) = rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                {
                    eprintln!("error: cannot start {n} threads: {e}");
                    return ExitCode::FAILURE;
                }
            }
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&s.name));
            if let Err(e) = nebula::run::prepare_output(&out, overwrite) {
                eprintln!("error: {e}");
                return ExitCode::from(BAD_INPUT);
            }
            let progress = if quiet {
                ProgressMode::Quiet
            } else if std::io::stderr().is_terminal() {
                ProgressMode::Bar
            } else {
                ProgressMode::Lines
            };
            let opts = RunOptions {
                out: Some(out.clone()),
                progress,
                max_steps,
            };
            match run_scenario(s, &opts) {
                Ok(report) => {
                    print!("{}", report.text());
                    println!("  outputs in {}", out.display());
                    ExitCode::SUCCESS
                }
                Err(RunError::Unphysical(report)) => {
                    print!("{}", report.text());
                    eprintln!("error: {}", RunError::Unphysical(report));
                    ExitCode::FAILURE
                }
                Err(RunError::Input(e)) => {
                    eprintln!("error: {}: {e}", scenario.display());
                    ExitCode::from(BAD_INPUT)
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
