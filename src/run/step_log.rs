//! `timesteps.csv` (`outputs.timesteps: true`): one line per step, as SWIFT's `timesteps`
//! file, `step,t,dt,active,updates,wall`: the step's number and the time it reached, its
//! length, the particles whose step ended there (every gas particle with one global step;
//! with individual steps ([`crate::blocks`]) the ones kicked), the density solves of its
//! evaluation, and the wall seconds of the step and its evaluation (outputs and checkpoints
//! not counted). It is what shows whether a step costs in proportion to its active particles
//! ([`crate::io::step_plot`] draws `timesteps.png` from it at the end).
//!
//! The file is written beside `diagnostics.csv`, whenever that is. A resumed run keeps the
//! lines of the steps before its checkpoint from the file it finds in its output folder.

use crate::blocks::BlockClock;
use crate::resources::{SimTime, Timings};
use crate::systems::{block_kick, density};
use crate::table::Gas;
use bevy_ecs::prelude::*;
use std::path::Path;
use std::time::Instant;

pub const FILE: &str = "timesteps.csv";
pub const HEADER: &str = "step,t,dt,active,updates,wall";

/// The lines of `timesteps.csv` and the counters the next line is taken against.
#[derive(Default)]
pub struct StepLog {
    on: bool,
    lines: Vec<String>,
    started: Option<(Instant, u64, u64)>,
}

impl StepLog {
    /// A log when `on`; a run resumed at `step` keeps the earlier lines of `dir`'s file.
    pub fn new(on: bool, dir: Option<&Path>, step: u64) -> Self {
        let mut lines = vec![HEADER.to_string()];
        if on && step > 0 {
            let kept = dir
                .and_then(|d| std::fs::read_to_string(d.join(FILE)).ok())
                .unwrap_or_default();
            lines.extend(
                kept.lines()
                    .skip(1)
                    .filter(|line| {
                        line.split(',')
                            .next()
                            .and_then(|s| s.parse::<u64>().ok())
                            .is_some_and(|s| s <= step)
                    })
                    .map(|line| line.trim().to_string()),
            );
        }
        StepLog {
            on,
            lines,
            started: None,
        }
    }

    pub fn on(&self) -> bool {
        self.on
    }

    /// A step starts now.
    pub fn start(&mut self, world: &World) {
        if self.on {
            let timings = world.resource::<Timings>();
            self.started = Some((
                Instant::now(),
                timings.particles(density::NAME),
                timings.particles(block_kick::NAME),
            ));
        }
    }

    /// The step started last has been evaluated: its line.
    pub fn record(&mut self, world: &mut World) {
        let Some((start, updates, kicked)) = self.started.take() else {
            return;
        };
        let wall = start.elapsed().as_secs_f64();
        let block = world.resource::<BlockClock>().on;
        let active = if block {
            world.resource::<Timings>().particles(block_kick::NAME) - kicked
        } else {
            world.query_filtered::<(), Gas>().iter(world).len() as u64
        };
        let timings = world.resource::<Timings>();
        let updates = timings.particles(density::NAME) - updates;
        let time = world.resource::<SimTime>();
        self.lines.push(format!(
            "{},{},{},{active},{updates},{wall:.6e}",
            time.step,
            time.t,
            time.t - time.step_start
        ));
    }

    pub fn csv(&self) -> String {
        self.lines.join("\n") + "\n"
    }

    /// The steps logged: `(active, updates, wall)`.
    pub fn points(&self) -> Vec<(u64, u64, f64)> {
        self.lines
            .iter()
            .skip(1)
            .filter_map(|line| {
                let f: Vec<&str> = line.split(',').collect();
                Some((
                    f.get(3)?.parse().ok()?,
                    f.get(4)?.parse().ok()?,
                    f.get(5)?.parse().ok()?,
                ))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resumed_log_keeps_the_earlier_steps_of_the_file_and_parses_its_points() {
        let dir = std::env::temp_dir().join(format!("nebula-step-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file =
            format!("{HEADER}\n1,0.1,0.1,10,10,1e-3\n2,0.2,0.1,4,6,5e-4\n3,0.3,0.1,10,10,1e-3\n");
        std::fs::write(dir.join(FILE), file).unwrap();
        let log = StepLog::new(true, Some(&dir), 2);
        assert_eq!(log.points(), vec![(10, 10, 1e-3), (4, 6, 5e-4)]);
        assert_eq!(log.csv().lines().count(), 3);
        let fresh = StepLog::new(true, Some(&dir), 0);
        assert!(fresh.points().is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
