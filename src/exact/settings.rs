//! What a run is measured against, the scenario's `verify` section: an exact solution and
//! its states.

use crate::problem::{Path, Problem, bins_in_range, non_negative, num, ordered, positive};
use serde::{Deserialize, Serialize};

/// An exact solution to measure the run against.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Verify {
    /// The Riemann problem of two uniform states meeting at `x0` (a plane in 2D and 3D), errors
    /// on `interval` in x over the particles there (`v` is `v_x`).
    Riemann {
        left: Primitive,
        right: Primitive,
        x0: f64,
        interval: (f64, f64),
    },
    /// Gas `(density, pressure)` at rest for `x < edge`, vacuum beyond: the centred
    /// rarefaction. Errors of the y-averaged profile (in `bins` bins) on `interval`, the head
    /// position, and the spread across y of the density in the band `flat`.
    VacuumFan {
        density: f64,
        pressure: f64,
        edge: f64,
        interval: (f64, f64),
        #[serde(default = "default_bins")]
        bins: usize,
        #[serde(default)]
        flat: Option<(f64, f64)>,
    },
    /// A point explosion of `energy` at `centre` in cold gas of `density` at rest
    /// (Sedov-Taylor, [`crate::exact::Sedov`]): errors particle by particle at distances
    /// `interval` from the centre (`v` is the radial velocity; `u` outside the hot core, where
    /// the exact density is above 1% of `density`), and the shock radius (the peak of the
    /// density averaged in `bins` shells over the interval) against the exact one.
    Sedov {
        energy: f64,
        density: f64,
        centre: Vec<f64>,
        interval: (f64, f64),
        #[serde(default = "default_shells")]
        bins: usize,
    },
}

fn default_shells() -> usize {
    100
}

fn default_bins() -> usize {
    200
}

/// A 1D primitive state `(rho, v, p)`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Primitive {
    pub density: f64,
    pub velocity: f64,
    pub pressure: f64,
}

impl Verify {
    /// What is wrong with the section at `at` for a run of `dim` dimensions and `gamma`:
    /// physical states, ordered intervals and bins in range; and, when `out` holds no problem
    /// yet (the scenario is sound so far), an exact solution that exists and is finite.
    pub fn problems(&self, at: &Path, dim: usize, gamma: f64, out: &mut Vec<Problem>) {
        match self {
            Verify::Riemann {
                left,
                right,
                interval,
                ..
            } => {
                for (side, st) in [("left", left), ("right", right)] {
                    positive(out, at.field(side).field("density"), "density", st.density);
                    non_negative(
                        out,
                        at.field(side).field("pressure"),
                        "pressure",
                        st.pressure,
                    );
                    if !st.velocity.is_finite() {
                        out.push(Problem {
                            path: at.field(side).field("velocity"),
                            message: format!("velocity must be finite, got {}", num(st.velocity)),
                        });
                    }
                }
                ordered(out, at.field("interval"), "interval", *interval);
                let exact = super::Riemann::new(*left, *right, gamma);
                let star = exact.star;
                let finite = exact.vacuum.map_or(
                    star.p.is_finite()
                        && star.u.is_finite()
                        && star.rho_left.is_finite()
                        && star.rho_right.is_finite(),
                    |(a, b)| a.is_finite() && b.is_finite(),
                );
                if out.is_empty() && !finite {
                    out.push(Problem {
                        path: at.clone(),
                        message:
                            "the exact solution of these states is not finite (a value overflows)"
                                .into(),
                    });
                }
            }
            Verify::VacuumFan {
                density,
                pressure,
                interval,
                bins,
                flat,
                ..
            } => {
                positive(out, at.field("density"), "density", *density);
                positive(out, at.field("pressure"), "pressure", *pressure);
                ordered(out, at.field("interval"), "interval", *interval);
                if let Some(band) = flat {
                    ordered(out, at.field("flat"), "flat", *band);
                }
                bins_in_range(out, at.field("bins"), *bins);
            }
            Verify::Sedov {
                energy,
                density,
                centre,
                interval,
                bins,
            } => {
                positive(out, at.field("energy"), "energy", *energy);
                positive(out, at.field("density"), "density", *density);
                if centre.len() != dim || !centre.iter().all(|c| c.is_finite()) {
                    out.push(Problem {
                        path: at.field("centre"),
                        message: format!(
                            "centre must be {dim} finite coordinates, got {}",
                            centre.len()
                        ),
                    });
                }
                ordered(out, at.field("interval"), "interval", *interval);
                if interval.0 < 0.0 {
                    out.push(Problem {
                        path: at.field("interval"),
                        message: format!("a distance from the centre cannot be {}", interval.0),
                    });
                }
                bins_in_range(out, at.field("bins"), *bins);
                if out.is_empty()
                    && let Err(e) = super::Sedov::new(gamma, dim, *energy, *density)
                {
                    out.push(Problem {
                        path: at.clone(),
                        message: e,
                    });
                }
            }
        }
    }
}
