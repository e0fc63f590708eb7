//! The bench's output: `bench.json` (every figure) and `bench.md` (the tables),
//! and the targets each figure is held against.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::Value;

use super::compute::ComputeReport;
use super::jitter::JitterReport;
use super::lockstep::LockstepReport;
use super::machine::{Machine, RtProbe};
use super::procs::ProcUsage;
use super::rate::RateReport;
use super::rtt::RttReport;
use super::stats::{Percentiles, Ratios};

/// One target, and whether this run met it.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// What is compared.
    pub figure: String,
    /// Where the value is in bench.json.
    pub key: String,
    /// The value measured (null in bench.json when missing or invalid).
    pub value: f64,
    /// The rule, e.g. `≤ 1.3`.
    pub target: String,
    /// The value meets the rule; never for a missing or invalid value.
    pub met: bool,
}

/// How a target compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// At most.
    Le(f64),
    /// At least.
    Ge(f64),
    /// Exactly.
    Eq(f64),
}

/// Everything one bench run measured.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// The command line, as typed.
    pub command: String,
    /// `--quick` was given.
    pub quick: bool,
    /// Start time (Unix seconds).
    pub started_unix_s: u64,
    /// Duration of the whole bench (s).
    pub elapsed_s: f64,
    /// Scenario file the runs are based on.
    pub scenario: String,
    /// Controller law of the process runs.
    pub controller: String,
    /// The machine.
    pub machine: Machine,
    /// Real-time settings this user may take (probed by the bench itself).
    pub rt_probe: RtProbe,
    /// Real-time settings the controller asked for and was granted (jitter run).
    pub rt_granted: Value,
    /// "degraded: …" notes of the controller.
    pub degraded: Value,
    /// Stage 1.
    pub ipc: Option<RttReport>,
    /// Stage 2.
    pub jitter: Option<JitterReport>,
    /// Stage 3.
    pub rate: Option<RateReport>,
    /// Stage 4.
    pub lockstep: Option<LockstepReport>,
    /// Stage 5, per law (ns).
    pub compute_ns: BTreeMap<String, Percentiles>,
    /// Stage 5 in full.
    pub compute: Option<ComputeReport>,
    /// Stage 6: per run, per process.
    pub footprint: BTreeMap<String, BTreeMap<String, ProcUsage>>,
    /// The targets, each with its rule and verdict.
    pub targets: Vec<Target>,
    /// Stages that failed, with why.
    pub errors: BTreeMap<String, String>,
}

/// A target; a value that is not finite (missing, or an invalid ratio) is
/// never met.
pub fn target(figure: &str, key: &str, value: f64, rule: Rule) -> Target {
    let (met, text) = match rule {
        Rule::Le(b) => (value <= b, format!("≤ {b}")),
        Rule::Ge(b) => (value >= b, format!("≥ {b}")),
        Rule::Eq(b) => (value == b, format!("= {b}")),
    };
    Target {
        figure: figure.to_string(),
        key: key.to_string(),
        value,
        target: text,
        met: value.is_finite() && met,
    }
}

impl BenchReport {
    /// Fills [`BenchReport::targets`] from the figures present.
    pub fn evaluate(&mut self) {
        let mut t = Vec::new();
        if let Some(i) = &self.ipc {
            t.push(target(
                "loop RTT p50 / bare iceoryx2 RTT p50",
                "ipc.loop_over_iceoryx2.p50",
                i.loop_over_iceoryx2.p50,
                Rule::Le(1.3),
            ));
            t.push(target(
                "loop RTT minus the plant step p50 / bare iceoryx2 RTT p50",
                "ipc.loop_minus_plant_step_over_iceoryx2_p50",
                i.loop_minus_plant_step_over_iceoryx2_p50
                    .unwrap_or(f64::NAN),
                Rule::Le(1.2),
            ));
            t.push(target(
                "Unix-socket RTT p50 / loop RTT p50",
                "ipc.uds_over_loop.p50",
                i.uds_over_loop.p50,
                Rule::Ge(5.0),
            ));
        }
        if let Some(j) = &self.jitter {
            t.push(target(
                "lateness p99 sleep only, request held / cyclictest p99 (default)",
                "jitter.sleep_over_cyclictest.p99",
                j.sleep_over_cyclictest.p99,
                Rule::Le(1.2),
            ));
            t.push(target(
                "lateness p99 with spin, request held / cyclictest p99 (default)",
                "jitter.spin_over_cyclictest.p99",
                j.spin_over_cyclictest.p99,
                Rule::Le(0.2),
            ));
        }
        if let Some(r) = &self.rate {
            for hz in [1000u64, 10_000] {
                let i = r.rows.iter().position(|row| row.hz == hz);
                let v = i
                    .and_then(|i| r.rows[i].lateness_over_cyclictest_p99)
                    .unwrap_or(f64::NAN);
                t.push(target(
                    &format!(
                        "lateness p99 / cyclictest p99 at {} kHz (rate sweep)",
                        hz / 1000
                    ),
                    &format!(
                        "rate.rows[{}].lateness_over_cyclictest_p99",
                        i.map_or("absent".into(), |i| i.to_string())
                    ),
                    v,
                    Rule::Le(1.2),
                ));
            }
            t.push(target(
                "highest rate at which it and every lower rate have miss ratio ≤ max(1e-3, 2 × cyclictest late share) (Hz)",
                "rate.max_clean_hz",
                r.max_clean_hz,
                Rule::Ge(10_000.0),
            ));
        }
        if let Some(l) = &self.lockstep {
            t.push(target(
                "lockstep / in-process ticks/s",
                "lockstep.ratio",
                l.ratio,
                Rule::Ge(0.5),
            ));
        }
        if self.jitter.is_some() {
            t.push(target(
                "CPU latency granted to the controller (µs)",
                "rt_granted.granted.cpu_latency_us",
                self.rt_granted
                    .get("granted")
                    .and_then(|g| g.get("cpu_latency_us"))
                    .and_then(Value::as_f64)
                    .unwrap_or(f64::NAN),
                Rule::Eq(0.0),
            ));
        }
        if let Some(c) = &self.compute {
            let worst = c
                .share_pct
                .values()
                .filter_map(|m| m.get("10000"))
                .map(|s| s[0])
                .fold(f64::NAN, f64::max);
            t.push(target(
                "controller compute p50 at 10 kHz (% of period, worst law)",
                "compute.share_pct",
                worst,
                Rule::Le(5.0),
            ));
        }
        self.targets = t;
    }

    /// Writes `bench.json` and `bench.md` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).context("cannot serialize bench.json")?;
        let p = dir.join("bench.json");
        std::fs::write(&p, json).with_context(|| format!("cannot write {}", p.display()))?;
        let p = dir.join("bench.md");
        std::fs::write(&p, self.markdown())
            .with_context(|| format!("cannot write {}", p.display()))?;
        Ok(())
    }

    /// The report as Markdown tables.
    pub fn markdown(&self) -> String {
        let mut m = String::new();
        let _ = self.write_markdown(&mut m);
        m
    }

    fn write_markdown(&self, m: &mut String) -> std::fmt::Result {
        let mc = &self.machine;
        writeln!(m, "Command: `{}`  ", self.command)?;
        writeln!(
            m,
            "Machine: {} ({} cores), kernel {} ({}{}), clock source {}{}; bench took {:.0} s.\n",
            mc.cpu_model,
            mc.cores,
            mc.kernel,
            mc.preemption,
            if mc.preempt_rt {
                ", PREEMPT_RT"
            } else {
                ", not PREEMPT_RT"
            },
            mc.clocksource,
            if mc.virtualized {
                ", virtual machine"
            } else {
                ""
            },
            self.elapsed_s
        )?;
        writeln!(
            m,
            "Real-time: SCHED_FIFO {}, mlockall {}, root {}; controller granted: {}; degraded: {}.\n",
            yes(self.rt_probe.sched_fifo),
            yes(self.rt_probe.mlockall),
            yes(self.rt_probe.root),
            compact(&self.rt_granted),
            compact(&self.degraded)
        )?;
        if !self.targets.is_empty() {
            writeln!(
                m,
                "| target | measured | rule | met |\n| --- | ---: | --- | --- |"
            )?;
            for t in &self.targets {
                writeln!(
                    m,
                    "| {} (`{}`) | {} | {} | {} |",
                    t.figure,
                    t.key,
                    ratio_text(t.value),
                    t.target,
                    if t.met { "yes" } else { "**no**" }
                )?;
            }
            writeln!(m)?;
        }
        if let Some(i) = &self.ipc {
            writeln!(
                m,
                "### IPC round trip ({} round trips per ping-pong, {} lockstep ticks; payload {} B out, {} B back)\n",
                i.samples, i.loop_ticks, i.payload_bytes[0], i.payload_bytes[1]
            )?;
            writeln!(
                m,
                "| µs | p50 | p99 | p99.9 | max |\n| --- | ---: | ---: | ---: | ---: |"
            )?;
            row_us(
                m,
                "lockstep loop (command → plant step → state)",
                &i.loop_rtt_ns,
            )?;
            row_us(
                m,
                "bare iceoryx2 ping-pong, busy-polled",
                &i.iceoryx2_rtt_ns,
            )?;
            row_us(m, "Unix socket ping-pong, blocking", &i.uds_rtt_ns)?;
            row_us(m, "Unix socket ping-pong, busy-polled", &i.uds_spin_rtt_ns)?;
            row_ratio(m, "ratio loop / iceoryx2", &i.loop_over_iceoryx2)?;
            row_ratio(m, "ratio Unix socket / loop", &i.uds_over_loop)?;
            writeln!(m, "\nLoop round trip source: {}.", i.loop_rtt_source)?;
            if let (Some(a), Some(r)) = (
                i.loop_minus_plant_step_p50_ns,
                i.loop_minus_plant_step_over_iceoryx2_p50,
            ) {
                writeln!(
                    m,
                    "Without the plant's own step (p50 of `Plant::step` subtracted): {} µs, {} × the bare iceoryx2 round trip.",
                    num(a / 1e3),
                    ratio_text(r)
                )?;
            }
            writeln!(m)?;
        }
        if let Some(j) = &self.jitter {
            let s = &j.settings;
            writeln!(
                m,
                "### Wake-up lateness at {} µs, SCHED_FIFO {}, CPU {}, {} s per condition in {} interleaved round(s) (spin {} µs)\n",
                s.interval_us, s.priority, s.cpu, s.seconds, s.rounds, s.spin_us
            )?;
            writeln!(
                m,
                "\"Request\": a 0 µs CPU latency request held on `/dev/cpu_dma_latency` for the whole run \
                 (cyclictest's default; the controller's `runtime.cpu_latency_us = 0`). \
                 Like is compared with like: the loop with the request against cyclictest by default, \
                 without it against `cyclictest --laptop`.\n"
            )?;
            writeln!(
                m,
                "| µs | p50 | p99 | p99.9 | max |\n| --- | ---: | ---: | ---: | ---: |"
            )?;
            row_us(m, "cyclictest, request (default)", &j.cyclictest_ns)?;
            row_us(m, "controller, sleep only, request", &j.sleep_ns)?;
            row_us(m, "controller, with spin, request", &j.spin_ns)?;
            row_us(
                m,
                "cyclictest --laptop, no request",
                &j.cyclictest_laptop_ns,
            )?;
            row_us(m, "controller, sleep only, no request", &j.sleep_off_ns)?;
            row_us(m, "controller, with spin, no request", &j.spin_off_ns)?;
            if let Some(l) = &j.loaded {
                row_us(
                    m,
                    "cyclictest, request, loaded (beside the loop)",
                    &l.cyclictest_ns,
                )?;
            }
            row_ratio(
                m,
                "ratio sleep / cyclictest, request",
                &j.sleep_over_cyclictest,
            )?;
            row_ratio(
                m,
                "ratio spin / cyclictest, request",
                &j.spin_over_cyclictest,
            )?;
            row_ratio(
                m,
                "ratio sleep / cyclictest --laptop, no request",
                &j.sleep_off_over_cyclictest_laptop,
            )?;
            row_ratio(
                m,
                "ratio spin / cyclictest --laptop, no request",
                &j.spin_off_over_cyclictest_laptop,
            )?;
            row_ratio(
                m,
                "ratio cyclictest --laptop / default (the request's effect on the floor)",
                &j.cyclictest_laptop_over_cyclictest,
            )?;
            row_ratio(
                m,
                "ratio sleep no request / request (its effect on the loop)",
                &j.sleep_off_over_sleep,
            )?;
            if let Some(l) = &j.loaded {
                row_ratio(m, "ratio loaded / unloaded cyclictest", &l.over_unloaded)?;
                row_ratio(
                    m,
                    "ratio sleep, request / loaded cyclictest",
                    &l.sleep_over_loaded,
                )?;
            }
            writeln!(
                m,
                "\nMisses (of {} / {} / {} / {} releases): sleep {}, spin {} with the request; sleep {}, spin {} without.  ",
                j.ticks[0],
                j.ticks[1],
                j.ticks[2],
                j.ticks[3],
                j.misses[0],
                j.misses[1],
                j.misses_off[0],
                j.misses_off[1]
            )?;
            writeln!(
                m,
                "cyclictest, each round: `{}`; `{}`.  ",
                j.cyclictest_command, j.cyclictest_laptop_command
            )?;
            match (&j.loaded, &j.loaded_error) {
                (Some(l), _) => writeln!(
                    m,
                    "Loaded floor, each round: `{}` beside {} ({} misses of {} ticks in all).\n",
                    l.command, l.beside, l.loop_misses, l.loop_ticks
                )?,
                (None, Some(e)) => {
                    writeln!(m, "Loaded floor: not measured: {}.\n", e.replace('\n', " "))?;
                }
                (None, None) => writeln!(m)?,
            }
            writeln!(
                m,
                "Without the request the controller reported: {}; degraded: {}.\n",
                compact(&j.rt_off),
                compact(&j.degraded_off)
            )?;
        }
        if let Some(r) = &self.rate {
            writeln!(
                m,
                "### Rate sweep (realtime, plant + controller + logger, {} s per rate)\n",
                r.seconds
            )?;
            let phases = r.rows.iter().any(|row| !row.phases_p99_ns.is_empty());
            write!(
                m,
                "| rate | ticks | misses | miss ratio | clean limit | clean | lateness p99 µs | cyclictest p99 µs | ratio p99 | lateness p99.9 µs |"
            )?;
            if phases {
                write!(m, " p99 µs wake / drain / compute / send / connect |")?;
            }
            writeln!(
                m,
                " spin µs | CPU % plant / controller / logger | logger lost | cyclictest late > 1 period |"
            )?;
            write!(
                m,
                "| ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"
            )?;
            if phases {
                write!(m, " --- |")?;
            }
            writeln!(m, " ---: | --- | ---: | ---: |")?;
            for row in &r.rows {
                let cpu = |k: &str| {
                    row.cpu_pct
                        .get(k)
                        .map_or("–".to_string(), |v| format!("{v:.0}"))
                };
                write!(
                    m,
                    "| {} Hz | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    row.hz,
                    row.ticks,
                    row.misses,
                    sci(row.miss_ratio),
                    sci(row.miss_ratio_limit),
                    if row.clean { "yes" } else { "**no**" },
                    num(row.lateness_p99_ns / 1e3),
                    num(row.cyclictest_p99_ns / 1e3),
                    ratio_text(row.lateness_over_cyclictest_p99.unwrap_or(f64::NAN)),
                    num(row.lateness_p999_ns / 1e3),
                )?;
                if phases {
                    let ph: Vec<String> = super::rate::PHASES
                        .iter()
                        .map(|p| {
                            row.phases_p99_ns
                                .get(*p)
                                .map_or("–".into(), |v| num(v / 1e3))
                        })
                        .collect();
                    write!(m, " {} |", ph.join(" / "))?;
                }
                writeln!(
                    m,
                    " {} | {} / {} / {} | {} | {} of {} |",
                    row.spin_us,
                    cpu("plant_sim"),
                    cpu("controller"),
                    cpu("logger"),
                    row.log_lost.map_or("–".into(), |v| v.to_string()),
                    row.cyclictest_late,
                    row.cyclictest_loops,
                )?;
            }
            for row in r.rows.iter().filter(|r| r.error.is_some()) {
                let e = row.error.as_deref().unwrap_or("");
                writeln!(m, "\n{} Hz failed: {}", row.hz, e.replace('\n', " "))?;
            }
            writeln!(
                m,
                "\nClean: the run completed and its miss ratio ≤ max(1e-3, 2 × cyclictest's share of wake-ups \
                 later than one period) at that rate. Highest rate at which it and every lower rate are clean: {} Hz.\n",
                r.max_clean_hz
            )?;
        }
        if let Some(l) = &self.lockstep {
            writeln!(
                m,
                "### Lockstep throughput ({} ticks, {} in the short run)\n",
                l.ticks, l.short_ticks
            )?;
            writeln!(
                m,
                "| ticks/s | value | ratio to in-process |\n| --- | ---: | ---: |"
            )?;
            writeln!(
                m,
                "| `fnnpid run --mode lockstep`, long − short run | {:.0} | {} |",
                l.ticks_per_s,
                ratio_text(l.ratio)
            )?;
            writeln!(
                m,
                "| same, whole long run (start-up and flush included) | {:.0} | {} |",
                l.whole_run_ticks_per_s,
                ratio_text(l.whole_run_ratio)
            )?;
            writeln!(
                m,
                "| same, controller's steady rate (1 / median cycle) | {:.0} | {} |",
                l.steady_ticks_per_s,
                ratio_text(l.steady_ratio)
            )?;
            writeln!(
                m,
                "| in-process loop | {:.0} | 1 |",
                l.inprocess_ticks_per_s
            )?;
            writeln!(
                m,
                "\nLogger lost: {}.\n",
                l.log_lost.map_or("not reported".into(), |v| v.to_string())
            )?;
        }
        if let Some(c) = &self.compute {
            writeln!(
                m,
                "### Per-tick compute ({} ticks per law, clock overhead {:.0} ns included)\n",
                c.ticks, c.clock_overhead_ns
            )?;
            writeln!(
                m,
                "| ns | p50 | p99 | max | share of 1 kHz (p50 / p99) | share of 10 kHz (p50 / p99) |\n| --- | ---: | ---: | ---: | ---: | ---: |"
            )?;
            for (k, p) in &c.compute_ns {
                let s = |hz: &str| {
                    c.share_pct
                        .get(k)
                        .and_then(|m| m.get(hz))
                        .map_or("–".into(), |v| format!("{:.3} % / {:.3} %", v[0], v[1]))
                };
                writeln!(
                    m,
                    "| `Controller::step` {k} | {:.0} | {:.0} | {:.0} | {} | {} |",
                    p.p50,
                    p.p99,
                    p.max,
                    s("1000"),
                    s("10000")
                )?;
            }
            let p = &c.plant_step_ns;
            writeln!(
                m,
                "| `Plant::step` | {:.0} | {:.0} | {:.0} | | |\n",
                p.p50, p.p99, p.max
            )?;
        }
        if !self.footprint.is_empty() {
            writeln!(m, "### Footprint\n")?;
            writeln!(m, "| run | process | peak RSS (VmHWM) MiB | RssShmem MiB | Pss_Shmem MiB | CPU s |\n| --- | --- | ---: | ---: | ---: | ---: |")?;
            for (run, procs) in &self.footprint {
                for (name, u) in procs {
                    writeln!(
                        m,
                        "| {run} | {name} | {:.1} | {:.1} | {:.1} | {:.2} |",
                        u.vm_hwm_kb as f64 / 1024.0,
                        u.rss_shmem_kb as f64 / 1024.0,
                        u.pss_shmem_kb as f64 / 1024.0,
                        u.cpu_s
                    )?;
                }
            }
            writeln!(m)?;
        }
        if !self.errors.is_empty() {
            writeln!(m, "### Stages that failed\n")?;
            for (k, e) in &self.errors {
                writeln!(m, "- {k}: {}", e.replace('\n', " "))?;
            }
        }
        Ok(())
    }
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "no"
    }
}

fn compact(v: &Value) -> String {
    match v {
        Value::Null => "–".into(),
        Value::Array(a) if a.is_empty() => "none".into(),
        other => other.to_string().replace('|', "/"),
    }
}

fn num(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// A ratio: "invalid" when it is not finite (an operand was 0 or not finite).
fn ratio_text(v: f64) -> String {
    if v.is_finite() {
        num(v)
    } else {
        "invalid".into()
    }
}

fn row_ratio(m: &mut String, name: &str, r: &Ratios) -> std::fmt::Result {
    writeln!(
        m,
        "| {name} | {} | {} | {} | {} |",
        ratio_text(r.p50),
        ratio_text(r.p99),
        ratio_text(r.p999),
        ratio_text(r.max)
    )
}

fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.1e}")
    }
}

fn row_us(m: &mut String, name: &str, p: &Percentiles) -> std::fmt::Result {
    writeln!(
        m,
        "| {name} | {} | {} | {} | {} |",
        num(p.p50 / 1e3),
        num(p.p99 / 1e3),
        num(p.p999 / 1e3),
        num(p.max / 1e3)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_compare_in_the_right_direction() {
        assert!(target("a", "k", 1.0, Rule::Le(1.3)).met);
        assert!(!target("a", "k", 1.4, Rule::Le(1.3)).met);
        assert!(target("b", "k", 6.0, Rule::Ge(5.0)).met);
        assert!(!target("b", "k", f64::NAN, Rule::Ge(5.0)).met);
        assert!(target("c", "k", 0.0, Rule::Eq(0.0)).met);
        assert!(!target("c", "k", 1.0, Rule::Eq(0.0)).met);
        assert!(!target("c", "k", f64::NAN, Rule::Eq(0.0)).met);
    }

    #[test]
    fn an_invalid_ratio_never_meets_a_target() {
        use super::super::stats::ratio;
        for (a, b) in [
            (0.0, 5.0),
            (5.0, 0.0),
            (f64::NAN, 1.0),
            (f64::INFINITY, 1.0),
        ] {
            let t = target("r", "k", ratio(a, b), Rule::Le(1.2));
            assert!(!t.met, "{a} / {b} met a ≤ target");
            let t = target("r", "k", ratio(a, b), Rule::Ge(0.0));
            assert!(!t.met, "{a} / {b} met a ≥ target");
            let v = serde_json::to_value(&t).unwrap();
            assert!(
                v["value"].is_null(),
                "invalid ratios are null in bench.json"
            );
        }
        assert_eq!(ratio_text(ratio(0.0, 5.0)), "invalid");
        assert_eq!(ratio_text(1.234), "1.23");
    }

    #[test]
    fn numbers_are_short() {
        assert_eq!(num(1234.5), "1234");
        assert_eq!(num(12.34), "12.3");
        assert_eq!(num(1.234), "1.23");
        assert_eq!(num(f64::NAN), "–");
    }
}
