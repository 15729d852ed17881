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
    },
    /// Validate a scenario and say what it would run.
    Check {
        scenario: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
    },
    /// Draw a 2D CSV snapshot as a map by SPH interpolation, with cuts.
    Render(render_command::Request),
}

/// Exit code for a scenario that cannot be run as written.
const BAD_INPUT: u8 = 2;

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
        Command::Check { scenario, sets } => match scenario::load(&scenario, &sets) {
            Ok(s) => {
                let n = match s.dimension {
                    1 => init::particles::<nebula::dim::DVec1>(&s).len(),
                    2 => init::particles::<glam::DVec2>(&s).len(),
                    _ => init::particles::<glam::DVec3>(&s).len(),
                };
                println!(
                    "{}: ok: {} particles in {}D, t = 0 to {}, {} output times",
                    scenario.display(),
                    n,
                    s.dimension,
                    s.end_time,
                    s.output_times().len()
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
        } => {
            let s = match scenario::load(&scenario, &sets) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(BAD_INPUT);
                }
            };
            if let Some(n) = threads {
                if n == 0 {
                    eprintln!("error: --threads must be at least 1");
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
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
