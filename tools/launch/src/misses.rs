//! Every miss explained: the controller's `misses.csv` (its late ticks and
//! the phase of each that took longest, `controller::misses`) joined by time
//! with what the machine did meanwhile ([`super::sampler`]), each row given
//! a [`Cause`], the file rewritten with the machine's columns, and the count
//! per cause for `summary.json` ([`MissSummary`]).
//!
//! The rules, first match (docs/BENCHMARKS.md, "Reading misses.csv"):
//! a skipped release is an overrun; no sample on both sides of the tick is
//! not sampled; steal time rising on the controller's CPU is steal; a
//! nonvoluntary switch of the controller, or a run-queue wait of at least
//! half the lateness, is preempted; interrupt or softirq time rising on its
//! CPU is interrupts; else the phase blamed when it is not the wake-up
//! (drain, compute, publish); else, the wake-up blamed, timer when the
//! controller stayed on one CPU (nothing else seen there: the timer's
//! interrupt came late), unexplained when it moved. `/proc/stat`'s times count
//! in jiffies (10 ms), so those three are looked for a jiffy either side of
//! the tick.

use std::path::Path;

use controller::misses::{self as cm, MissRow, Phase};
use runfolder::{Cause, MissSummary, MISSES_FILE};

use super::sampler::{Sample, JIFFY_NS};

/// What the machine did around one late tick.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Machine {
    /// The controller's CPU (when it stayed on one).
    pub cpu: Option<u32>,
    /// Steal time of that CPU, a jiffy either side (ns).
    pub steal_ns: u64,
    /// Interrupt time of that CPU, a jiffy either side (ns).
    pub irq_ns: u64,
    /// Softirq time of that CPU, a jiffy either side (ns).
    pub softirq_ns: u64,
    /// The machine's interrupts over the tick.
    pub intr: u64,
    /// The machine's context switches over the tick.
    pub ctxt: u64,
    /// The controller's voluntary switches over the tick.
    pub vcsw: u64,
    /// The controller's nonvoluntary switches over the tick.
    pub nvcsw: u64,
    /// The controller's run-queue wait over the tick (ns).
    pub run_delay_ns: u64,
}

/// The last sample at or before `from` and the first at or after `to`.
fn bracket(samples: &[Sample], from: u64, to: u64) -> Option<(&Sample, &Sample)> {
    let i = samples.partition_point(|s| s.t_ns <= from).checked_sub(1)?;
    let j = samples.partition_point(|s| s.t_ns < to);
    Some((&samples[i], samples.get(j)?))
}

/// The machine around `row` (`None`: the samples do not cover it).
pub fn machine_during(samples: &[Sample], row: &MissRow) -> Option<Machine> {
    let (from, to) = (row.planned_ns, row.end_ns().max(row.planned_ns));
    let (a, b) = bracket(samples, from, to)?;
    let d = |x: u64, y: u64| y.saturating_sub(x);
    let mut m = Machine {
        intr: d(a.intr, b.intr),
        ctxt: d(a.ctxt, b.ctxt),
        vcsw: d(a.vcsw, b.vcsw),
        nvcsw: d(a.nvcsw, b.nvcsw),
        run_delay_ns: d(a.run_delay_ns, b.run_delay_ns),
        ..Machine::default()
    };
    let wide = bracket(
        samples,
        from.saturating_sub(JIFFY_NS),
        to.saturating_add(JIFFY_NS),
    )
    // Near either end of the run: the narrow window's samples.
    .unwrap_or((a, b));
    let (wa, wb) = wide;
    if wa.cpu == wb.cpu {
        m.cpu = Some(wa.cpu);
        m.steal_ns = d(wa.steal, wb.steal) * JIFFY_NS;
        m.irq_ns = d(wa.irq, wb.irq) * JIFFY_NS;
        m.softirq_ns = d(wa.softirq, wb.softirq) * JIFFY_NS;
    }
    Some(m)
}

/// The cause of `row` given the machine around it.
pub fn cause(row: &MissRow, machine: Option<&Machine>) -> Cause {
    if row.skipped {
        return Cause::Overrun;
    }
    let Some(m) = machine else {
        return Cause::NotSampled;
    };
    let late = row.lateness_ns.max(0) as u64;
    if m.steal_ns > 0 {
        Cause::Steal
    } else if m.nvcsw > 0 || m.run_delay_ns.saturating_mul(2) >= late {
        Cause::Preempted
    } else if m.irq_ns + m.softirq_ns > 0 {
        Cause::Interrupts
    } else {
        match row.blamed() {
            Phase::Drain => Cause::Drain,
            Phase::Compute => Cause::Compute,
            Phase::Publish => Cause::Publish,
            // The wake-up: the loop was not waiting to run (checked above),
            // so it became runnable late. Only where its CPU was watched.
            _ if m.cpu.is_some() => Cause::Timer,
            _ => Cause::Unexplained,
        }
    }
}

/// The machine's columns after the controller's in `misses.csv`.
pub const MACHINE_HEADER: &str =
    "cpu,steal_ns,irq_ns,softirq_ns,intr,ctxt,vcsw,nvcsw,run_delay_ns,plant_lateness_ns,cause";

/// The machine's columns of one row (empty where not sampled; the plant
/// reports no lateness of its own: `n/a`).
fn machine_line(m: Option<&Machine>, c: Cause) -> String {
    let cols = m.map_or_else(
        || ",,,,,,,,".to_string(),
        |m| {
            format!(
                "{},{},{},{},{},{},{},{},{}",
                m.cpu.map_or(String::new(), |c| c.to_string()),
                m.steal_ns,
                m.irq_ns,
                m.softirq_ns,
                m.intr,
                m.ctxt,
                m.vcsw,
                m.nvcsw,
                m.run_delay_ns
            )
        },
    );
    format!("{cols},n/a,{}", c.name())
}

/// Explains the controller's `misses.csv` in `dir` with `samples` taken
/// every `interval_us`: rewrites it with the machine's columns and returns
/// the count per cause; `None` when the controller wrote none (lockstep, or
/// a run that ended before its loop).
pub fn explain(
    dir: &Path,
    samples: &[Sample],
    interval_us: u64,
) -> Result<Option<MissSummary>, cm::MissesError> {
    let path = dir.join(MISSES_FILE);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Ok(None);
    };
    let rows = cm::read_rows(&text)?;
    let mut out = format!("{},{MACHINE_HEADER}\n", cm::HEADER);
    let mut causes = Vec::with_capacity(rows.len());
    for r in &rows {
        let m = machine_during(samples, r);
        let c = cause(r, m.as_ref());
        causes.push(c);
        out.push_str(&cm::line(r));
        out.push(',');
        out.push_str(&machine_line(m.as_ref(), c));
        out.push('\n');
    }
    std::fs::write(&path, out)?;
    let mut s = MissSummary::of(causes);
    s.samples = samples.len() as u64;
    s.sample_interval_us = interval_us;
    Ok(Some(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn row(planned_ms: u64, wake: i64, compute: u64) -> MissRow {
        MissRow {
            tick: planned_ms,
            planned_ns: planned_ms * MS,
            wake_ns: wake,
            drain_ns: 1_000,
            compute_ns: compute,
            publish_ns: 500,
            send_ns: 700,
            lateness_ns: wake + 1_500 + compute as i64,
            skipped: false,
        }
    }

    /// One sample a millisecond from 0 to 100 ms, quiet but for `f`.
    fn samples(f: impl Fn(u64, &mut Sample)) -> Vec<Sample> {
        (0..=100)
            .map(|i| {
                let mut s = Sample {
                    t_ns: i * MS,
                    cpu: 1,
                    intr: i * 1000,
                    ctxt: i * 500,
                    vcsw: i,
                    run_delay_ns: i * 10,
                    ..Sample::default()
                };
                f(i, &mut s);
                s
            })
            .collect()
    }

    fn cause_of(r: &MissRow, s: &[Sample]) -> Cause {
        cause(r, machine_during(s, r).as_ref())
    }

    #[test]
    fn a_miss_beside_steal_is_steal() {
        // Steal rises by a jiffy at 45 ms; the miss is at 50 ms.
        let s = samples(|i, s| s.steal = u64::from(i >= 45));
        assert_eq!(cause_of(&row(50, 200_000, 2_000), &s), Cause::Steal);
        // Far from it, on a watched CPU: the timer came late.
        assert_eq!(cause_of(&row(80, 200_000, 2_000), &s), Cause::Timer);
        // The controller moved between CPUs around the tick: unexplained.
        let moved = samples(|i, s| s.cpu = if i >= 79 { 0 } else { 1 });
        assert_eq!(
            cause_of(&row(80, 200_000, 2_000), &moved),
            Cause::Unexplained
        );
    }

    #[test]
    fn preemption_interrupts_and_phases_each_have_their_label() {
        let preempted = samples(|i, s| s.nvcsw = u64::from(i >= 31));
        assert_eq!(
            cause_of(&row(30, 200_000, 2_000), &preempted),
            Cause::Preempted
        );
        let waited = samples(|i, s| s.run_delay_ns = i * 10 + if i >= 31 { 150_000 } else { 0 });
        assert_eq!(
            cause_of(&row(30, 200_000, 2_000), &waited),
            Cause::Preempted
        );
        let irq = samples(|i, s| s.softirq = u64::from(i >= 28));
        assert_eq!(cause_of(&row(30, 200_000, 2_000), &irq), Cause::Interrupts);
        let quiet = samples(|_, _| {});
        assert_eq!(cause_of(&row(30, 5_000, 300_000), &quiet), Cause::Compute);
        let skipped = MissRow {
            skipped: true,
            ..row(30, 0, 0)
        };
        assert_eq!(cause_of(&skipped, &quiet), Cause::Overrun);
        // Before the first sample or after the last: not sampled.
        assert_eq!(cause_of(&row(200, 5_000, 1), &quiet), Cause::NotSampled);
    }

    #[test]
    fn the_machine_over_a_tick_is_the_difference_of_the_samples_around_it() {
        let s = samples(|_, _| {});
        let m = machine_during(&s, &row(30, 1_500_000, 2_000)).unwrap();
        // 30 ms to 31.5 ms: samples 30 and 32.
        assert_eq!((m.intr, m.ctxt, m.vcsw, m.cpu), (2000, 1000, 2, Some(1)));
    }

    #[test]
    fn explain_rewrites_the_file_and_counts_per_cause() {
        let dir = tempfile::tempdir().unwrap();
        let rows = [
            row(50, 200_000, 2_000),
            row(80, 200_000, 2_000),
            row(90, 1_000, 400_000),
        ];
        cm::write_rows(&dir.path().join(MISSES_FILE), &rows).unwrap();
        let s = samples(|i, s| s.steal = u64::from(i >= 45));
        let sum = explain(dir.path(), &s, 1000).unwrap().unwrap();
        assert_eq!(sum.rows, 3);
        assert_eq!(sum.attributed, 3);
        assert_eq!(sum.by_cause[&Cause::Timer], 1);
        assert_eq!(sum.by_cause[&Cause::Steal], 1);
        assert_eq!(sum.by_cause[&Cause::Compute], 1);
        let text = std::fs::read_to_string(dir.path().join(MISSES_FILE)).unwrap();
        assert_eq!(text.lines().count(), 4);
        assert!(text.lines().nth(1).unwrap().ends_with(",n/a,steal"));
        assert_eq!(cm::read_rows(&text).unwrap(), rows);
        assert!(explain(&dir.path().join("none"), &s, 1000)
            .unwrap()
            .is_none());
    }
}
