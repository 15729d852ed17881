//! The report of a finished (or stopped) run: the summary printed for people and written to
//! `summary.json`.

use super::diagnostics::Drift;
use crate::footprint::Memory;
use crate::measure::Record;
use crate::plugins::Summary;
use crate::resources::{GuardLog, SystemStat, Unphysical};
use crate::verify::VerifyReport;
use std::fmt::Write as _;
use std::path::PathBuf;

/// What a finished (or stopped) run measured.
#[derive(Clone, Debug)]
pub struct Report {
    pub name: String,
    pub dimension: usize,
    pub particles: usize,
    pub steps: u64,
    pub end_time: f64,
    pub wall_seconds: f64,
    pub systems: Vec<SystemStat>,
    pub drift: Drift,
    pub mean_neighbours: f64,
    pub verify: Option<VerifyReport>,
    pub failure: Option<Unphysical>,
    pub snapshots: Vec<PathBuf>,
    /// The scenario's measurements at every snapshot.
    pub measurements: Vec<Record>,
    /// What the plug-ins report (point masses, sinks, the gravity walk...), in plug-in order.
    pub summaries: Vec<Summary>,
    /// The kernel and the plug-ins of the run, as the log names them.
    pub kernel: &'static str,
    pub plugins: Vec<&'static str>,
    /// What the numerical guards did.
    pub guards: GuardLog,
    /// With several ranks, each one's share and what it spent on the others.
    pub ranks: Vec<RankStat>,
    /// What this process (the first rank's, on several) holds, by structure.
    pub memory: Memory,
}

/// One rank's share of a run on several ranks.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RankStat {
    /// Its own particles and the ghosts it holds, at the end.
    pub particles: usize,
    pub ghosts: usize,
    /// Seconds in the domain and halo exchanges (packing, moving, unpacking, waiting).
    pub exchange_seconds: f64,
    /// Seconds in collective operations of any system: moving bytes and waiting.
    pub collective_seconds: f64,
    /// Peak resident memory, MB (`VmHWM`).
    pub peak_mb: f64,
    /// Evaluations run again with the ghosts at twice the search's reach, an `h` having grown
    /// past the narrow import ([`crate::halo::HaloReach`]); the same on every rank.
    pub evaluations_widened: u64,
}

impl Report {
    /// Wall time per particle per step.
    pub fn seconds_per_particle_step(&self) -> f64 {
        self.wall_seconds / (self.particles as f64 * self.steps.max(1) as f64)
    }

    /// Particles whose density was solved, summed over the evaluations (with individual time
    /// steps only the active ones are).
    pub fn particle_updates(&self) -> u64 {
        self.systems
            .iter()
            .find(|s| s.name == crate::systems::density::NAME)
            .map_or(0, |s| s.particles)
    }

    /// The value a plug-in reported under `key`.
    pub fn entry(&self, key: &str) -> Option<&serde_json::Value> {
        self.summaries
            .iter()
            .flat_map(|s| &s.entries)
            .find_map(|(k, v)| (*k == key).then_some(v))
    }

    pub fn summary_json(&self) -> serde_json::Value {
        let systems: serde_json::Map<String, serde_json::Value> = self
            .systems
            .iter()
            .map(|s| {
                (
                    s.name.to_string(),
                    serde_json::json!({
                        "calls": s.calls,
                        "seconds": s.time.as_secs_f64(),
                        "heap_peak_bytes": s.heap_peak,
                    }),
                )
            })
            .collect();
        let mut json = serde_json::json!({
            "name": self.name,
            "dimension": self.dimension,
            "status": match &self.failure {
                None => "completed".to_string(),
                Some(f) => format!("stopped: {f}"),
            },
            "steps": self.steps,
            "particles": self.particles,
            "end_time": self.end_time,
            "wall_seconds": self.wall_seconds,
            "seconds_per_particle_step": self.seconds_per_particle_step(),
            "particle_updates": self.particle_updates(),
            "mean_neighbours": self.mean_neighbours,
            "systems": systems,
            "conservation_drift": self.drift,
            "verify": self.verify,
            "measurements": self.measurements,
            "kernel": self.kernel,
            "plugins": self.plugins,
            "guards": self.guards,
            "memory": self.memory,
        });
        if !self.ranks.is_empty() {
            json["ranks"] = serde_json::json!(self.ranks);
        }
        for (k, v) in self.summaries.iter().flat_map(|s| &s.entries) {
            json[*k] = v.clone();
        }
        json
    }

    /// The end-of-run summary for people.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let status = match &self.failure {
            None => "completed".to_string(),
            Some(f) => format!("STOPPED: {f}"),
        };
        writeln!(s, "{}: {status}", self.name).unwrap();
        writeln!(
            s,
            "  {} particles, {} steps to t = {}, wall {:.3} s, {:.3e} s per particle-step, {:.1} neighbours",
            self.particles,
            self.steps,
            self.end_time,
            self.wall_seconds,
            self.seconds_per_particle_step(),
            self.mean_neighbours
        )
        .unwrap();
        let updates = self.particle_updates();
        if updates > 0 {
            writeln!(
                s,
                "  {updates} particle updates (density solves), {:.3e} s per update",
                self.wall_seconds / updates as f64
            )
            .unwrap();
        }
        let plugins = if self.plugins.is_empty() {
            "none".to_string()
        } else {
            self.plugins.join(", ")
        };
        writeln!(s, "  kernel {}; plug-ins: {plugins}", self.kernel).unwrap();
        self.systems_table(&mut s);
        writeln!(s, "{}", self.memory.text()).unwrap();
        for (r, st) in self.ranks.iter().enumerate() {
            writeln!(
                s,
                "  rank {r}: {} particles + {} ghosts ({:.1}%), exchanges {:.3} s, collectives {:.3} s, peak {:.0} MB",
                st.particles,
                st.ghosts,
                100.0 * st.ghosts as f64 / st.particles.max(1) as f64,
                st.exchange_seconds,
                st.collective_seconds,
                st.peak_mb
            )
            .unwrap();
        }
        writeln!(
            s,
            "  drift: energy {:.3e}, momentum {:.3e}, angular momentum {:.3e}, mass {:.1e}",
            self.drift.energy, self.drift.momentum, self.drift.angular_momentum, self.drift.mass
        )
        .unwrap();
        self.guards_text(&mut s);
        for line in self.summaries.iter().flat_map(|s| &s.lines) {
            writeln!(s, "  {line}").unwrap();
        }
        for rec in &self.measurements {
            let values: Vec<String> = rec
                .values
                .iter()
                .map(|(k, v)| format!("{k} {v:.4e}"))
                .collect();
            writeln!(s, "  t = {:<8} {}", rec.t, values.join(", ")).unwrap();
        }
        if let Some(v) = &self.verify {
            verify_text(v, &mut s);
        }
        s
    }

    /// The time spent in each system.
    fn systems_table(&self, s: &mut String) {
        writeln!(s, "  system              calls     seconds").unwrap();
        for st in &self.systems {
            if st.calls == 0 {
                writeln!(s, "  {:<18} skipped", st.name).unwrap();
            } else {
                writeln!(
                    s,
                    "  {:<18} {:>6} {:>11.4}",
                    st.name,
                    st.calls,
                    st.time.as_secs_f64()
                )
                .unwrap();
            }
        }
    }

    /// What the numerical guards did, if anything.
    fn guards_text(&self, s: &mut String) {
        let g = &self.guards;
        if g.acted() {
            write!(
                s,
                "  guards: h unconverged {}, h held at the 0.5-2x bound {} (particle-evaluations)",
                g.h_unconverged, g.h_limited
            )
            .unwrap();
            if g.u_floored + g.rho_floored > 0 {
                write!(
                    s,
                    "; u floor {} (energy added {:.3e}), rho floor {}",
                    g.u_floored, g.u_floor_energy, g.rho_floored
                )
                .unwrap();
            }
            writeln!(s).unwrap();
            if let Some(w) = &g.worst_h {
                writeln!(
                    s,
                    "  worst h: particle {} at t = {:.6e}: {}",
                    w.particle, w.time, w.what
                )
                .unwrap();
            }
        }
    }
}

/// The errors against the exact solution, and the features it measures.
fn verify_text(v: &VerifyReport, s: &mut String) {
    writeln!(
        s,
        "  L1 vs {} on [{}, {}] ({} particles): rho {:.4e}  v {:.4e}  p {:.4e}  u {:.4e}",
        v.solution, v.interval.0, v.interval.1, v.particles, v.l1.rho, v.l1.v, v.l1.p, v.l1.u
    )
    .unwrap();
    if let Some(h) = &v.head {
        writeln!(
            s,
            "  rarefaction head (density {:.0}% down) at x = {:.4}, exact {:.4} (kink at {:.4})",
            h.drop * 100.0,
            h.measured,
            h.exact,
            h.exact_kink
        )
        .unwrap();
    }
    if let Some(shock) = &v.shock {
        writeln!(
            s,
            "  shock (peak of the shell-averaged density) at r = {:.4}, exact {:.4}",
            shock.measured, shock.exact
        )
        .unwrap();
    }
    if let Some(spread) = v.y_spread {
        writeln!(
            s,
            "  density spread across y in the flat band: {:.3}%",
            spread * 100.0
        )
        .unwrap();
    }
}
