//! The amounts of one bench run, resolved from its arguments ([`Plan`]), and
//! its progress bar in estimated seconds ([`Progress`]).

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::BenchArgs;

/// The resolved amounts of one bench run.
#[derive(Debug, Clone)]
pub(crate) struct Plan {
    pub(crate) jitter_secs: f64,
    pub(crate) rounds: u32,
    pub(crate) rate_secs: f64,
    pub(crate) samples: u64,
    pub(crate) lockstep_ticks: u64,
    pub(crate) compute_ticks: u64,
    pub(crate) bridge_secs: f64,
    pub(crate) cpu: usize,
}

impl Plan {
    pub(crate) fn of(a: &BenchArgs, cores: usize) -> Self {
        let q = a.quick;
        Self {
            jitter_secs: a.jitter_secs.unwrap_or(if q { 2.0 } else { 30.0 }).max(0.1),
            rounds: a.rounds.unwrap_or(if q { 1 } else { 3 }).max(1),
            rate_secs: a.rate_secs.unwrap_or(if q { 1.0 } else { 10.0 }).max(0.1),
            samples: a
                .samples
                .unwrap_or(if q { 10_000 } else { 100_000 })
                .max(100),
            lockstep_ticks: a
                .lockstep_ticks
                .unwrap_or(if q { 30_000 } else { 100_000 })
                .max(100),
            compute_ticks: if q { 2_000 } else { 20_000 },
            bridge_secs: a.bridge_secs.unwrap_or(if q { 2.0 } else { 20.0 }).max(0.5),
            cpu: a.cpu.unwrap_or(cores.saturating_sub(1)),
        }
    }

    /// Estimated seconds per stage: compute, ipc, jitter, rate, lockstep, bridge.
    pub(crate) fn estimates(&self, rates: usize) -> [f64; 6] {
        [
            1.0 + self.compute_ticks as f64 * 4.0 * 20e-6,
            3.0 + self.samples as f64 * 15e-6 + self.lockstep_ticks as f64 * 20e-6,
            // Seven conditions; each run's start-up, the loaded floor's more.
            7.0 * self.jitter_secs + f64::from(self.rounds) * (6.0 * 1.5 + 4.0),
            // The loop and cyclictest at each rate, each run's start-up.
            rates as f64 * (2.0 * self.rate_secs + f64::from(self.rounds) * 2.0),
            // Per round: two runs, the in-process loop and the one-CPU ping-pong.
            f64::from(self.rounds) * (2.0 + self.lockstep_ticks as f64 * 40e-6 + 2.0),
            // The hop run and two runs per round, each with its start-up.
            2.0 * self.bridge_secs + f64::from(self.rounds) * 2.0 * 3.0 + 4.0,
        ]
    }
}

/// Progress over the whole run, in estimated seconds.
pub(crate) struct Progress {
    pub(crate) bar: ProgressBar,
    pub(crate) base: f64,
    pub(crate) est: f64,
    pub(crate) stage_start: Instant,
}

impl Progress {
    pub(crate) fn new(total: f64) -> Self {
        let bar = ProgressBar::new(total.ceil() as u64);
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} ~{eta} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Self {
            bar,
            base: 0.0,
            est: 0.0,
            stage_start: Instant::now(),
        }
    }

    pub(crate) fn stage(&mut self, name: &str, est: f64) {
        self.base += self.est;
        self.est = est;
        self.stage_start = Instant::now();
        self.bar.set_message(name.to_string());
        self.bar.set_position(self.base as u64);
    }

    pub(crate) fn tick(&self) {
        let done = self.stage_start.elapsed().as_secs_f64().min(self.est);
        self.bar.set_position((self.base + done) as u64);
    }
}
