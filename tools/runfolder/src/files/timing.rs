//! `timing.json`: what the controller process measured of its own loop,
//! written once at the end of a run ([`TimingFile`]).
//!
//! Every field that a later version added reads as its default from an
//! older file (`#[serde(default)]`), so old run folders still read; a field
//! added later must do the same.

use serde::{Deserialize, Serialize};
use shared::delay::DelaySummary;
use shared::Mode;

/// The content of `timing.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimingFile {
    /// Who kept time.
    pub mode: Mode,
    /// The run's service prefix.
    #[serde(default)]
    pub prefix: String,
    /// How the loop ended: `completed`, `safe stop: …`, `error: …`,
    /// `interrupted by signal N`, or the safety envelope's limit.
    #[serde(default)]
    pub outcome: String,
    /// Counters and percentiles of the loop.
    #[serde(default)]
    pub timing: Timing,
    /// The loop delay measured (docs/CONTRACT.md, "The loop delay"); absent
    /// in files written before contract v2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay: Option<DelaySummary>,
    /// Real-time settings asked and granted.
    #[serde(default)]
    pub rt: Rt,
    /// Real-time settings that were refused ("degraded: …").
    #[serde(default)]
    pub degraded: Vec<String>,
}

/// The `timing` object of `timing.json` and `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Timing {
    /// Release slots of the run.
    pub ticks: u64,
    /// Deadline misses (late commands plus skipped releases).
    pub misses: u64,
    /// `misses / ticks`.
    pub miss_ratio: f64,
    /// Longest run of consecutive misses.
    pub max_consecutive_misses: u32,
    /// Releases skipped (overruns, start-up, device jumps).
    pub skipped: u64,
    /// Ticks without a new valid state.
    pub stale: u64,
    /// Rejected samples.
    pub rejected: u64,
    /// Ticks that commanded the safe output.
    pub safe: u64,
    /// Wall time of the loop (s).
    pub elapsed_s: f64,
    /// Loop rate (ticks per wall-clock second): the lockstep speed.
    pub ticks_per_s: f64,
    /// Release lateness.
    pub lateness_ns: Percentiles,
    /// Compute time.
    pub compute_ns: Percentiles,
    /// Cycle time.
    pub cycle_ns: Percentiles,
    /// State age at command publish.
    pub state_age_ns: Percentiles,
    /// Lockstep round trip: command published → plant step → next state
    /// received (absent outside lockstep).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loop_rtt_ns: Option<Percentiles>,
    /// Lockstep: state stamped → state received by the loop (absent
    /// outside lockstep and in older files).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub state_one_way_ns: Option<Percentiles>,
    /// Lockstep: command k published → state k+1 stamped, the command's
    /// one-way trip plus the plant's step (absent outside lockstep).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command_to_state_ns: Option<Percentiles>,
    /// One tick split into its phases, to find where a late command comes
    /// from.
    pub phases: Phases,
}

impl Timing {
    /// The four whole-run histograms by their key, in the order the tables
    /// show them: `lateness_ns`, `compute_ns`, `cycle_ns`, `state_age_ns`.
    pub fn histograms(&self) -> [(&'static str, &Percentiles); 4] {
        [
            ("lateness_ns", &self.lateness_ns),
            ("compute_ns", &self.compute_ns),
            ("cycle_ns", &self.cycle_ns),
            ("state_age_ns", &self.state_age_ns),
        ]
    }
}

/// Percentiles of one histogram (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Percentiles {
    /// Median.
    pub p50: u64,
    /// 90th percentile.
    pub p90: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// 99.99th percentile.
    pub p9999: u64,
    /// Largest value.
    pub max: u64,
}

impl Percentiles {
    /// (percentile in percent, value) for each percentile below 100, in
    /// increasing order: the points of a percentile plot.
    pub fn points(&self) -> [(f64, u64); 5] {
        [
            (50.0, self.p50),
            (90.0, self.p90),
            (99.0, self.p99),
            (99.9, self.p999),
            (99.99, self.p9999),
        ]
    }
}

/// The phases of a tick (ns): wake-up lateness, drain, compute, send; and the
/// ports' connection updates between ticks.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Phases {
    /// Wake-up minus planned release: the same histogram as `lateness_ns`,
    /// repeated so that the phases read as one list.
    pub wake: Percentiles,
    /// Wake-up to the input decided. Realtime: draining the state
    /// subscription and checking the newest sample; triggered: checking the
    /// state the loop woke on. Lockstep: 0, since the loop wakes on the
    /// state itself (the wait drains and checks; it is part of the round
    /// trip, `loop_rtt_ns`).
    pub drain: Percentiles,
    /// The control law's step (fresh ticks): the same histogram as
    /// `compute_ns`.
    pub compute: Percentiles,
    /// Command publish to telemetry published.
    pub send: Percentiles,
    /// Realtime and triggered: every update of the ports' connections, both
    /// the one right after each tick's sends and, when `connection_lead_ns`
    /// is not 0, the one at the lead wake-up before a release (two samples
    /// per tick then). Empty (all 0) in lockstep, which updates none.
    pub connect: Percentiles,
}

/// The `rt` object of `timing.json` and `summary.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Rt {
    /// What was asked.
    pub asked: RtAsked,
    /// What is in effect.
    pub granted: RtGranted,
}

/// What the controller asks for.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RtAsked {
    /// Scheduling policy (`SCHED_FIFO`, or `SCHED_OTHER` when none is asked).
    pub policy: String,
    /// SCHED_FIFO priority (0 when none).
    pub priority: u8,
    /// CPU to pin to.
    pub cpu: Option<usize>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`, with `MCL_ONFAULT` in lockstep
    /// (pages locked when first touched, not populated at start-up).
    pub mlockall: bool,
    /// Stack bytes pre-faulted.
    pub prefault_stack_bytes: usize,
    /// CPU-latency request (µs; `None`: none asked).
    pub cpu_latency_us: Option<u32>,
}

/// What the kernel granted, read back after asking.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RtGranted {
    /// Policy in effect.
    pub policy: String,
    /// Priority in effect.
    pub priority: i32,
    /// CPUs the thread may run on.
    pub cpus: Vec<usize>,
    /// Memory locked.
    pub mlockall: bool,
    /// Stack bytes pre-faulted.
    pub prefault_stack_bytes: usize,
    /// The system's effective CPU-latency bound while the request is held,
    /// read back from `/dev/cpu_dma_latency` (µs; `None`: no request held).
    pub cpu_latency_us: Option<u32>,
}

/// The loop delay in one line, as the controller and `fnnpid run` print it:
/// `N measurements, [min A ]p50 B p99 C max D periods; declared (E) on F of
/// G steps` (`-` for a percentile there is none of).
pub fn delay_line(d: &DelaySummary, with_min: bool) -> String {
    let p = |v: Option<u32>| v.map_or("-".to_string(), |v| v.to_string());
    let min = if with_min {
        format!("min {} ", p(d.min))
    } else {
        String::new()
    };
    format!(
        "{} measurements, {min}p50 {} p99 {} max {} periods; declared ({}) on {} of {} steps",
        d.measurements,
        p(d.p50),
        p(d.p99),
        p(d.max),
        d.declared_periods,
        d.steps_declared,
        d.steps
    )
}
