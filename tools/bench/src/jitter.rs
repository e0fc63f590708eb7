//! Stage 2, wake-up lateness, like with like: cyclictest and the controller
//! in realtime mode at the same interval, priority and CPU, each condition for
//! the same number of wake-ups, A/B interleaved over several rounds:
//!
//! - cyclictest by default (it holds a 0 µs CPU latency request) and with
//!   `--laptop` (no request);
//! - the controller sleeping only and with the bounded spin, each with the
//!   request held (`runtime.cpu_latency_us = 0`, the default on a clock) and
//!   without it (`"off"`);
//! - a loaded floor: cyclictest on the controller's CPU while `fnnpid run`
//!   (plant, logger and a controller pinned to another CPU) runs.
//!
//! The loop with the request is compared with cyclictest by default, the loop
//! without it with cyclictest `--laptop`. Each condition's time is split over
//! the rounds, and the order of the conditions is reversed every other round,
//! so a drift of the (shared, noisy) machine falls on both sides of each A/B.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use hdrhistogram::Histogram;
use serde::Serialize;
use serde_json::Value;

use super::cyclictest;
use super::looprun::{self, Bins, LoopRun};
use super::stats::{self, Percentiles, Ratios};
use super::variant::{self, Variant};

/// Settings shared by cyclictest and the controller.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct JitterSettings {
    /// Wake-up interval (µs).
    pub interval_us: u64,
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// CPU both are pinned to.
    pub cpu: usize,
    /// Seconds per condition, summed over the rounds.
    pub seconds: f64,
    /// Bounded spin before each release in the spin run (µs).
    pub spin_us: u64,
    /// Interleaved rounds; each run lasts `seconds / rounds`.
    pub rounds: u32,
    /// CPU of the loaded floor's controller (none: one CPU only, no loaded floor).
    pub loaded_controller_cpu: Option<usize>,
}

/// cyclictest on the controller's CPU while the rest of the loop runs.
#[derive(Debug, Clone, Serialize)]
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
#[derive(Debug, Clone, Serialize)]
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
    pub rt: Value,
    /// The same, sleep run without the request.
    pub rt_off: Value,
    /// "degraded: …" notes of the controller, request held, if any.
    pub degraded: Value,
    /// The same without the request.
    pub degraded_off: Value,
    /// Percentile distributions `(percentile %, ns)` for the plot.
    pub distribution: Distributions,
    /// CPU and memory of plant_sim and controller in the sleep-only run.
    #[serde(skip)]
    pub usage: std::collections::BTreeMap<String, super::procs::ProcUsage>,
}

/// HdrHistogram-style percentile distributions of the runs.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Distributions {
    /// Controller, sleep only, request held.
    pub sleep: Vec<(f64, f64)>,
    /// Controller, with spin, request held.
    pub spin: Vec<(f64, f64)>,
    /// Controller, sleep only, no request.
    pub sleep_off: Vec<(f64, f64)>,
    /// Controller, with spin, no request.
    pub spin_off: Vec<(f64, f64)>,
    /// cyclictest default.
    pub cyclictest: Vec<(f64, f64)>,
    /// cyclictest `--laptop`.
    pub cyclictest_laptop: Vec<(f64, f64)>,
    /// cyclictest beside the loop (loaded floor).
    pub cyclictest_loaded: Vec<(f64, f64)>,
}

/// Merges the `lateness` intervals of a controller's `timing.hlog` (none
/// when the log is missing, unreadable or has no lateness).
pub fn lateness_from_hlog(path: &Path) -> Option<Histogram<u64>> {
    tools::report::hlog::read(path, Some("lateness"))
        .ok()
        .flatten()
        .filter(|h| !h.is_empty())
}

/// One controller condition over every round: its runs, merged.
#[derive(Default)]
struct LoopSide {
    runs: Vec<LoopRun>,
}

impl LoopSide {
    fn ticks(&self) -> u64 {
        self.runs
            .iter()
            .map(|r| r.timing_f64("ticks").unwrap_or(0.0) as u64)
            .sum()
    }

    fn misses(&self) -> u64 {
        self.runs
            .iter()
            .map(|r| r.timing_f64("misses").unwrap_or(0.0) as u64)
            .sum()
    }

    fn first(&self, key: &str) -> Value {
        self.runs
            .first()
            .and_then(|r| r.summary.get(key).cloned())
            .unwrap_or(Value::Null)
    }

    /// Lateness percentiles and distribution over the rounds: one round's
    /// `timing.lateness_ns` as the controller wrote it; several rounds merged
    /// from their `timing.hlog` (or, if a log is missing, the worst of the
    /// rounds per percentile, a conservative stand-in).
    fn lateness(&self) -> Result<(Percentiles, Vec<(f64, f64)>)> {
        let mut from_json = Vec::new();
        for run in &self.runs {
            let ticks = run.timing_f64("ticks").unwrap_or(0.0) as u64;
            let p = run
                .timing("lateness_ns")
                .and_then(|v| Percentiles::from_json(v, ticks))
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "timing.json of {} has no timing.lateness_ns",
                        run.dir.display()
                    )
                })?;
            from_json.push(p);
        }
        let hists: Option<Vec<Histogram<u64>>> = self
            .runs
            .iter()
            .map(|r| lateness_from_hlog(&r.dir.join("timing.hlog")))
            .collect();
        let merged = hists.map(|hs| {
            let mut total = stats::new_histogram();
            for h in &hs {
                let _ = total.add(h);
            }
            total
        });
        let p = match (from_json.as_slice(), &merged) {
            ([one], _) => *one,
            (_, Some(h)) => Percentiles::of(h),
            (all, None) => worst_of(all),
        };
        let dist = match &merged {
            Some(h) => stats::distribution(h),
            None => vec![
                (50.0, p.p50),
                (90.0, p.p90),
                (99.0, p.p99),
                (99.9, p.p999),
                (99.99, p.p9999),
                (100.0, p.max),
            ],
        };
        Ok((p, dist))
    }
}

/// Per percentile, the largest of several runs' (counts summed).
fn worst_of(all: &[Percentiles]) -> Percentiles {
    let mut w = Percentiles {
        p50: f64::NAN,
        p90: f64::NAN,
        p99: f64::NAN,
        p999: f64::NAN,
        p9999: f64::NAN,
        max: f64::NAN,
        count: 0,
    };
    for p in all {
        w.count += p.count;
        w.p50 = w.p50.max(p.p50);
        w.p90 = w.p90.max(p.p90);
        w.p99 = w.p99.max(p.p99);
        w.p999 = w.p999.max(p.p999);
        w.p9999 = w.p9999.max(p.p9999);
        w.max = w.max.max(p.max);
    }
    w
}

/// One realtime controller run at the jitter settings for `seconds`,
/// spinning `spin_us`, with or without the CPU latency request.
#[allow(clippy::too_many_arguments)]
fn controller_run(
    bins: &Bins,
    scenario_text: &str,
    origin: &str,
    s: &JitterSettings,
    seconds: f64,
    spin_us: u64,
    request: bool,
    dir: &Path,
    tick: &mut dyn FnMut(),
) -> Result<LoopRun> {
    std::fs::create_dir_all(dir)?;
    let variant = Variant {
        period_s: Some(s.interval_us as f64 * 1e-6),
        duration_s: Some(seconds),
        priority: Some(s.priority),
        cpu: Some(s.cpu),
        runtime: variant::timing_run_keys_with(spin_us, request),
    };
    let scen = dir.join("scenario.toml");
    variant.write(scenario_text, origin, &scen)?;
    let timeout = Duration::from_secs_f64(seconds * 3.0 + 60.0);
    looprun::plant_and_controller(bins, &scen, "realtime", &[], dir, timeout, tick)
}

/// Extra seconds the loop of the loaded floor runs beyond cyclictest (its
/// start-up before cyclictest starts, and a margin at the end).
pub const LOADED_MARGIN_S: f64 = 2.0;

/// cyclictest (default) on `s.cpu` while `fnnpid run` runs with its
/// controller pinned to `controller_cpu`; returns cyclictest's outcome and
/// the loop's (misses, ticks).
#[allow(clippy::too_many_arguments)]
fn loaded_run(
    bins: &Bins,
    cyclictest_exe: &Path,
    scenario_text: &str,
    origin: &str,
    controller_args: &[String],
    s: &JitterSettings,
    controller_cpu: usize,
    seconds: f64,
    loops: u64,
    dir: &Path,
    tick: &mut dyn FnMut(),
) -> Result<(cyclictest::Outcome, [u64; 2])> {
    std::fs::create_dir_all(dir)?;
    let variant = Variant {
        period_s: Some(s.interval_us as f64 * 1e-6),
        duration_s: Some(seconds + LOADED_MARGIN_S),
        priority: Some(s.priority),
        cpu: Some(controller_cpu),
        runtime: variant::timing_run_keys_with(0, true),
    };
    let scen = dir.join("scenario.toml");
    variant.write(scenario_text, origin, &scen)?;
    let timeout = Duration::from_secs_f64(seconds * 3.0 + 60.0);
    let ct_log = dir.join("cyclictest.log");
    let run_dir = dir.join("run");
    let (run, ct) = looprun::fnnpid_run_with(
        bins,
        &scen,
        "realtime",
        &run_dir,
        controller_args,
        timeout,
        tick,
        |g| {
            looprun::wait_for_process(g, "controller", Duration::from_secs(30))?;
            // The controller announces its run once its real-time set-up is
            // done and its ports are open (the launcher passes the line on);
            // the plant's clock starts right after. Best effort: the loop runs
            // LOADED_MARGIN_S longer than cyclictest in any case.
            looprun::wait_for_line(
                g,
                &looprun::fnnpid_run_log(&run_dir),
                &["[controller]", " mode, "],
                Duration::from_secs(10),
            );
            std::thread::sleep(Duration::from_millis(300));
            cyclictest::run(
                cyclictest_exe,
                s.interval_us,
                loops,
                s.priority,
                s.cpu,
                false,
                &ct_log,
            )
        },
    )?;
    let n = |k: &str| run.timing_f64(k).unwrap_or(0.0) as u64;
    Ok((ct, [n("misses"), n("ticks")]))
}

/// The conditions of one round, in their order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cond {
    Cyclictest,
    CyclictestLaptop,
    Sleep,
    SleepOff,
    Spin,
    SpinOff,
    Loaded,
}

/// The order of round `r`: the A/B pairs side by side, reversed every other round.
fn round_order(r: u32) -> Vec<Cond> {
    let mut v = vec![
        Cond::Cyclictest,
        Cond::CyclictestLaptop,
        Cond::Sleep,
        Cond::SleepOff,
        Cond::Spin,
        Cond::SpinOff,
        Cond::Loaded,
    ];
    if r % 2 == 1 {
        v.reverse();
    }
    v
}

fn merge_ct(into: &mut Option<cyclictest::Outcome>, o: cyclictest::Outcome) {
    match into {
        Some(a) => a.merge(&o),
        None => *into = Some(o),
    }
}

/// Runs stage 2.
#[allow(clippy::too_many_arguments)]
pub fn run(
    bins: &Bins,
    cyclictest_exe: &Path,
    scenario_text: &str,
    origin: &str,
    controller_args: &[String],
    s: JitterSettings,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<JitterReport> {
    std::fs::create_dir_all(dir)?;
    let rounds = s.rounds.max(1);
    let seconds = s.seconds / f64::from(rounds);
    let loops = ((seconds * 1e6) / s.interval_us as f64).round().max(1.0) as u64;
    let (mut ct, mut ct_laptop, mut ct_loaded) = (None, None, None);
    let mut loaded_error = None;
    let mut loaded_loop = [0u64; 2];
    let mut sides: [LoopSide; 4] = Default::default();
    for r in 0..rounds {
        let rd = dir.join(format!("round{}", r + 1));
        std::fs::create_dir_all(&rd)?;
        for c in round_order(r) {
            super::procs::check_interrupt()?;
            let ct_run = |laptop: bool, name: &str| {
                cyclictest::run(
                    cyclictest_exe,
                    s.interval_us,
                    loops,
                    s.priority,
                    s.cpu,
                    laptop,
                    &rd.join(name),
                )
            };
            let (spin, request, side, name) = match c {
                Cond::Cyclictest => {
                    merge_ct(&mut ct, ct_run(false, "cyclictest.log")?);
                    tick();
                    continue;
                }
                Cond::CyclictestLaptop => {
                    merge_ct(&mut ct_laptop, ct_run(true, "cyclictest-laptop.log")?);
                    tick();
                    continue;
                }
                Cond::Loaded => {
                    if loaded_error.is_some() {
                        continue;
                    }
                    let Some(cpu) = s.loaded_controller_cpu else {
                        loaded_error = Some(
                            "one CPU only: no other CPU for the loop's controller".to_string(),
                        );
                        continue;
                    };
                    match loaded_run(
                        bins,
                        cyclictest_exe,
                        scenario_text,
                        origin,
                        controller_args,
                        &s,
                        cpu,
                        seconds,
                        loops,
                        &rd.join("loaded"),
                        &mut tick,
                    ) {
                        Ok((o, l)) => {
                            merge_ct(&mut ct_loaded, o);
                            loaded_loop[0] += l[0];
                            loaded_loop[1] += l[1];
                        }
                        Err(e) => {
                            super::procs::check_interrupt()?;
                            loaded_error = Some(format!("{e:#}"));
                            ct_loaded = None;
                        }
                    }
                    continue;
                }
                Cond::Sleep => (0, true, 0, "sleep"),
                Cond::Spin => (s.spin_us, true, 1, "spin"),
                Cond::SleepOff => (0, false, 2, "sleep-off"),
                Cond::SpinOff => (s.spin_us, false, 3, "spin-off"),
            };
            let run = controller_run(
                bins,
                scenario_text,
                origin,
                &s,
                seconds,
                spin,
                request,
                &rd.join(name),
                &mut tick,
            )?;
            sides[side].runs.push(run);
        }
    }
    let (Some(ct), Some(ct_laptop)) = (ct, ct_laptop) else {
        anyhow::bail!("no cyclictest run (zero rounds)");
    };
    let (sleep_ns, sleep_dist) = sides[0].lateness()?;
    let (spin_ns, spin_dist) = sides[1].lateness()?;
    let (sleep_off_ns, sleep_off_dist) = sides[2].lateness()?;
    let (spin_off_ns, spin_off_dist) = sides[3].lateness()?;
    let cyclictest_ns = ct.percentiles();
    let cyclictest_laptop_ns = ct_laptop.percentiles();
    let loaded = ct_loaded.as_ref().map(|o| {
        let p = o.percentiles();
        LoadedFloor {
            over_unloaded: Ratios::of(&p, &cyclictest_ns),
            sleep_over_loaded: Ratios::of(&sleep_ns, &p),
            cyclictest_ns: p,
            controller_cpu: s.loaded_controller_cpu.unwrap_or(s.cpu),
            command: o.command.clone(),
            beside: format!(
                "`fnnpid run --mode realtime` (plant_sim, logger, controller pinned to CPU {})",
                s.loaded_controller_cpu.unwrap_or(s.cpu)
            ),
            loop_misses: loaded_loop[0],
            loop_ticks: loaded_loop[1],
        }
    });
    Ok(JitterReport {
        settings: JitterSettings { rounds, ..s },
        sleep_over_cyclictest: Ratios::of(&sleep_ns, &cyclictest_ns),
        spin_over_cyclictest: Ratios::of(&spin_ns, &cyclictest_ns),
        sleep_off_over_cyclictest_laptop: Ratios::of(&sleep_off_ns, &cyclictest_laptop_ns),
        spin_off_over_cyclictest_laptop: Ratios::of(&spin_off_ns, &cyclictest_laptop_ns),
        cyclictest_laptop_over_cyclictest: Ratios::of(&cyclictest_laptop_ns, &cyclictest_ns),
        sleep_off_over_sleep: Ratios::of(&sleep_off_ns, &sleep_ns),
        loaded,
        loaded_error,
        misses: [sides[0].misses(), sides[1].misses()],
        misses_off: [sides[2].misses(), sides[3].misses()],
        ticks: [
            sides[0].ticks(),
            sides[1].ticks(),
            sides[2].ticks(),
            sides[3].ticks(),
        ],
        cyclictest_command: ct.command.clone(),
        cyclictest_laptop_command: ct_laptop.command.clone(),
        rt: sides[0].first("rt"),
        rt_off: sides[2].first("rt"),
        degraded: sides[0].first("degraded"),
        degraded_off: sides[2].first("degraded"),
        distribution: Distributions {
            sleep: sleep_dist,
            spin: spin_dist,
            sleep_off: sleep_off_dist,
            spin_off: spin_off_dist,
            cyclictest: stats::distribution(&ct.hist),
            cyclictest_laptop: stats::distribution(&ct_laptop.hist),
            cyclictest_loaded: ct_loaded
                .as_ref()
                .map(|o| stats::distribution(&o.hist))
                .unwrap_or_default(),
        },
        usage: sides[0]
            .runs
            .first()
            .map(|r| r.usage.clone())
            .unwrap_or_default(),
        sleep_ns,
        spin_ns,
        sleep_off_ns,
        spin_off_ns,
        cyclictest_ns,
        cyclictest_laptop_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_alternate_the_order_and_keep_each_pair_adjacent() {
        let a = round_order(0);
        let b = round_order(1);
        assert_eq!(a.len(), 7);
        assert_eq!(a.first(), b.last());
        assert_eq!(a.last(), b.first());
        for order in [&a, &b] {
            let at = |c: Cond| order.iter().position(|x| *x == c).unwrap();
            assert_eq!(at(Cond::Cyclictest).abs_diff(at(Cond::CyclictestLaptop)), 1);
            assert_eq!(at(Cond::Sleep).abs_diff(at(Cond::SleepOff)), 1);
            assert_eq!(at(Cond::Spin).abs_diff(at(Cond::SpinOff)), 1);
        }
    }

    #[test]
    fn worst_of_takes_each_percentile_s_largest() {
        let p = |x: f64| Percentiles {
            count: 10,
            p50: x,
            p90: x,
            p99: 10.0 - x,
            p999: x,
            p9999: x,
            max: x,
        };
        let w = worst_of(&[p(1.0), p(3.0)]);
        assert_eq!(w.count, 20);
        assert_eq!(w.p50, 3.0);
        assert_eq!(w.p99, 9.0);
        assert!(w.is_finite());
    }

    #[test]
    fn hlog_lateness_intervals_are_merged() {
        use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
        use hdrhistogram::serialization::V2Serializer;
        let mut a = stats::new_histogram();
        a.record(1000).unwrap();
        let mut b = stats::new_histogram();
        b.record(3000).unwrap();
        let mut buf = Vec::new();
        {
            let mut ser = V2Serializer::new();
            let mut w = IntervalLogWriterBuilder::new()
                .begin_log_with(&mut buf, &mut ser)
                .unwrap();
            let d = Duration::from_secs(1);
            w.write_histogram(&a, Duration::ZERO, d, Tag::new("lateness"))
                .unwrap();
            w.write_histogram(&b, d, d, Tag::new("compute")).unwrap();
            w.write_histogram(&b, d, d, Tag::new("lateness")).unwrap();
        }
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.hlog");
        std::fs::write(&p, buf).unwrap();
        let h = lateness_from_hlog(&p).unwrap();
        assert_eq!(h.len(), 2);
        assert!(h.max() >= 3000 && h.max() < 3010);
    }
}
