//! Scenarios: the RON schema, loading with clear errors, overrides and initial conditions.

pub mod init;
pub mod locate;
pub mod overrides;
pub mod profile;
pub mod quantity;
pub mod ron_value;
pub mod schema;
pub mod validate;

pub use crate::expression;
pub use crate::io::units;
pub use schema::*;

use locate::locate;
use std::fmt;
use std::path::{Path as FsPath, PathBuf};

/// Why a scenario cannot be run. Every variant names the file and, where it can, the line
/// and column.
#[derive(Debug)]
pub enum ScenarioError {
    Read {
        file: PathBuf,
        error: std::io::Error,
    },
    Syntax {
        file: PathBuf,
        line: usize,
        col: usize,
        message: String,
    },
    Override {
        file: PathBuf,
        error: overrides::OverrideError,
    },
    Invalid {
        file: PathBuf,
        problems: Vec<LocatedProblem>,
    },
}

/// A validation problem with its place in the file.
#[derive(Debug, Clone)]
pub struct LocatedProblem {
    pub line: Option<(usize, usize)>,
    pub path: String,
    pub message: String,
    pub from_command_line: bool,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Read { file, error } => {
                write!(f, "{}: cannot read the scenario: {error}", file.display())
            }
            ScenarioError::Syntax {
                file,
                line,
                col,
                message,
            } => write!(f, "{}:{line}:{col}: {message}", file.display()),
            ScenarioError::Override { file, error } => write!(
                f,
                "{}: --set {}: {}",
                file.display(),
                error.arg,
                error.message
            ),
            ScenarioError::Invalid { file, problems } => {
                for (k, p) in problems.iter().enumerate() {
                    if k > 0 {
                        writeln!(f)?;
                    }
                    write!(f, "{}", file.display())?;
                    if let Some((line, col)) = p.line {
                        write!(f, ":{line}:{col}")?;
                    }
                    write!(f, ": {}: {}", p.path, p.message)?;
                    if p.from_command_line {
                        write!(f, " (set on the command line)")?;
                    }
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Parse, override and validate the scenario held in `source` (read from `file`).
pub fn parse(file: &FsPath, source: &str, sets: &[String]) -> Result<Scenario, ScenarioError> {
    let parsed: Scenario = ron::from_str(source).map_err(|e| ScenarioError::Syntax {
        file: file.to_path_buf(),
        line: e.span.start.line,
        col: e.span.start.col,
        message: e.code.to_string(),
    })?;
    let mut scenario = if sets.is_empty() {
        parsed
    } else {
        let mut doc = serde_json::to_value(&parsed).expect("a scenario is plain data");
        overrides::apply(&mut doc, sets).map_err(|error| ScenarioError::Override {
            file: file.to_path_buf(),
            error,
        })?;
        serde_json::from_value(doc).map_err(|e| ScenarioError::Override {
            file: file.to_path_buf(),
            error: overrides::OverrideError {
                arg: sets.join(" "),
                message: e.to_string(),
            },
        })?
    };
    resolve_files(&mut scenario, file.parent().unwrap_or(FsPath::new("")));
    scenario.hydro.viscosity.resolve(scenario.dimension.into());
    // One adiabatic index for the ideal gas: an `eos: Some(IdealGas(gamma))` is the `gamma`.
    if let Some(Eos::IdealGas { gamma }) = scenario.eos {
        scenario.gamma = gamma;
    }
    let problems = validate::validate(&scenario);
    if problems.is_empty() {
        return Ok(scenario);
    }
    let set_paths: Vec<String> = sets
        .iter()
        .filter_map(|s| s.split_once('=').map(|(k, _)| k.to_string()))
        .collect();
    Err(ScenarioError::Invalid {
        file: file.to_path_buf(),
        problems: problems
            .into_iter()
            .map(|p| {
                let dotted = p.path.to_string().replace('[', ".").replace(']', "");
                LocatedProblem {
                    line: locate(source, &p.path),
                    path: p.path.to_string(),
                    message: p.message,
                    from_command_line: set_paths.iter().any(|s| dotted.starts_with(s.as_str())),
                }
            })
            .collect(),
    })
}

/// Make the relative paths of file regions relative to `base` (the scenario's folder), and
/// absolute, so that the resolved scenario written beside the outputs names the same files.
fn resolve_files(s: &mut Scenario, base: &FsPath) {
    for r in &mut s.regions {
        if let Shape::FromFile { path } = &mut r.shape {
            let joined = base.join(&*path);
            let full = std::path::absolute(&joined).unwrap_or(joined);
            *path = full.to_string_lossy().into_owned();
        }
    }
}

/// Read and [`parse`] a scenario file.
pub fn load(file: &FsPath, sets: &[String]) -> Result<Scenario, ScenarioError> {
    let bytes = std::fs::read(file).map_err(|error| ScenarioError::Read {
        file: file.to_path_buf(),
        error,
    })?;
    let source = String::from_utf8(bytes).map_err(|e| {
        let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
        let col = 1 + good.iter().rev().take_while(|&&b| b != b'\n').count();
        ScenarioError::Syntax {
            file: file.to_path_buf(),
            line,
            col,
            message: "the file is not UTF-8 text".into(),
        }
    })?;
    parse(file, &source, sets)
}

fn round12(t: f64) -> f64 {
    format!("{t:.12e}").parse().unwrap_or(t)
}

impl Scenario {
    /// The scenario's `eos`, or the ideal gas of its `gamma`.
    pub fn equation_of_state(&self) -> EquationOfState {
        EquationOfState::new(self.gamma, self.eos)
    }

    /// The resolved scenario as RON, every default filled in: a run can be repeated from it.
    pub fn to_ron(&self) -> String {
        let config = ron::ser::PrettyConfig::new().struct_names(true);
        ron::ser::to_string_pretty(self, config).expect("a scenario is plain data")
    }

    /// Snapshot times in `(0, end_time]`, sorted, the end time last.
    pub fn output_times(&self) -> Vec<f64> {
        let mut times: Vec<f64> = self
            .outputs
            .times
            .iter()
            .copied()
            .filter(|&t| t > 0.0 && t < self.end_time)
            .collect();
        if let Some(every) = self.outputs.every {
            let n = (self.end_time / every).floor() as u64;
            // Rounded to 12 digits, so that 3 x 0.1 lands on 0.3.
            times.extend(
                (1..=n)
                    .map(|k| round12(k as f64 * every))
                    .filter(|&t| t < self.end_time * (1.0 - 1e-12)),
            );
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        times.push(self.end_time);
        times
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"Scenario(
    name: "tube",
    dimension: 1,
    end_time: 0.2,
    regions: [
        (shape: Box(min: [0.0], max: [0.5]), spacing: 0.01,
         state: (density: 1.0, velocity: [0.0], pressure: 1.0)),
        (shape: Box(min: [0.5], max: [1.0]), spacing: 0.02,
         state: (density: 0.125, velocity: [0.0], pressure: 0.1)),
    ],
    outputs: (every: Some(0.05)),
)"#;

    fn parse_str(src: &str, sets: &[&str]) -> Result<Scenario, ScenarioError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        parse(FsPath::new("t.ron"), src, &sets)
    }

    #[test]
    fn defaults_are_filled_and_survive_a_round_trip() {
        let s = parse_str(GOOD, &[]).unwrap();
        assert_eq!(s.gamma, 1.4);
        assert_eq!(s.hydro.viscosity.alpha, 1.0);
        let again = parse_str(&s.to_ron(), &[]).unwrap();
        assert_eq!(s, again);
        assert_eq!(s.output_times(), vec![0.05, 0.1, 0.15, 0.2]);
    }

    #[test]
    fn left_out_the_integrator_is_block_steps_and_beta_follows_the_dimension() {
        let s = parse_str(GOOD, &[]).unwrap();
        assert!(s.integrator.is_block() && s.integrator.limiter() == 2);
        assert_eq!(
            (s.integrator.courant(), s.integrator.signal()),
            (0.6, crate::integrator::CourantSignal::Pairwise)
        );
        assert_eq!(s.hydro.viscosity.beta, Some(0.5));
        assert!(s.to_ron().contains("beta: 0.5"), "{}", s.to_ron());
        let three = r#"Scenario(name: "box", dimension: 3, end_time: 0.1,
            regions: [(shape: Box(min: [0.0, 0.0, 0.0], max: [1.0, 1.0, 1.0]), spacing: 0.1,
                       state: (density: 1.0, velocity: [0.0, 0.0, 0.0], pressure: 1.0))],
            outputs: (every: None))"#;
        let s = parse_str(three, &[]).unwrap();
        assert_eq!(s.hydro.viscosity.beta, Some(2.0));
        // Given, in the file or on the command line, it is kept in any dimension.
        let given = three.replace(
            "outputs:",
            "hydro: (viscosity: (beta: 1)), integrator: Rk2(), outputs:",
        );
        let s = parse_str(&given, &[]).unwrap();
        assert_eq!(s.hydro.viscosity.beta, Some(1.0));
        assert_eq!(s.integrator, crate::integrator::Integrator::paper());
        let s = parse_str(three, &["hydro.viscosity.beta=0.25"]).unwrap();
        assert_eq!(s.hydro.viscosity.beta, Some(0.25));
        let e = parse_str(three, &["hydro.viscosity.beta=\"x\""]).unwrap_err();
        assert!(e.to_string().contains("a number"), "{e}");
    }

    #[test]
    fn overrides_change_settings_and_are_validated() {
        let s = parse_str(
            GOOD,
            &["hydro.viscosity.alpha=0.5", "regions.1.state.density=0.25"],
        )
        .unwrap();
        assert_eq!(s.hydro.viscosity.alpha, 0.5);
        assert_eq!(s.regions[1].state.as_ref().unwrap().density, 0.25.into());
        let e = parse_str(GOOD, &["gamma=0.9"]).unwrap_err().to_string();
        assert!(
            e.contains("gamma must be > 1") && e.contains("command line"),
            "{e}"
        );
    }

    #[test]
    fn problems_name_file_line_and_setting() {
        let bad = GOOD.replace("density: 0.125", "density: -0.125");
        let e = parse_str(&bad, &[]).unwrap_err().to_string();
        assert_eq!(
            e,
            "t.ron:9:27: regions[1].state.density: density must be > 0, got -0.125"
        );
        let e = parse_str(&GOOD.replace("spacing: 0.02", "spcing: 0.02"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("t.ron:8:") && e.contains("spcing"), "{e}");
    }
}
