//! The time integrator's settings, the scenario's `integrator` section: a resource the
//! step's systems read.

use crate::problem::{Path, Problem, num, positive};
use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Serialize};

/// The time integrator and its step control. Both take the step
/// `dt = min_i min(courant h_i / v_sig,i, acceleration sqrt(h_i / |a_i|), energy u_i / |du_i/dt|)`
/// ([`crate::systems::timestep`]), with the signal speed `v_sig,i` of [`CourantSignal`].
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Integrator {
    /// Second-order Runge-Kutta (midpoint), the paper's: two evaluations of the derivatives
    /// per step.
    Rk2 {
        #[serde(default = "default_courant")]
        courant: f64,
        #[serde(default = "default_acceleration")]
        acceleration: f64,
        /// `C_u`: a cooling particle loses at most this fraction of its `u` in a step.
        #[serde(default = "default_energy")]
        energy: f64,
        #[serde(default = "default_min_dt")]
        min_dt: f64,
        #[serde(default)]
        signal: CourantSignal,
    },
    /// Kick-drift-kick leapfrog with a global step (or individual ones, `block: true`), as
    /// Gadget-2, SWIFT and Phantom: one evaluation of the derivatives per step, at the drifted
    /// positions with the velocities and energies predicted to the end of the step.
    Leapfrog {
        #[serde(default = "default_leapfrog_courant")]
        courant: f64,
        #[serde(default = "default_acceleration")]
        acceleration: f64,
        #[serde(default = "default_energy")]
        energy: f64,
        #[serde(default = "default_min_dt")]
        min_dt: f64,
        #[serde(default = "pairwise")]
        signal: CourantSignal,
        /// Individual time steps in power-of-two bins ([`crate::blocks`]): each particle takes
        /// its own step, and an evaluation computes only the particles whose step ends.
        #[serde(default)]
        block: bool,
        /// With `block`: a particle's step is at most `2^limiter` times any neighbour's
        /// (Saitoh & Makino 2009; 2 as SWIFT). 0 keeps neighbours on one step and solves the
        /// density of the inactive ones afresh, which strong shocks need for their jump
        /// conditions ([`crate::blocks`]).
        #[serde(default = "default_limiter")]
        limiter: u32,
    },
}

fn default_limiter() -> u32 {
    2
}

/// The signal speed of the Courant condition.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum CourantSignal {
    /// The paper's (Monaghan 1992): `v_sig,i = c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)`.
    #[default]
    Viscous,
    /// Monaghan (1997), as SWIFT and Phantom: the fastest signal between `i` and a neighbour,
    /// `v_sig,i = max_j (c_i + c_j - 3 min(0, v_ij . x_ij / r_ij))`.
    Pairwise,
}

fn default_courant() -> f64 {
    0.3
}
/// With the pairwise signal (`2c` at rest) this is Phantom's `C_cour = 0.3` on its `v_sig = c`
/// at rest: `dt = 0.3 h / c`.
fn default_leapfrog_courant() -> f64 {
    0.6
}
fn pairwise() -> CourantSignal {
    CourantSignal::Pairwise
}
fn default_acceleration() -> f64 {
    0.25
}
fn default_energy() -> f64 {
    0.3
}
fn default_min_dt() -> f64 {
    1e-12
}

impl Integrator {
    /// The paper's `Rk2(courant: 0.3)`, with its signal speed and the default factors.
    pub fn paper() -> Self {
        Integrator::Rk2 {
            courant: default_courant(),
            acceleration: default_acceleration(),
            energy: default_energy(),
            min_dt: default_min_dt(),
            signal: CourantSignal::Viscous,
        }
    }

    /// The Courant factor `C_cour`.
    pub fn courant(&self) -> f64 {
        match self {
            Integrator::Rk2 { courant, .. } | Integrator::Leapfrog { courant, .. } => *courant,
        }
    }

    /// The acceleration factor `C_acc`.
    pub fn acceleration(&self) -> f64 {
        match self {
            Integrator::Rk2 { acceleration, .. } | Integrator::Leapfrog { acceleration, .. } => {
                *acceleration
            }
        }
    }

    /// The energy factor `C_u`.
    pub fn energy(&self) -> f64 {
        match self {
            Integrator::Rk2 { energy, .. } | Integrator::Leapfrog { energy, .. } => *energy,
        }
    }

    /// A step below this stops the run as collapsed.
    pub fn min_dt(&self) -> f64 {
        match self {
            Integrator::Rk2 { min_dt, .. } | Integrator::Leapfrog { min_dt, .. } => *min_dt,
        }
    }

    /// The signal speed of the Courant condition.
    pub fn signal(&self) -> CourantSignal {
        match self {
            Integrator::Rk2 { signal, .. } | Integrator::Leapfrog { signal, .. } => *signal,
        }
    }

    pub fn is_rk2(&self) -> bool {
        matches!(self, Integrator::Rk2 { .. })
    }

    pub fn is_leapfrog(&self) -> bool {
        matches!(self, Integrator::Leapfrog { .. })
    }

    /// With individual time steps, the most bins a particle may be above its neighbours.
    pub fn limiter(&self) -> u32 {
        match self {
            Integrator::Leapfrog { limiter, .. } => *limiter,
            Integrator::Rk2 { .. } => default_limiter(),
        }
    }

    /// Individual time steps whose active particles' inactive neighbours get their density
    /// solved afresh: with `limiter: 0` ([`crate::blocks`]).
    pub fn refreshes_neighbours(&self) -> bool {
        self.is_block() && self.limiter() == 0
    }

    /// Individual (block) time steps.
    pub fn is_block(&self) -> bool {
        matches!(self, Integrator::Leapfrog { block: true, .. })
    }
}

/// A scenario that leaves `integrator` out gets `Leapfrog(courant: 0.6, block: true,
/// limiter: 2)`: individual time steps with SWIFT's limiter are on the run-time-against-error
/// front of BENCHMARKS.md in nine of its twelve measured problems and resolutions (Toro 5, the
/// vacuum fan, Sedov, the disk), the global leapfrog in six, the paper's RK2 in none.
/// `limiter: 0` is more accurate behind strong shocks and dearer around a gravitating
/// pile-up, so it stays a choice. The paper's scenarios write out its `Rk2(courant: 0.3)`.
impl Default for Integrator {
    fn default() -> Self {
        Integrator::Leapfrog {
            courant: default_leapfrog_courant(),
            acceleration: default_acceleration(),
            energy: default_energy(),
            min_dt: default_min_dt(),
            signal: CourantSignal::Pairwise,
            block: true,
            limiter: default_limiter(),
        }
    }
}

impl Integrator {
    /// What is wrong with the section at `at`: positive factors, a stable Courant number and an
    /// energy factor below 1.
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        let (courant, acceleration) = (self.courant(), self.acceleration());
        let (energy, min_dt) = (self.energy(), self.min_dt());
        positive(out, at.field("courant"), "courant", courant);
        if courant > 1.0 {
            out.push(Problem {
                path: at.field("courant"),
                message: format!("courant must be <= 1 for stability, got {}", num(courant)),
            });
        }
        positive(out, at.field("acceleration"), "acceleration", acceleration);
        positive(out, at.field("energy"), "energy", energy);
        if energy >= 1.0 {
            out.push(Problem {
                path: at.field("energy"),
                message: format!(
                    "energy must be < 1 (a step may not take all of a particle's u), got {}",
                    num(energy)
                ),
            });
        }
        positive(out, at.field("min_dt"), "min_dt", min_dt);
    }
}
