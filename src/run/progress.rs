//! Progress of a run on the terminal: a bar, a line every tenth of the run, or nothing.

use indicatif::{ProgressBar, ProgressStyle};
use std::time::Instant;

/// How the run reports its progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A progress bar (for a terminal).
    Bar,
    /// A plain line every tenth of the run.
    Lines,
    Quiet,
}

pub(super) struct Progress {
    mode: ProgressMode,
    bar: Option<ProgressBar>,
    end: f64,
    next_line: f64,
    start: Instant,
}

impl Progress {
    pub(super) fn new(mode: ProgressMode, end: f64) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} [{elapsed} < {eta}]")
                    .expect("a valid template"),
            );
            bar
        });
        Progress {
            mode,
            bar,
            end,
            next_line: 0.1,
            start: Instant::now(),
        }
    }

    pub(super) fn update(&mut self, t: f64, step: u64) {
        let frac = (t / self.end).clamp(0.0, 1.0);
        match self.mode {
            ProgressMode::Bar => {
                if let Some(bar) = &self.bar {
                    bar.set_position((frac * 1000.0) as u64);
                    bar.set_message(format!("t = {t:.5} step {step}"));
                }
            }
            ProgressMode::Lines => {
                if frac >= self.next_line * (1.0 - 1e-12) {
                    eprintln!(
                        "t = {t:.6} ({:.0}%), step {step}, wall {:.1} s",
                        frac * 100.0,
                        self.start.elapsed().as_secs_f64()
                    );
                    while self.next_line <= frac * (1.0 + 1e-12) {
                        self.next_line += 0.1;
                    }
                }
            }
            ProgressMode::Quiet => {}
        }
    }

    pub(super) fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
