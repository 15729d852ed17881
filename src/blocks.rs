//! Individual time steps in power-of-two bins (as Gadget-2, SWIFT and Phantom), on the
//! kick-drift-kick leapfrog (`integrator: Leapfrog(block: true)`).
//!
//! The run is cut into *cycles*: a cycle starts where every particle is synchronised, spans
//! one step of the particle that wants the longest, counted in doublings of the shortest any
//! particle wants, and ends by the next stop (an output or the end; [`cycle_end`]). It is cut
//! into [`TICKS`] ticks. A particle in bin `k` takes steps of `TICKS >> k` ticks (`L / 2^k` of a cycle of length `L`)
//! that start on a multiple of that length, so every particle is synchronised at the ends of a
//! cycle, among which are the stops, where snapshots are written. Each step of the run goes to the next tick at which some
//! particle's step ends: every particle is drifted there, and only the particles whose step
//! ends there (the *active* ones) get neighbours, density, forces and the closing kick.
//!
//! The step of particle `i`, opened at `t0` with the derivatives `a0`, `(du/dt)0` and lasting
//! `tau`: `x(t) = x0 + (v0 + a0 tau/2)(t - t0)`, and the velocity and energy predicted as
//! `v(t) = v0 + a0 (t - t0)`, `u(t) = u0 + (du/dt)0 (t - t0)` (what its neighbours' forces
//! see); at its end the closing kick `v += (a1 - a0) tau/2`, `u += ((du/dt)1 - (du/dt)0) tau/2`
//! makes it the leapfrog step `v0 + (a0 + a1) tau/2`. Between its evaluations a particle's `h`
//! follows the continuity equation with its last `div v`, `h *= exp(div v dt / D)`; its density
//! is kept, and its pressure and sound speed follow the predicted `u`
//! ([`crate::systems::block_drift`] says why the density is not predicted).
//!
//! A starting particle takes the deepest of: the first bin whose step is within its own limit
//! ([`crate::systems::timestep`]), `limiter` bins above the deepest of its neighbours
//! (Saitoh & Makino 2009; with the default 2, no step more than 4 times a neighbour's), and
//! the first bin whose grid meets the current tick (a particle moves to a longer step only
//! where it may start). A starting particle more than `limiter` bins deeper than an inactive
//! neighbour wakes it: the neighbour's step is cut to end at the next tick its allowed step
//! length divides, so a shock reaching gas at rest is felt within a few of the shocked
//! particles' steps.
//!
//! Two neighbours in different bins integrate their pair force with different quadratures
//! (the trapezoids of their own steps), which does not conserve the momentum and energy the
//! pair exchanges. Where the force changes within the longer step, as across a shock front,
//! that shifts the post-shock state: on Toro's test 5 the star pressure comes out 0.2% high
//! with `limiter: 2`. `limiter: 0` keeps every particle on a step no longer than any
//! neighbour's, so that pairs share one quadrature except at the edge of the deepest bins.
//! There the active particles' inactive neighbours get their density, `h` and `Omega` solved
//! afresh at the current positions (the neighbour search lists them, the density solves
//! them; their velocity and energy stay as predicted), so that no active particle feels a
//! neighbour's density from that neighbour's last evaluation. With a limiter above 0 the
//! same refresh makes shocks worse (on Toro 5 at 800, L1 rho 0.088 against 0.048 without it):
//! the refreshed density meets an energy still predicted from the neighbour's last
//! evaluation, deep inside the shock; it is not done there.

//! Self-gravity walks the tree (built on every particle's drifted position) for the groups
//! holding an active particle and sums the field on those only. Point masses take every step
//! of the run, the global leapfrog's; their limit on a gas particle's step is that
//! particle's own, and their limit on themselves bounds the run's step
//! ([`crate::resources::StepLimit`]). Sinks accrete and form on the drifted state.
//!
//! Momentum is not conserved to round-off (an active particle feels an inactive neighbour
//! that does not feel it back in the same step); energy and momentum are conserved to the
//! accuracy of the integration, as in the codes above.

use bevy_ecs::prelude::{Component, Resource};

/// The deepest bin: a cycle has `2^MAX_BIN` ticks (exact in an `f64` as in a `u64`).
pub const MAX_BIN: u32 = 50;

/// Ticks in a cycle.
pub const TICKS: u64 = 1 << MAX_BIN;

/// The current step of one particle on the cycle's ticks: `[start, end)`, and its bin (the
/// step length `end - start` is `TICKS >> bin` unless a wake-up cut it short).
#[derive(Component, Copy, Clone, Debug, PartialEq, Eq)]
pub struct BlockStep {
    pub start: u64,
    pub end: u64,
    pub bin: u32,
}

impl Default for BlockStep {
    /// Ended at the close of the cycle before the first: every particle starts afresh.
    fn default() -> Self {
        BlockStep {
            start: TICKS,
            end: TICKS,
            bin: 0,
        }
    }
}

/// The block clock: the cycle's span and the current tick.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct BlockClock {
    /// Individual steps are on (otherwise every particle is always active).
    pub on: bool,
    pub cycle_start: f64,
    pub cycle_end: f64,
    /// The current tick; `TICKS` at a cycle's end (a new cycle starts from there).
    pub tick: u64,
    /// The tick the current step goes to (set when it starts).
    pub next: u64,
    /// Every particle's step ended on the current tick.
    pub synchronised: bool,
}

impl BlockClock {
    pub fn new(on: bool) -> Self {
        BlockClock {
            on,
            cycle_start: 0.0,
            cycle_end: 0.0,
            tick: TICKS,
            next: TICKS,
            synchronised: true,
        }
    }

    /// The time of `tick` (the cycle's end exactly at `TICKS`).
    pub fn time_of(&self, tick: u64) -> f64 {
        if tick >= TICKS {
            self.cycle_end
        } else {
            self.cycle_start + (self.cycle_end - self.cycle_start) * (tick as f64 / TICKS as f64)
        }
    }

    /// The time between two ticks.
    pub fn span(&self, from: u64, to: u64) -> f64 {
        (self.cycle_end - self.cycle_start) * ((to - from) as f64 / TICKS as f64)
    }

    /// Whether the particle's step ends on the current tick (always, with block steps off).
    pub fn active(&self, step: &BlockStep) -> bool {
        !self.on || step.end == self.tick
    }

    /// The time a particle's viscosity switch integrates over at this evaluation: `global`
    /// (the time since the last evaluation) with block steps off; the step that has just
    /// ended when the particle is active; `None` when it is not (its switch waits for the end
    /// of its own step, as its kick does).
    pub fn switch_interval(&self, step: &BlockStep, global: f64) -> Option<f64> {
        if !self.on {
            Some(global)
        } else if self.active(step) {
            Some(self.span(step.start, step.end))
        } else {
            None
        }
    }

    /// The active rows, `None` when every particle is (block steps off, or synchronised).
    pub fn active_rows(&self, steps: &[BlockStep]) -> Option<Vec<bool>> {
        (self.on && !self.synchronised).then(|| steps.iter().map(|s| self.active(s)).collect())
    }

    /// The active rows among `among` (every row when `None`), ascending as `among` is;
    /// `None` when every particle is active (block steps off, or synchronised).
    pub fn active_among(&self, steps: &[BlockStep], among: Option<&[u32]>) -> Option<Vec<u32>> {
        (self.on && !self.synchronised).then(|| ending(steps, among, self.tick))
    }
}

/// The rows among `among` (every row when `None`) whose step ends on `tick`.
pub fn ending(steps: &[BlockStep], among: Option<&[u32]>, tick: u64) -> Vec<u32> {
    let ends = |&i: &u32| steps[i as usize].end == tick;
    match among {
        Some(rows) => rows.iter().copied().filter(ends).collect(),
        None => (0..steps.len() as u32).filter(ends).collect(),
    }
}

/// Most bins above the shortest step at a cycle's start: a cycle spans at most `2^12` of the
/// shortest steps, so a checkpoint, which waits for a cycle's end, is never far off.
pub const CYCLE_BINS: i32 = 12;

/// The end of a cycle starting at `t`, when the particles want steps from `shortest` to
/// `longest`: `t + shortest 2^K` for the smallest `K` (at most `CYCLE_BINS`) that covers
/// `longest`, brought down to end by `stop`; `stop` itself when less than two of the shortest
/// steps are left (or `shortest` is not a positive number). The particle that wants the
/// shortest step gets exactly it, the others powers of two of it, and the cycle is one step of
/// the longest: at its end every particle is synchronised and the bins are anchored afresh.
pub fn cycle_end(t: f64, stop: f64, (shortest, longest): (f64, f64)) -> f64 {
    let left = stop - t;
    if shortest.is_nan() || shortest <= 0.0 || 2.0 * shortest > left {
        return stop;
    }
    let mut k = ((longest / shortest).log2().ceil().max(0.0) as i32).min(CYCLE_BINS);
    while k > 0 && shortest * 2f64.powi(k) > left {
        k -= 1;
    }
    let end = t + shortest * 2f64.powi(k);
    if end >= stop { stop } else { end }
}

/// Ticks in a step of bin `bin`.
pub fn length(bin: u32) -> u64 {
    TICKS >> bin
}

/// The first bin whose step, in a cycle of length `cycle`, is at most `dt`; `None` below the
/// deepest bin (or for a `dt` that is not a positive number).
pub fn bin_for(dt: f64, cycle: f64) -> Option<u32> {
    if dt.is_nan() || dt <= 0.0 {
        return None;
    }
    if dt >= cycle {
        return Some(0);
    }
    let mut bin = (cycle / dt).log2().floor().max(0.0) as u32;
    while bin <= MAX_BIN && cycle * 0.5f64.powi(bin as i32) > dt {
        bin += 1;
    }
    (bin <= MAX_BIN).then_some(bin)
}

/// The first bin at or below `bin` whose steps may start on `tick`.
pub fn aligned(tick: u64, bin: u32) -> u32 {
    let mut bin = bin;
    while !tick.is_multiple_of(length(bin)) {
        bin += 1;
    }
    bin
}

/// Cut a step short to end on `end` (after the current tick `now`), with the position
/// correction that makes the drift so far the one of the shorter step: `x += a0 (tau' - tau)/2
/// (t - t0)`; `span` converts ticks to time.
pub fn cut_short<V: crate::dim::Vector>(
    step: &mut BlockStep,
    end: u64,
    now: u64,
    x: &mut V,
    a0: V,
    span: impl Fn(u64, u64) -> f64,
) {
    debug_assert!(end > now && end <= step.end);
    let shorter = span(end, step.end);
    *x -= a0 * (0.5 * shorter * span(step.start, now));
    step.end = end;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;

    #[test]
    fn a_switch_integrates_over_the_step_its_particle_has_just_ended() {
        let clock = BlockClock {
            cycle_start: 1.0,
            cycle_end: 3.0,
            tick: TICKS / 4,
            synchronised: false,
            ..BlockClock::new(true)
        };
        let ended = BlockStep {
            start: 0,
            end: TICKS / 4,
            bin: 2,
        };
        let running = BlockStep {
            start: 0,
            end: TICKS / 2,
            bin: 1,
        };
        assert_eq!(clock.switch_interval(&ended, 7.0), Some(0.5));
        assert_eq!(clock.switch_interval(&running, 7.0), None);
        let off = BlockClock::new(false);
        assert_eq!(off.switch_interval(&running, 7.0), Some(7.0));
    }

    #[test]
    fn bins_halve_the_cycle_until_the_step_fits() {
        assert_eq!(bin_for(2.0, 1.0), Some(0));
        assert_eq!(bin_for(1.0, 1.0), Some(0));
        assert_eq!(bin_for(0.5, 1.0), Some(1));
        assert_eq!(bin_for(0.4999, 1.0), Some(2));
        assert_eq!(bin_for(0.3, 1.0), Some(2));
        assert_eq!(bin_for(1e-3, 1.0), Some(10));
        assert_eq!(bin_for(1e-20, 1.0), None);
        assert_eq!(bin_for(0.0, 1.0), None);
        assert_eq!(bin_for(f64::NAN, 1.0), None);
        for k in 0..200 {
            let dt = 1.37f64.powi(-k / 4) * 0.9;
            let bin = bin_for(dt, 3.0).unwrap();
            let step = 3.0 * 0.5f64.powi(bin as i32);
            assert!(step <= dt && (bin == 0 || 2.0 * step > dt), "{dt} {bin}");
        }
    }

    #[test]
    fn a_cycle_is_the_shortest_step_doubled_up_to_the_stop() {
        // One step of the longest, in doublings of the shortest, within the time left.
        assert_eq!(cycle_end(1.0, 2.0, (0.1, 0.3)), 1.0 + 0.1 * 4.0);
        assert_eq!(cycle_end(1.0, 2.0, (0.1, 0.4)), 1.0 + 0.1 * 4.0);
        assert_eq!(cycle_end(1.0, 2.0, (0.1, 0.1)), 1.0 + 0.1);
        assert_eq!(cycle_end(1.0, 2.0, (0.1, 5.0)), 1.0 + 0.1 * 8.0);
        assert_eq!(cycle_end(1.0, 2.0, (0.125, 5.0)), 2.0);
        assert_eq!(cycle_end(1.0, 2.0, (0.6, 0.6)), 2.0);
        assert_eq!(cycle_end(1.0, 2.0, (0.0, 1.0)), 2.0);
        let deepest = 1e-20 * 2f64.powi(CYCLE_BINS);
        assert_eq!(cycle_end(0.0, 1.0, (1e-20, 1.0)), deepest);
        // The shortest step is a bin's.
        let end = cycle_end(0.25, 0.75, (1.0 / 64.0, 0.1));
        assert_eq!(end, 0.25 + 8.0 / 64.0);
        assert_eq!(bin_for(1.0 / 64.0, end - 0.25), Some(3));
    }

    #[test]
    fn a_longer_step_starts_only_where_its_grid_meets_the_tick() {
        assert_eq!(aligned(0, 0), 0);
        assert_eq!(aligned(length(3), 1), 3);
        assert_eq!(aligned(length(3) * 2, 1), 2);
        assert_eq!(aligned(length(3) * 2, 4), 4);
        assert_eq!(aligned(1, 0), MAX_BIN);
    }

    #[test]
    fn ticks_map_onto_the_cycle_and_its_end_exactly() {
        let c = BlockClock {
            cycle_start: 0.1,
            cycle_end: 0.3,
            ..BlockClock::new(true)
        };
        assert_eq!(c.time_of(0), 0.1);
        assert_eq!(c.time_of(TICKS), 0.3);
        assert!((c.time_of(TICKS / 4) - 0.15).abs() < 1e-16);
        assert!((c.span(TICKS / 4, TICKS / 2) - 0.05).abs() < 1e-16);
    }

    #[test]
    fn activity_follows_the_step_ends() {
        let mut c = BlockClock::new(true);
        c.tick = 8;
        c.synchronised = false;
        let steps = [
            BlockStep {
                start: 0,
                end: 8,
                bin: 0,
            },
            BlockStep {
                start: 0,
                end: 16,
                bin: 0,
            },
        ];
        assert_eq!(c.active_rows(&steps), Some(vec![true, false]));
        assert_eq!(BlockClock::new(false).active_rows(&steps), None);
        assert!(BlockClock::new(false).active(&steps[1]));
    }

    #[test]
    fn a_step_cut_short_drifts_as_the_shorter_step_would_have() {
        // x(t) = x0 + (v0 + a0 tau/2)(t - t0); at t = 2 of a step [0, 8), cut to [0, 4).
        let span = |a: u64, b: u64| (b - a) as f64;
        let (x0, v0, a0) = (1.0, 0.5, 2.0);
        let mut x = DVec1(x0 + (v0 + a0 * 4.0) * 2.0);
        let mut step = BlockStep {
            start: 0,
            end: 8,
            bin: 1,
        };
        cut_short(&mut step, 4, 2, &mut x, DVec1(a0), span);
        assert_eq!(step.end, 4);
        assert_eq!(x.0, x0 + (v0 + a0 * 2.0) * 2.0);
    }
}
