//! Profiles: a region's state as functions of the position.
//!
//! A [`Quantity`] is a number or an expression ([`super::expression`]) of `x, y, z` (the
//! particle's coordinates; absent axes are 0), `r` (its distance from the state's `centre`,
//! in the scenario's dimension: spherical in 3D) and `phi` (its polar angle about the centre
//! in the x-y plane, `atan2(y - c_y, x - c_x)`), and of the scenario's `definitions`, named
//! expressions of the same variables. Each is evaluated once per particle at set-up.

use super::expression::{Expression, ParseError, clipped};
use super::quantity::Quantity;
use super::schema::{Rotation, State};
use std::collections::BTreeMap;

/// The position variables, in slot order; the definitions follow them.
pub const POSITION: [&str; 5] = ["x", "y", "z", "r", "phi"];

/// A quantity ready to evaluate.
#[derive(Clone, Debug)]
enum Compiled {
    Value(f64),
    Expression(Expression),
}

impl Compiled {
    fn eval(&self, vars: &[f64]) -> f64 {
        match self {
            Compiled::Value(v) => *v,
            Compiled::Expression(e) => e.eval(vars),
        }
    }
}

/// Why a profile cannot be built: the field (`density`, `velocity[1]`, a definition's name)
/// and the problem.
#[derive(Clone, Debug, PartialEq)]
pub struct ProfileError {
    /// Where, relative to the state (`density`) or, for a definition, `definitions.<name>`.
    pub field: String,
    pub message: String,
}

/// The scenario's definitions, parsed and ordered so that each comes after those it uses.
#[derive(Clone, Debug, Default)]
pub struct Definitions {
    names: Vec<String>,
    /// `(slot of the definition, expression)`, in evaluation order.
    order: Vec<(usize, Expression)>,
}

impl Definitions {
    pub fn new(defs: &BTreeMap<String, String>) -> Result<Self, ProfileError> {
        let names: Vec<String> = defs.keys().cloned().collect();
        let mut parsed = Vec::new();
        for (name, text) in defs {
            let field = format!("definitions.{name}");
            if POSITION.contains(&name.as_str())
                || ["pi", "e"].contains(&name.as_str())
                || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                || name.starts_with(|c: char| c.is_ascii_digit())
                || name.is_empty()
            {
                return Err(ProfileError {
                    field,
                    message: format!(
                        "`{name}` cannot be defined: a name is letters, digits and '_', not a \
                         position variable ({}) nor pi or e",
                        POSITION.join(", ")
                    ),
                });
            }
            let e = Expression::parse(text, &|n| slot(&names, n)).map_err(|e| ProfileError {
                field: field.clone(),
                message: describe(text, &e),
            })?;
            parsed.push(e);
        }
        // Depth-first order; a definition met again while its own uses are open is a cycle.
        #[derive(Clone, Copy, PartialEq)]
        enum Mark {
            New,
            Open,
            Done,
        }
        fn visit(
            k: usize,
            parsed: &[Expression],
            marks: &mut [Mark],
            order: &mut Vec<usize>,
            names: &[String],
        ) -> Result<(), ProfileError> {
            match marks[k] {
                Mark::Done => return Ok(()),
                Mark::Open => {
                    return Err(ProfileError {
                        field: format!("definitions.{}", names[k]),
                        message: format!("`{}` is defined in terms of itself", names[k]),
                    });
                }
                Mark::New => {}
            }
            marks[k] = Mark::Open;
            for &s in &parsed[k].uses {
                if s >= POSITION.len() {
                    visit(s - POSITION.len(), parsed, marks, order, names)?;
                }
            }
            marks[k] = Mark::Done;
            order.push(k);
            Ok(())
        }
        let mut marks = vec![Mark::New; names.len()];
        let mut order = Vec::new();
        for k in 0..names.len() {
            visit(k, &parsed, &mut marks, &mut order, &names)?;
        }
        Ok(Definitions {
            order: order
                .into_iter()
                .map(|k| (POSITION.len() + k, parsed[k].clone()))
                .collect(),
            names,
        })
    }

    fn compile(&self, q: &Quantity, field: String) -> Result<Compiled, ProfileError> {
        match q {
            Quantity::Value(v) => Ok(Compiled::Value(*v)),
            Quantity::Expression(text) => Expression::parse(text, &|n| slot(&self.names, n))
                .map(Compiled::Expression)
                .map_err(|e| ProfileError {
                    field,
                    message: describe(text, &e),
                }),
        }
    }

    /// The variables at `x` (three coordinates) about `centre`: the position's, then every
    /// definition's.
    fn variables(&self, x: [f64; 3], centre: [f64; 3], dim: usize) -> Vec<f64> {
        let d: Vec<f64> = (0..3).map(|a| x[a] - centre[a]).collect();
        let r = d[..dim].iter().map(|c| c * c).sum::<f64>().sqrt();
        let phi = if dim >= 2 { d[1].atan2(d[0]) } else { 0.0 };
        let mut vars = vec![x[0], x[1], x[2], r, phi];
        vars.resize(POSITION.len() + self.names.len(), 0.0);
        for (s, e) in &self.order {
            vars[*s] = e.eval(&vars);
        }
        vars
    }
}

fn slot(names: &[String], n: &str) -> Option<usize> {
    POSITION.iter().position(|p| *p == n).or_else(|| {
        names
            .iter()
            .position(|d| d == n)
            .map(|k| POSITION.len() + k)
    })
}

fn describe(text: &str, e: &ParseError) -> String {
    format!("cannot read the expression \"{}\": {e}", clipped(text))
}

/// What a lattice site receives: density, specific internal energy, velocity (three axes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub density: f64,
    pub u: f64,
    pub velocity: [f64; 3],
}

/// A region's state, compiled.
#[derive(Clone, Debug)]
pub struct Profile {
    defs: Definitions,
    density: Compiled,
    /// Pressure (true) or internal energy (false).
    energy: (Compiled, bool),
    velocity: Vec<Compiled>,
    centre: [f64; 3],
    dim: usize,
    gamma: f64,
    rotation: Option<Rotation>,
}

impl Profile {
    /// Compile `state`; it must give exactly one of `pressure` and `internal_energy`.
    pub fn new(
        state: &State,
        defs: &Definitions,
        dim: usize,
        gamma: f64,
    ) -> Result<Self, ProfileError> {
        let energy = match (&state.pressure, &state.internal_energy) {
            (Some(p), None) => (defs.compile(p, "pressure".into())?, true),
            (None, Some(u)) => (defs.compile(u, "internal_energy".into())?, false),
            (Some(_), Some(_)) => {
                return Err(ProfileError {
                    field: "internal_energy".into(),
                    message: "give pressure or internal_energy, not both".into(),
                });
            }
            (None, None) => {
                return Err(ProfileError {
                    field: "pressure".into(),
                    message: "the state needs pressure or internal_energy".into(),
                });
            }
        };
        let velocity = state
            .velocity
            .iter()
            .enumerate()
            .map(|(a, q)| defs.compile(q, format!("velocity[{a}]")))
            .collect::<Result<_, _>>()?;
        let mut centre = [0.0; 3];
        for (c, v) in centre.iter_mut().zip(&state.centre) {
            *c = *v;
        }
        Ok(Profile {
            defs: defs.clone(),
            density: defs.compile(&state.density, "density".into())?,
            energy,
            velocity,
            centre,
            dim,
            gamma,
            rotation: state.rotation.clone(),
        })
    }

    /// The state at `x`, or the field that is not a positive density, a non-negative energy
    /// or a finite velocity there.
    pub fn at(&self, x: [f64; 3]) -> Result<Sample, ProfileError> {
        let vars = self.defs.variables(x, self.centre, self.dim);
        let at = || {
            let coords: Vec<String> = x[..self.dim].iter().map(|c| format!("{c}")).collect();
            format!("at ({})", coords.join(", "))
        };
        let density = self.density.eval(&vars);
        if !(density.is_finite() && density > 0.0) {
            return Err(ProfileError {
                field: "density".into(),
                message: format!("density must be > 0, got {density} {}", at()),
            });
        }
        let (energy, is_pressure) = &self.energy;
        let e = energy.eval(&vars);
        let (name, u) = if *is_pressure {
            ("pressure", e / ((self.gamma - 1.0) * density))
        } else {
            ("internal_energy", e)
        };
        if !(e.is_finite() && e >= 0.0 && u.is_finite()) {
            return Err(ProfileError {
                field: name.into(),
                message: format!("{name} must be >= 0, got {e} {}", at()),
            });
        }
        let mut velocity = [0.0; 3];
        for (a, q) in self.velocity.iter().enumerate() {
            velocity[a] = q.eval(&vars);
            if !velocity[a].is_finite() {
                return Err(ProfileError {
                    field: format!("velocity[{a}]"),
                    message: format!("velocity must be finite, got {} {}", velocity[a], at()),
                });
            }
        }
        if let Some(rot) = &self.rotation
            && self.dim >= 2
        {
            let w = rot.velocity_at([x[0], x[1]]);
            velocity[0] += w[0];
            velocity[1] += w[1];
        }
        Ok(Sample {
            density,
            u,
            velocity,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(density: &str, pressure: Option<Quantity>, u: Option<Quantity>) -> State {
        State {
            density: Quantity::Expression(density.into()),
            velocity: vec![Quantity::Expression("-y * w".into()), 0.5.into()],
            pressure,
            internal_energy: u,
            rotation: None,
            centre: vec![1.0, 1.0],
        }
    }

    fn defs(pairs: &[(&str, &str)]) -> Result<Definitions, ProfileError> {
        Definitions::new(
            &pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    }

    #[test]
    fn a_profile_evaluates_position_variables_and_definitions() {
        let d = defs(&[("w", "2 * k"), ("k", "r^2")]).unwrap();
        let s = state("1 + x", Some(Quantity::Value(0.4)), None);
        let p = Profile::new(&s, &d, 2, 1.4).unwrap();
        // x = (2, 1): r = 1 about (1, 1), phi = 0, k = 1, w = 2.
        let q = p.at([2.0, 1.0, 0.0]).unwrap();
        assert_eq!(q.density, 3.0);
        assert!((q.u - 0.4 / (0.4 * 3.0)).abs() < 1e-15);
        assert_eq!(q.velocity, [-2.0, 0.5, 0.0]);
        let phi = Profile::new(&state("1", None, Some("phi".into())), &d, 2, 1.4).unwrap();
        let up = phi.at([1.0, 2.0, 0.0]).unwrap().u;
        assert!((up - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }

    #[test]
    fn definitions_refuse_cycles_unknown_names_and_reserved_names() {
        let cycle = defs(&[("a", "b + 1"), ("b", "2 * a")]).unwrap_err();
        assert_eq!(cycle.field, "definitions.a");
        assert!(cycle.message.contains("in terms of itself"), "{cycle:?}");
        let unknown = defs(&[("a", "q")]).unwrap_err();
        assert_eq!(
            unknown.message,
            "cannot read the expression \"q\": at character 1: unknown name `q`"
        );
        assert!(defs(&[("r", "1")]).is_err());
        assert!(defs(&[("2a", "1")]).is_err());
    }

    #[test]
    fn a_bad_value_names_the_field_and_the_place() {
        let d = defs(&[("w", "1")]).unwrap();
        let p = Profile::new(&state("1 - x", None, Some(1.0.into())), &d, 2, 1.4).unwrap();
        let e = p.at([2.0, 0.5, 0.0]).unwrap_err();
        assert_eq!(e.field, "density");
        assert_eq!(e.message, "density must be > 0, got -1 at (2, 0.5)");
        let both = state("1", Some(1.0.into()), Some(1.0.into()));
        assert_eq!(
            Profile::new(&both, &d, 2, 1.4).unwrap_err().field,
            "internal_energy"
        );
        let neither = state("1", None, None);
        assert!(Profile::new(&neither, &d, 2, 1.4).is_err());
    }
}
