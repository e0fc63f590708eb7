//! Scenario section the processes read: real-time, timing-measurement and
//! fault-handling settings (`[runtime]`).
//!
//! Every field has a default, so a scenario without `[runtime]` runs; every
//! value is validated against the control period it applies to. Durations are
//! in nanoseconds or in ticks (control periods), as the name says.

use serde::{Deserialize, Serialize};

use super::{Timing, Validator};

/// What the controller commands when it must act safely (stale or rejected
/// state, safe stop).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafePolicy {
    /// Zero joint torque (`Controller::safe_output`).
    ZeroTorque,
    /// Repeat the last torque computed from a valid state (zero before the first).
    Hold,
}

/// The CPU-latency request (`runtime.cpu_latency_us`): a bound in µs, or off.
///
/// In a scenario file it is an integer (µs, `0..=2000000000`) or the string
/// `"off"`; absent, it is 0 on a clock and off in lockstep
/// ([`RuntimeSpec::cpu_latency_for`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CpuLatency {
    /// No request.
    Off,
    /// Ask that idle CPUs wake within this many µs (0: keep them polling).
    Us(u32),
}

impl Serialize for CpuLatency {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            CpuLatency::Off => s.serialize_str("off"),
            CpuLatency::Us(us) => s.serialize_u32(*us),
        }
    }
}

impl<'de> Deserialize<'de> for CpuLatency {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        const WHAT: &str = "an integer number of µs between 0 and 2000000000, or \"off\"";
        impl serde::de::Visitor<'_> for V {
            type Value = CpuLatency;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(WHAT)
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<CpuLatency, E> {
                u64::try_from(v)
                    .map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &WHAT))
                    .and_then(|u| self.visit_u64(u))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<CpuLatency, E> {
                match u32::try_from(v) {
                    Ok(us) if us <= contract::MAX_CPU_LATENCY_US => Ok(CpuLatency::Us(us)),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Unsigned(v), &WHAT)),
                }
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<CpuLatency, E> {
                if v == "off" {
                    Ok(CpuLatency::Off)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &WHAT))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Real-time and fault-handling settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RuntimeSpec {
    /// SCHED_FIFO priority asked for the control thread (1..=99).
    pub priority: u8,
    /// CPU the control thread is pinned to (none: not pinned).
    pub cpu: Option<usize>,
    /// Lock all memory (`mlockall`) and pre-fault the stack of the control thread.
    pub lock_memory: bool,
    /// Realtime: busy-wait this long before each release instead of sleeping
    /// through it (ns, 0 = sleep only). Trades CPU for lower lateness.
    pub spin_ns: u64,
    /// Realtime: offset of the controller's release after the plant's sample
    /// instant (ns). Default: a quarter of the period.
    pub release_offset_ns: Option<u64>,
    /// A tick misses its deadline when its command is published later than this
    /// after its planned release (ns). Default: the period.
    pub deadline_ns: Option<u64>,
    /// Realtime: this many consecutive misses trigger the safe stop (0 =
    /// never). Default: the ticks in [`MISS_STREAK_DEFAULT_NS`] (50 ms), at
    /// least 10: this machine's hypervisor stalls a vCPU for up to ~10 ms, and
    /// the plant holds a command for `command_timeout_ticks` meanwhile.
    pub max_consecutive_misses: Option<u32>,
    /// After this many consecutive releases without a new valid state, the
    /// controller commands the safe output (before that it holds its last command).
    /// Default 20, as long as the plant holds a command (`command_timeout_ticks`):
    /// in contact a held command keeps the force, zero torque throws the tip
    /// off the surface (docs/MODEL.md §11a).
    pub stale_ticks: u32,
    /// After this many consecutive releases without a new valid state, the
    /// controller gives up: safe stop and a non-zero exit ("plant lost").
    pub plant_lost_ticks: u32,
    /// What the controller commands when it must act safely.
    pub safe_policy: SafePolicy,
    /// Realtime plant: after this many of its periods without a new command it
    /// applies its safe behaviour (zero torque plus `safe_damping`).
    pub command_timeout_ticks: u32,
    /// Joint damping the plant applies in its safe behaviour (N·m·s/rad).
    pub safe_damping: f64,
    /// Lockstep: how long a process waits for its peer's next message before
    /// it stops with an error (ms).
    pub lockstep_timeout_ms: u64,
    /// How long a process waits at start-up for its peer (ms).
    pub startup_timeout_ms: u64,
    /// Lockstep: receive buffer of the logger's subscriptions (samples per
    /// service), also the `subscriber_max_buffer_size` of every service. A whole
    /// lockstep run should fit, so the logger never loses samples.
    pub logger_buffer: usize,
    /// Realtime and triggered: the same, for runs on a clock. It sizes each
    /// service's data segment, and a subscriber leaving costs the publisher a
    /// walk over that segment (measured ≈ 60 µs at 2048, ≈ 0.4–1 ms at 16384),
    /// so it is kept to what the logger needs to ride out a stall (2 s at 1 kHz).
    pub realtime_logger_buffer: usize,
    /// Realtime and triggered: wake this long before each release (controller)
    /// or each sample (plant) to let iceoryx2 update the ports' connections, so
    /// a subscriber joining or leaving is paid before the tick, not inside its
    /// `send()` (ns, 0 = off). Default: 200 µs, at most a quarter of the
    /// period, for periods of 1 ms or more; 0 below. Either way the loops also
    /// update right after each tick's sends.
    pub connection_lead_ns: Option<u64>,
    /// Lockstep/triggered polling: busy-poll this long before yielding (ns).
    /// Default 0: poll with `sched_yield` from the start, which measured
    /// fastest here (3 processes on 2 cores: a spinning poller keeps its peer
    /// off the CPU it needs).
    pub poll_spin_ns: u64,
    /// CPU-latency (PM QoS) request held by every process on a clock while
    /// its loop runs, so idle CPUs stay in shallow idle states and wake fast
    /// (µs, or `"off"`). Default: 0 on a clock (idle CPUs poll: lowest wake-up
    /// latency, highest power), off in lockstep. See `shared::pm_qos`.
    pub cpu_latency_us: Option<CpuLatency>,
}

impl Default for RuntimeSpec {
    fn default() -> Self {
        Self {
            priority: 80,
            cpu: None,
            lock_memory: true,
            spin_ns: 0,
            release_offset_ns: None,
            deadline_ns: None,
            max_consecutive_misses: None,
            stale_ticks: 20,
            plant_lost_ticks: 1000,
            safe_policy: SafePolicy::ZeroTorque,
            command_timeout_ticks: 20,
            safe_damping: 2.0,
            lockstep_timeout_ms: 5_000,
            startup_timeout_ms: 30_000,
            logger_buffer: 16_384,
            realtime_logger_buffer: 2_048,
            connection_lead_ns: None,
            poll_spin_ns: 0,
            cpu_latency_us: None,
        }
    }
}

/// Default time span of the consecutive-miss safe stop (ns).
pub const MISS_STREAK_DEFAULT_NS: u64 = 50_000_000;

/// Shortest period (ns) whose default `connection_lead_ns` is not 0.
pub const LEAD_MIN_PERIOD_NS: u64 = 1_000_000;

/// Largest `logger_buffer` accepted (samples).
pub const MAX_LOGGER_BUFFER: usize = 1 << 20;

impl RuntimeSpec {
    /// The control period in ns.
    pub fn period_ns(timing: &Timing) -> u64 {
        (timing.period_s * 1e9).round() as u64
    }

    /// Deadline after the release (ns): `deadline_ns` or the period.
    pub fn deadline_ns(&self, timing: &Timing) -> u64 {
        self.deadline_ns.unwrap_or_else(|| Self::period_ns(timing))
    }

    /// Release offset after the plant's sample instant (ns).
    pub fn release_offset_ns(&self, timing: &Timing) -> u64 {
        self.release_offset_ns
            .unwrap_or_else(|| Self::period_ns(timing) / 4)
    }

    /// How long before each release the loops update their connections (ns):
    /// `connection_lead_ns`, or by default 200 µs but at most a quarter of the
    /// period, for periods of at least [`LEAD_MIN_PERIOD_NS`]; below that 0
    /// (the loops update right after each tick's sends instead: a second
    /// wake-up per period measured worse at 10 kHz, docs/BENCHMARKS.md).
    pub fn connection_lead_ns(&self, timing: &Timing) -> u64 {
        self.connection_lead_ns.unwrap_or_else(|| {
            let p = Self::period_ns(timing);
            if p >= LEAD_MIN_PERIOD_NS {
                (p / 4).min(200_000)
            } else {
                0
            }
        })
    }

    /// The consecutive-miss limit of the safe stop (0: never):
    /// `max_consecutive_misses`, or the ticks in 50 ms, at least 10.
    pub fn max_consecutive_misses(&self, timing: &Timing) -> u32 {
        self.max_consecutive_misses.unwrap_or_else(|| {
            let p = Self::period_ns(timing).max(1);
            u32::try_from((MISS_STREAK_DEFAULT_NS / p).max(10)).unwrap_or(u32::MAX)
        })
    }

    /// The CPU-latency request of a process (µs), or `None` for none:
    /// `cpu_latency_us` when set, else 0 on a clock and none in lockstep.
    pub fn cpu_latency_for(&self, lockstep: bool) -> Option<u32> {
        match self.cpu_latency_us {
            Some(CpuLatency::Off) => None,
            Some(CpuLatency::Us(us)) => Some(us),
            None if lockstep => None,
            None => Some(0),
        }
    }

    /// The logger buffer (and every service's largest receive buffer) of a run
    /// in lockstep (`logger_buffer`) or on a clock (`realtime_logger_buffer`).
    pub fn logger_buffer_for(&self, lockstep: bool) -> usize {
        if lockstep {
            self.logger_buffer
        } else {
            self.realtime_logger_buffer
        }
    }

    pub(super) fn validate(&self, v: &mut Validator, timing: &Timing) {
        let period = if timing.period_s.is_finite() && timing.period_s > 0.0 {
            Self::period_ns(timing)
        } else {
            0
        };
        v.check(
            (1..=99).contains(&self.priority),
            "runtime.priority",
            self.priority,
            "must be between 1 and 99 (SCHED_FIFO)",
        );
        if let Some(cpu) = self.cpu {
            v.check(
                cpu < 1024,
                "runtime.cpu",
                cpu,
                "must be a CPU number below 1024",
            );
        }
        if period > 0 {
            v.check(
                self.spin_ns < period,
                "runtime.spin_ns",
                self.spin_ns,
                "must be less than the period (timing.period_s) in ns",
            );
            if let Some(lead) = self.connection_lead_ns {
                v.check(
                    lead < period,
                    "runtime.connection_lead_ns",
                    lead,
                    "must be less than the period (timing.period_s) in ns",
                );
            }
            if let Some(o) = self.release_offset_ns {
                v.check(
                    o < period,
                    "runtime.release_offset_ns",
                    o,
                    "must be less than the period in ns",
                );
            }
            if let Some(d) = self.deadline_ns {
                v.check(
                    d > 0 && d <= period.saturating_mul(10),
                    "runtime.deadline_ns",
                    d,
                    "must be > 0 and at most 10 periods in ns",
                );
            }
        }
        v.check(
            self.stale_ticks >= 1,
            "runtime.stale_ticks",
            self.stale_ticks,
            "must be >= 1",
        );
        v.check(
            self.plant_lost_ticks >= self.stale_ticks,
            "runtime.plant_lost_ticks",
            self.plant_lost_ticks,
            "must be >= runtime.stale_ticks",
        );
        v.check(
            self.command_timeout_ticks >= 1,
            "runtime.command_timeout_ticks",
            self.command_timeout_ticks,
            "must be >= 1",
        );
        v.in_range(
            "runtime.safe_damping",
            self.safe_damping,
            0.0,
            1e3,
            "N·m·s/rad",
        );
        v.check(
            (1..=3_600_000).contains(&self.lockstep_timeout_ms),
            "runtime.lockstep_timeout_ms",
            self.lockstep_timeout_ms,
            "must be between 1 and 3600000 ms",
        );
        v.check(
            (1..=3_600_000).contains(&self.startup_timeout_ms),
            "runtime.startup_timeout_ms",
            self.startup_timeout_ms,
            "must be between 1 and 3600000 ms",
        );
        v.check(
            (2..=MAX_LOGGER_BUFFER).contains(&self.logger_buffer),
            "runtime.logger_buffer",
            self.logger_buffer,
            &format!("must be between 2 and {MAX_LOGGER_BUFFER} samples"),
        );
        v.check(
            (2..=MAX_LOGGER_BUFFER).contains(&self.realtime_logger_buffer),
            "runtime.realtime_logger_buffer",
            self.realtime_logger_buffer,
            &format!("must be between 2 and {MAX_LOGGER_BUFFER} samples"),
        );
        v.check(
            self.poll_spin_ns <= 10_000_000,
            "runtime.poll_spin_ns",
            self.poll_spin_ns,
            "must be at most 10000000 ns",
        );
    }
}
