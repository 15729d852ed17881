//! What is wrong with a setting, and where: the path into the scenario that a message names
//! (`regions[1].state.density`), and the checks every section's `problems` shares. Each
//! settings type checks itself beside its definition; the scenario composes them and turns a
//! path into the file's line and column.

use std::fmt;

/// One step of a path into the scenario: a field name or a list index.
#[derive(Clone, Debug, PartialEq)]
pub enum Key {
    Field(&'static str),
    Index(usize),
}

/// A path such as `regions[1].state.density`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Path(pub Vec<Key>);

impl Path {
    pub fn field(&self, name: &'static str) -> Path {
        let mut p = self.clone();
        p.0.push(Key::Field(name));
        p
    }

    pub fn index(&self, i: usize) -> Path {
        let mut p = self.clone();
        p.0.push(Key::Index(i));
        p
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, key) in self.0.iter().enumerate() {
            match key {
                Key::Field(name) if k == 0 => write!(f, "{name}")?,
                Key::Field(name) => write!(f, ".{name}")?,
                Key::Index(i) => write!(f, "[{i}]")?,
            }
        }
        Ok(())
    }
}

/// One thing wrong with a scenario, at a path into it.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub path: Path,
    pub message: String,
}

/// A number as a message shows it: plain when moderate, in exponent form otherwise (so that
/// 1e308 is not printed with 300 digits).
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `a < b`, false when either is NaN.
pub fn below(a: f64, b: f64) -> bool {
    a < b
}

pub fn positive(out: &mut Vec<Problem>, path: Path, what: &str, value: f64) {
    if !(value.is_finite() && value > 0.0) {
        out.push(Problem {
            path,
            message: format!("{what} must be > 0, got {}", num(value)),
        });
    }
}

pub fn non_negative(out: &mut Vec<Problem>, path: Path, what: &str, value: f64) {
    if !(value.is_finite() && value >= 0.0) {
        out.push(Problem {
            path,
            message: format!("{what} must be >= 0, got {}", num(value)),
        });
    }
}

pub fn length(out: &mut Vec<Problem>, path: Path, what: &str, got: usize, dim: usize) -> bool {
    if got != dim {
        out.push(Problem {
            path,
            message: format!("{what} needs {dim} entries (dimension {dim}), got {got}"),
        });
        return false;
    }
    true
}

/// Most bins, rings x sectors, or modes a measurement may ask for.
pub const MAX_BINS: usize = 1_000_000;

pub fn bins_in_range(out: &mut Vec<Problem>, path: Path, bins: usize) {
    if !(1..=MAX_BINS).contains(&bins) {
        out.push(Problem {
            path,
            message: format!("bins must be in 1..={MAX_BINS}, got {bins}"),
        });
    }
}

pub fn ordered(out: &mut Vec<Problem>, path: Path, what: &str, (lo, hi): (f64, f64)) {
    if !(below(lo, hi) && (hi - lo).is_finite()) {
        out.push(Problem {
            path,
            message: format!("{what} must be finite with min < max, got ({lo}, {hi})"),
        });
    }
}
