//! What stage 2 reports: its settings, the lateness of each condition, the
//! ratios like with like, the loaded floor and the percentile curves.

use serde::{Deserialize, Serialize};

use crate::looprun::LoopSettings;
use crate::procs::ProcUsage;
use crate::stats::{Percentiles, Ratios};

/// Settings shared by cyclictest and the controller.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct JitterSettings {
    /// The loop's rate, priority, CPU, seconds per condition and rounds.
    #[serde(flatten)]
    pub run: LoopSettings,
    /// Bounded spin before each release in the spin run (µs).
    pub spin_us: u64,
    /// CPU of the loaded floor's controller (none: one CPU only, no loaded floor).
    pub loaded_controller_cpu: Option<usize>,
}

/// cyclictest on the controller's CPU while the rest of the loop runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoadedFloor {
    /// cyclictest wake-up latency, default (request held) (ns).
    pub cyclictest_ns: Percentiles,
    /// Loaded / unloaded cyclictest, per percentile.
    pub over_unloaded: Ratios,
    /// Controller sleeping only, with the request / loaded cyclictest.
    pub sleep_over_loaded: Ratios,
    /// CPU the loop's controller was pinned to (away from cyclictest's).
    pub controller_cpu: usize,
    /// The cyclictest command line.
    pub command: String,
    /// What ran beside cyclictest.
    pub beside: String,
    /// Deadline misses and ticks of the loop that ran beside it.
    pub loop_misses: u64,
    /// Ticks of the loop that ran beside it.
    pub loop_ticks: u64,
}

/// What stage 2 measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JitterReport {
    /// The settings.
    pub settings: JitterSettings,
    /// Controller release lateness, sleeping only, request held (ns).
    pub sleep_ns: Percentiles,
    /// Controller release lateness with the bounded spin, request held (ns).
    pub spin_ns: Percentiles,
    /// Controller release lateness, sleeping only, no request (ns).
    pub sleep_off_ns: Percentiles,
    /// Controller release lateness with the bounded spin, no request (ns).
    pub spin_off_ns: Percentiles,
    /// cyclictest wake-up latency, default: request held (ns, 1 µs resolution).
    pub cyclictest_ns: Percentiles,
    /// cyclictest wake-up latency with `--laptop`: no request (ns).
    pub cyclictest_laptop_ns: Percentiles,
    /// Sleep only, request held / cyclictest default, per percentile.
    pub sleep_over_cyclictest: Ratios,
    /// With spin, request held / cyclictest default, per percentile.
    pub spin_over_cyclictest: Ratios,
    /// Sleep only, no request / cyclictest `--laptop`, per percentile.
    pub sleep_off_over_cyclictest_laptop: Ratios,
    /// With spin, no request / cyclictest `--laptop`, per percentile.
    pub spin_off_over_cyclictest_laptop: Ratios,
    /// What the request does to the floor: cyclictest `--laptop` / default.
    pub cyclictest_laptop_over_cyclictest: Ratios,
    /// What the request does to the loop: sleep only, no request / request held.
    pub sleep_off_over_sleep: Ratios,
    /// The loaded floor (none when it could not run; see `loaded_error`).
    pub loaded: Option<LoadedFloor>,
    /// Why the loaded floor is missing.
    pub loaded_error: Option<String>,
    /// Deadline misses, request held (sleep only, with spin).
    pub misses: [u64; 2],
    /// Deadline misses, no request (sleep only, with spin).
    pub misses_off: [u64; 2],
    /// Release slots of each controller condition (sleep, spin, sleep off, spin off).
    pub ticks: [u64; 4],
    /// The cyclictest command line (default; one round).
    pub cyclictest_command: String,
    /// The cyclictest `--laptop` command line (one round).
    pub cyclictest_laptop_command: String,
    /// Real-time settings the controller reported (asked and granted), sleep
    /// run with the request held (first round).
    pub rt: Option<runfolder::Rt>,
    /// The same, sleep run without the request.
    pub rt_off: Option<runfolder::Rt>,
    /// "degraded: …" notes of the controller, request held, if any.
    pub degraded: Option<Vec<String>>,
    /// The same without the request.
    pub degraded_off: Option<Vec<String>>,
    /// Percentile distributions `(percentile %, ns)` for the plot.
    pub distribution: Distributions,
    /// Each round's ratios, for the spread the regression gate allows
    /// (absent in files written before it).
    #[serde(default)]
    pub rounds: Vec<JitterRound>,
    /// The histograms the bench writes beside bench.json
    /// ([`super::HIST_FILES`]).
    #[serde(skip)]
    pub hist: Vec<(String, runfolder::hist::CyclicHist)>,
    /// CPU and memory of plant_sim and controller in the sleep-only run.
    #[serde(skip)]
    pub usage: std::collections::BTreeMap<String, ProcUsage>,
}

/// One round's ratios against the same round's cyclictest (default).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct JitterRound {
    /// Sleep only, request held / cyclictest, per percentile.
    pub sleep_over_cyclictest: Ratios,
    /// With spin, request held / cyclictest, per percentile.
    pub spin_over_cyclictest: Ratios,
}

/// HdrHistogram-style percentile distributions of the runs.
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
pub struct Distributions {
    /// Controller, sleep only, request held.
    #[serde(deserialize_with = "crate::nan::points")]
    pub sleep: Vec<(f64, f64)>,
    /// Controller, with spin, request held.
    #[serde(deserialize_with = "crate::nan::points")]
    pub spin: Vec<(f64, f64)>,
    /// Controller, sleep only, no request.
    #[serde(deserialize_with = "crate::nan::points")]
    pub sleep_off: Vec<(f64, f64)>,
    /// Controller, with spin, no request.
    #[serde(deserialize_with = "crate::nan::points")]
    pub spin_off: Vec<(f64, f64)>,
    /// cyclictest default.
    #[serde(deserialize_with = "crate::nan::points")]
    pub cyclictest: Vec<(f64, f64)>,
    /// cyclictest `--laptop`.
    #[serde(deserialize_with = "crate::nan::points")]
    pub cyclictest_laptop: Vec<(f64, f64)>,
    /// cyclictest beside the loop (loaded floor).
    #[serde(deserialize_with = "crate::nan::points")]
    pub cyclictest_loaded: Vec<(f64, f64)>,
}
