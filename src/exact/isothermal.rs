//! Exact solution of the Riemann problem for the isothermal gas `p = c^2 rho`: two waves and
//! no contact (the energy equation, which carries the contact, is gone). The star density
//! solves `f(rho, rho_L) + f(rho, rho_R) + u_R - u_L = 0` with, for each side,
//! `f = c ln(rho / rho_K)` across a rarefaction (`rho <= rho_K`) and
//! `f = c (rho - rho_K) / sqrt(rho rho_K)` across a shock (from the jump conditions), by
//! Newton iteration in `ln rho` (`f` is increasing in `rho`, so the root is unique). A shock on
//! the left moves at `u_L - c sqrt(rho* / rho_L)`; a left rarefaction spans
//! `[u_L - c, u* - c]`, inside which `u = s + c` and `rho = rho_L exp((u_L - u) / c)` (the
//! invariant `u + c ln rho`); the right side mirrors it. The isothermal gas opens no vacuum:
//! a rarefaction's density falls exponentially, never to zero.

/// A state of the isothermal gas.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct State {
    pub density: f64,
    pub velocity: f64,
}

/// An isothermal Riemann problem with its star state.
#[derive(Copy, Clone, Debug)]
pub struct IsothermalRiemann {
    pub left: State,
    pub right: State,
    pub c: f64,
    pub rho_star: f64,
    pub u_star: f64,
}

/// `f(rho)` of one side and its derivative in `ln rho`.
fn wave(rho: f64, side: f64, c: f64) -> (f64, f64) {
    if rho <= side {
        (c * (rho / side).ln(), c)
    } else {
        let q = (rho * side).sqrt();
        // d/dln(rho) of c (rho - side) / q = c (rho + side) / (2 q).
        (c * (rho - side) / q, c * (rho + side) / (2.0 * q))
    }
}

impl IsothermalRiemann {
    pub fn new(left: State, right: State, c: f64) -> Self {
        let du = right.velocity - left.velocity;
        let mut ln = 0.5 * (left.density.ln() + right.density.ln());
        for _ in 0..100 {
            let rho = ln.exp();
            let (fl, dl) = wave(rho, left.density, c);
            let (fr, dr) = wave(rho, right.density, c);
            let step = (fl + fr + du) / (dl + dr);
            ln -= step;
            if step.abs() < 1e-15 {
                break;
            }
        }
        let rho_star = ln.exp();
        let (fl, _) = wave(rho_star, left.density, c);
        let (fr, _) = wave(rho_star, right.density, c);
        IsothermalRiemann {
            left,
            right,
            c,
            rho_star,
            u_star: 0.5 * (left.velocity + right.velocity) + 0.5 * (fr - fl),
        }
    }

    /// The state at `s = (x - x0) / t`.
    pub fn sample(&self, s: f64) -> State {
        let (l, r, c) = (self.left, self.right, self.c);
        let star = State {
            density: self.rho_star,
            velocity: self.u_star,
        };
        if s <= self.u_star {
            if self.rho_star > l.density {
                let shock = l.velocity - c * (self.rho_star / l.density).sqrt();
                if s < shock { l } else { star }
            } else if s < l.velocity - c {
                l
            } else if s > self.u_star - c {
                star
            } else {
                let u = s + c;
                State {
                    density: l.density * ((l.velocity - u) / c).exp(),
                    velocity: u,
                }
            }
        } else if self.rho_star > r.density {
            let shock = r.velocity + c * (self.rho_star / r.density).sqrt();
            if s > shock { r } else { star }
        } else if s > r.velocity + c {
            r
        } else if s < self.u_star + c {
            star
        } else {
            let u = s - c;
            State {
                density: r.density * ((u - r.velocity) / c).exp(),
                velocity: u,
            }
        }
    }

    /// The state at `x` and time `t` of the problem whose discontinuity starts at `x0`.
    pub fn at(&self, x: f64, x0: f64, t: f64) -> State {
        self.sample((x - x0) / t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn state(density: f64, velocity: f64) -> State {
        State { density, velocity }
    }

    /// Mass and momentum flux across a moving front at `speed`: the jump conditions.
    fn jump_holds(a: State, b: State, speed: f64, c: f64) {
        let mass = |s: State| s.density * (s.velocity - speed);
        let momentum = |s: State| s.density * s.velocity * (s.velocity - speed) + c * c * s.density;
        assert_relative_eq!(mass(a), mass(b), epsilon = 1e-12, max_relative = 1e-12);
        assert_relative_eq!(
            momentum(a),
            momentum(b),
            epsilon = 1e-12,
            max_relative = 1e-12
        );
    }

    #[test]
    fn the_sod_tube_has_a_rarefaction_and_a_shock_that_keep_the_jump_conditions() {
        let (l, r, c) = (state(1.0, 0.0), state(0.125, 0.0), 1.0);
        let p = IsothermalRiemann::new(l, r, c);
        assert!(p.rho_star < l.density && p.rho_star > r.density);
        // Both sides give the same star velocity.
        let from_left = l.velocity - c * (p.rho_star / l.density).ln();
        let from_right =
            r.velocity + c * (p.rho_star - r.density) / (p.rho_star * r.density).sqrt();
        assert_relative_eq!(from_left, p.u_star, max_relative = 1e-13);
        assert_relative_eq!(from_right, p.u_star, max_relative = 1e-13);
        let shock = r.velocity + c * (p.rho_star / r.density).sqrt();
        jump_holds(p.sample(shock - 1e-9), r, shock, c);
        // The fan is continuous at both ends.
        let head = p.sample(l.velocity - c + 1e-12);
        assert_relative_eq!(head.density, l.density, max_relative = 1e-9);
        let tail = p.sample(p.u_star - c - 1e-12);
        assert_relative_eq!(tail.density, p.rho_star, max_relative = 1e-9);
        assert_eq!(p.sample(-10.0), l);
        assert_eq!(p.sample(10.0), r);
    }

    #[test]
    fn colliding_streams_make_two_shocks_and_parting_ones_two_rarefactions() {
        let c = 0.5;
        let p = IsothermalRiemann::new(state(1.0, 2.0), state(1.0, -2.0), c);
        assert!(p.rho_star > 1.0 && p.u_star.abs() < 1e-14);
        let speed = 2.0 - c * p.rho_star.sqrt();
        jump_holds(state(1.0, 2.0), p.sample(speed + 1e-9), speed, c);
        let q = IsothermalRiemann::new(state(1.0, -1.0), state(1.0, 1.0), c);
        // Symmetric rarefactions: rho* = exp(-1 / c), still above zero.
        assert_relative_eq!(q.rho_star, (-1.0 / c).exp(), max_relative = 1e-13);
        assert!(q.u_star.abs() < 1e-14);
    }
}
