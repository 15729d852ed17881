//! The Sedov-Taylor point explosion (Sedov 1959; Kamm & Timmes 2007): energy `E` released at
//! a point (a line in 2D, a plane in 1D) of cold gas of density `rho0` at rest drives a
//! strong shock out to
//!
//! `R(t) = xi0 (E t^2 / rho0)^(1/(j+2))`, `E = alpha rho0 R^(j+2) / t^2`, `alpha = xi0^-(j+2)`
//!
//! in `j = 1, 2, 3` dimensions (planar, cylindrical, spherical; `E` per unit area in 1D, per unit
//! length in 2D, the energy on both sides of the plane in 1D). Behind the shock the flow is
//! self-similar in `lambda = r / R`: with `delta = 2/(j+2)` (`R ~ t^delta`),
//!
//! `v = (delta r / t) V(lambda)`, `rho = rho0 G(lambda)`, `p = rho0 (delta r / t)^2 P(lambda)`,
//!
//! and mass, momentum and entropy conservation become, in `s = ln lambda` with `' = d/ds`,
//! `g = ln G`, `q = ln P` and `Z = P / G`,
//!
//! `V' + (V - 1) g' = -j V`,
//! `delta (V - 1) V' + delta Z q' = V - delta V^2 - 2 delta Z`,
//! `delta (V - 1) (q' - gamma g') = 2 - 2 delta V`,
//!
//! started at the shock from the strong-shock jump (`V = P = 2/(gamma+1)`,
//! `G = (gamma+1)/(gamma-1)`) and integrated inward (RK4 in `s`) until `V` reaches its central
//! value `1/gamma`; inside that the flow is the hot, near-empty core (`p` uniform, `V = 1/gamma`,
//! `G` a power of `lambda`). `alpha` comes from the energy integral
//! `1 = sigma_j delta^2 xi0^(j+2) int_0^1 lambda^(j+1) (G V^2/2 + P/(gamma-1)) dlambda`
//! (`sigma_j = 2, 2 pi, 4 pi`), and the mass integral `j int_0^1 G lambda^(j-1) dlambda = 1`
//! checks the profile.

use crate::exact::settings::Primitive;

/// Step in `s = ln lambda` of the tabulated profile.
const STEP: f64 = 1e-3;
/// How far in (in `s`) the integration may go before `V` must have reached `1/gamma`.
const S_MIN: f64 = -40.0;

#[derive(Clone, Debug)]
pub struct Sedov {
    pub gamma: f64,
    pub dimension: usize,
    pub energy: f64,
    pub rho0: f64,
    /// `xi0`.
    xi0: f64,
    /// `(V, g, q)` at `s = -k STEP`, from the shock (`k = 0`) in.
    table: Vec<[f64; 3]>,
    /// `dg/ds` where the table ends (the core's power of `lambda`).
    core_slope: f64,
}

/// `(V', g', q')` of the similarity equations.
fn slopes([v, g, q]: [f64; 3], gamma: f64, j: f64) -> [f64; 3] {
    let delta = 2.0 / (j + 2.0);
    let z = (q - g).exp();
    let w = v - 1.0;
    let gs = (v - delta * v * v - 2.0 * delta * z + delta * w * j * v
        - z * (2.0 - 2.0 * delta * v) / w)
        / (delta * (gamma * z - w * w));
    let vs = -j * v - w * gs;
    let qs = (2.0 - 2.0 * delta * v) / (delta * w) + gamma * gs;
    [vs, gs, qs]
}

fn rk4(y: [f64; 3], h: f64, gamma: f64, j: f64) -> [f64; 3] {
    let at = |y: [f64; 3], k: [f64; 3], f: f64| [0, 1, 2].map(|n| y[n] + f * h * k[n]);
    let k1 = slopes(y, gamma, j);
    let k2 = slopes(at(y, k1, 0.5), gamma, j);
    let k3 = slopes(at(y, k2, 0.5), gamma, j);
    let k4 = slopes(at(y, k3, 1.0), gamma, j);
    [0, 1, 2].map(|n| y[n] + h / 6.0 * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]))
}

impl Sedov {
    /// The solution for `gamma` in `dimension` (1-3), or why there is none: the inward
    /// integration must reach the centre (it does for the usual `gamma` from 1.3 to 3).
    pub fn new(gamma: f64, dimension: usize, energy: f64, rho0: f64) -> Result<Sedov, String> {
        // Written so that a NaN fails.
        let valid = (1..=3).contains(&dimension) && gamma > 1.0 && energy > 0.0 && rho0 > 0.0;
        if !valid {
            return Err(format!(
                "the Sedov solution needs a dimension 1-3, gamma > 1, energy > 0 and density \
                 > 0 (got {dimension}, {gamma}, {energy}, {rho0})"
            ));
        }
        let j = dimension as f64;
        let mut y = [
            2.0 / (gamma + 1.0),
            ((gamma + 1.0) / (gamma - 1.0)).ln(),
            (2.0 / (gamma + 1.0)).ln(),
        ];
        let mut table = vec![y];
        while (y[0] * gamma - 1.0).abs() > 1e-9 {
            y = rk4(y, -STEP, gamma, j);
            if !y.iter().all(|v| v.is_finite()) || table.len() as f64 * STEP > -S_MIN {
                return Err(format!(
                    "no Sedov similarity solution found for gamma {gamma} in {dimension}D (the \
                     integration from the shock does not reach the centre)"
                ));
            }
            table.push(y);
        }
        let core_slope = slopes(y, gamma, j)[1];
        let mut sedov = Sedov {
            gamma,
            dimension,
            energy,
            rho0,
            xi0: 1.0,
            table,
            core_slope,
        };
        let delta = 2.0 / (j + 2.0);
        let sigma = [2.0, 2.0 * std::f64::consts::PI, 4.0 * std::f64::consts::PI][dimension - 1];
        let energy_integral = sedov.integral(|v, g, p, lambda| {
            lambda.powf(j + 1.0) * (0.5 * g * v * v + p / (gamma - 1.0))
        });
        sedov.xi0 = (sigma * delta * delta * energy_integral).powf(-1.0 / (j + 2.0));
        Ok(sedov)
    }

    /// `alpha` of `E = alpha rho0 R^(j+2) / t^2`.
    pub fn alpha(&self) -> f64 {
        self.xi0.powi(-(self.dimension as i32 + 2))
    }

    /// The shock radius at `t`.
    pub fn radius(&self, t: f64) -> f64 {
        self.xi0 * (self.energy * t * t / self.rho0).powf(1.0 / (self.dimension as f64 + 2.0))
    }

    /// `int_0^1 f(V, G, P, lambda) dlambda` over the profile: Simpson's rule in `s` on the
    /// table, and on the core (`V = 1/gamma`, `P lambda^2` constant, `G` its power law) from
    /// the table's end 40 further in `s`, where every integrand here is below round-off.
    fn integral(&self, f: impl Fn(f64, f64, f64, f64) -> f64) -> f64 {
        let term = |k: usize| {
            let s = -(k as f64) * STEP;
            let (v, g, p) = self.similarity(s);
            f(v, g, p, s.exp()) * s.exp()
        };
        let n = (self.table.len() + (40.0 / STEP) as usize) / 2 * 2;
        let inner: f64 = (1..n)
            .map(|k| if k % 2 == 1 { 4.0 } else { 2.0 } * term(k))
            .sum();
        STEP / 3.0 * (term(0) + inner + term(n))
    }

    /// `(V, G, P)` at `s = ln lambda <= 0`.
    fn similarity(&self, s: f64) -> (f64, f64, f64) {
        let x = -s / STEP;
        let last = self.table.len() - 1;
        let [v, g, q] = if x >= last as f64 {
            let [_, g, q] = self.table[last];
            let ds = s + last as f64 * STEP;
            [1.0 / self.gamma, g + self.core_slope * ds, q - 2.0 * ds]
        } else {
            let k = x as usize;
            let f = x - k as f64;
            let (a, b) = (self.table[k], self.table[k + 1]);
            [0, 1, 2].map(|n| a[n] + f * (b[n] - a[n]))
        };
        (v, g.exp(), q.exp())
    }

    /// `(rho, v_r, p)` at distance `r` from the centre at `t > 0` (the cold gas at rest
    /// outside the shock).
    pub fn at(&self, r: f64, t: f64) -> Primitive {
        let radius = self.radius(t);
        if t.is_nan() || t <= 0.0 || r >= radius {
            return Primitive {
                density: self.rho0,
                velocity: 0.0,
                pressure: 0.0,
            };
        }
        let delta = 2.0 / (self.dimension as f64 + 2.0);
        let scale = delta * r / t;
        let (v, g, p) = self.similarity((r / radius).max(f64::MIN_POSITIVE).ln());
        Primitive {
            density: self.rho0 * g,
            velocity: scale * v,
            pressure: self.rho0 * scale * scale * p,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn alpha_is_the_tabulated_value() {
        // Kamm & Timmes (2007): gamma 1.4 planar, cylindrical, spherical; gamma 5/3 spherical.
        for (gamma, dim, alpha) in [
            (1.4, 1, 1.0775),
            (1.4, 2, 0.9840),
            (1.4, 3, 0.8510),
            (5.0 / 3.0, 3, 0.4936),
        ] {
            let s = Sedov::new(gamma, dim, 1.0, 1.0).unwrap();
            assert_relative_eq!(s.alpha(), alpha, max_relative = 1e-4);
        }
    }

    #[test]
    fn the_shell_holds_the_swept_mass_and_the_energy() {
        for (gamma, dim) in [(1.4, 1), (1.4, 2), (1.4, 3), (5.0 / 3.0, 2), (5.0 / 3.0, 3)] {
            let s = Sedov::new(gamma, dim, 2.0, 3.0).unwrap();
            let j = dim as f64;
            // j int G lambda^(j-1) dlambda = 1: the gas swept up is all inside the shock.
            let mass = j * s.integral(|_, g, _, l| g * l.powf(j - 1.0));
            assert_relative_eq!(mass, 1.0, max_relative = 1e-7);
            // The energy of the profile in physical units, by the midpoint rule in r.
            let t = 0.7;
            let radius = s.radius(t);
            let sigma = [2.0, 2.0 * std::f64::consts::PI, 4.0 * std::f64::consts::PI][dim - 1];
            let n = 200_000;
            let dr = radius / n as f64;
            let energy: f64 = (0..n)
                .map(|k| {
                    let r = (k as f64 + 0.5) * dr;
                    let q = s.at(r, t);
                    let e = 0.5 * q.density * q.velocity * q.velocity + q.pressure / (gamma - 1.0);
                    sigma * r.powf(j - 1.0) * e * dr
                })
                .sum();
            assert_relative_eq!(energy, 2.0, max_relative = 1e-5);
        }
    }

    #[test]
    fn jumps_at_the_shock_and_rest_outside() {
        let gamma = 1.4;
        let s = Sedov::new(gamma, 2, 1.0, 1.0).unwrap();
        let t = 0.08928;
        let radius = s.radius(t);
        assert_relative_eq!(radius, 0.3, max_relative = 1e-4);
        // Just behind the shock: the strong-shock state for a shock of speed dR/dt.
        let speed = 0.5 * radius / t;
        let behind = s.at(radius * (1.0 - 1e-12), t);
        assert_relative_eq!(behind.density, 6.0, max_relative = 1e-8);
        assert_relative_eq!(behind.velocity, 2.0 * speed / 2.4, max_relative = 1e-8);
        assert_relative_eq!(
            behind.pressure,
            2.0 * speed * speed / 2.4,
            max_relative = 1e-8
        );
        let ahead = s.at(radius * 1.001, t);
        assert_eq!(
            (ahead.density, ahead.velocity, ahead.pressure),
            (1.0, 0.0, 0.0)
        );
        // The core: near-empty, at uniform pressure, moving as r / (gamma t) (V = 1/gamma).
        let core = s.at(1e-3 * radius, t);
        assert!(core.density < 1e-12, "{}", core.density);
        assert_relative_eq!(
            core.velocity,
            0.5 * 1e-3 * radius / (gamma * t),
            max_relative = 1e-6
        );
        let centre = s.at(1e-6 * radius, t);
        assert_relative_eq!(centre.pressure, core.pressure, max_relative = 1e-6);
    }

    #[test]
    fn solves_the_usual_gammas_in_every_dimension() {
        for dim in 1..=3 {
            for gamma in [1.3, 1.4, 5.0 / 3.0, 2.0, 3.0] {
                let s = Sedov::new(gamma, dim, 1.0, 1.0);
                assert!(s.is_ok(), "gamma {gamma} in {dim}D: {:?}", s.err());
            }
        }
    }

    #[test]
    fn no_solution_is_refused() {
        assert!(Sedov::new(1.4, 4, 1.0, 1.0).is_err());
        assert!(Sedov::new(1.0, 3, 1.0, 1.0).is_err());
        assert!(Sedov::new(1.4, 3, -1.0, 1.0).is_err());
    }
}
