//! The Markdown page of `bench.md`: the header, the targets table, and the
//! tables of the IPC, lockstep, compute and footprint stages (the two
//! lateness tables are in [`super::lateness`]).

use std::collections::BTreeMap;
use std::fmt::{self, Write as _};

use super::cells::{compact, num, ratio_text, rows_ratio, rows_us, yes};
use super::{BenchReport, Target};
use crate::compute::ComputeReport;
use crate::lockstep::LockstepReport;
use crate::procs::ProcUsage;
use crate::rtt::RttReport;

/// The command, the machine and its real-time settings.
pub(super) fn header(m: &mut String, r: &BenchReport) -> fmt::Result {
    let mc = &r.machine;
    writeln!(m, "Command: `{}`  ", r.command)?;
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
        r.elapsed_s
    )?;
    writeln!(
        m,
        "Real-time: SCHED_FIFO {}, mlockall {}, root {}; controller granted: {}; degraded: {}.\n",
        yes(r.rt_probe.sched_fifo),
        yes(r.rt_probe.mlockall),
        yes(r.rt_probe.root),
        compact(&r.rt_granted),
        compact(&r.degraded)
    )?;
    Ok(())
}

/// The targets, each with its value, rule and verdict.
pub(super) fn targets(m: &mut String, targets: &[Target]) -> fmt::Result {
    writeln!(
        m,
        "| target | measured | rule | met |\n| --- | ---: | --- | --- |"
    )?;
    for t in targets {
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
    Ok(())
}

/// IPC round trip: the loop against bare iceoryx2 and Unix sockets.
pub(super) fn ipc(m: &mut String, i: &RttReport) -> fmt::Result {
    writeln!(
            m,
            "### IPC round trip ({} round trips per ping-pong, {} lockstep ticks; payload {} B out, {} B back)\n",
            i.samples, i.loop_ticks, i.payload_bytes[0], i.payload_bytes[1]
        )?;
    writeln!(
        m,
        "| µs | p50 | p99 | p99.9 | max |\n| --- | ---: | ---: | ---: | ---: |"
    )?;
    rows_us(
        m,
        &[
            (
                "lockstep loop (command → plant step → state)",
                &i.loop_rtt_ns,
            ),
            ("bare iceoryx2 ping-pong, busy-polled", &i.iceoryx2_rtt_ns),
            ("Unix socket ping-pong, blocking", &i.uds_rtt_ns),
            ("Unix socket ping-pong, busy-polled", &i.uds_spin_rtt_ns),
        ],
    )?;
    rows_ratio(
        m,
        &[
            ("ratio loop / iceoryx2", &i.loop_over_iceoryx2),
            ("ratio Unix socket / loop", &i.uds_over_loop),
        ],
    )?;
    writeln!(m, "\nLoop round trip source: {}.", i.loop_rtt_source)?;
    if let Some(t) = &i.plant_turnaround_ns {
        writeln!(
            m,
            "Plant turnaround in the same run (command k taken → state k+1 published): \
             p50 {} µs, p90 {} µs, p99 {} µs, max {} µs ({} ticks).",
            num(t.p50 as f64 / 1e3),
            num(t.p90 as f64 / 1e3),
            num(t.p99 as f64 / 1e3),
            num(t.max as f64 / 1e3),
            t.count
        )?;
    }
    let w = &i.one_way;
    let spread = |s: [f64; 2]| format!("{}–{}", ratio_text(s[0]), ratio_text(s[1]));
    writeln!(
        m,
        "One-way, over bare iceoryx2's (half its round trip), median of {} round(s) \
         (range): state publish → controller receive p50 {} ({}), p99 {} ({}); \
         command publish → plant receive p50 {} ({}), p99 {} ({}); the command's \
         from the stamps less the plant's turnaround (`ipc.one_way.rounds[].command_source`).",
        w.rounds.len(),
        ratio_text(w.state_over_iceoryx2.p50),
        spread(w.state_over_iceoryx2.p50_spread),
        ratio_text(w.state_over_iceoryx2.p99),
        spread(w.state_over_iceoryx2.p99_spread),
        ratio_text(w.command_over_iceoryx2.p50),
        spread(w.command_over_iceoryx2.p50_spread),
        ratio_text(w.command_over_iceoryx2.p99),
        spread(w.command_over_iceoryx2.p99_spread),
    )?;
    writeln!(m)?;
    Ok(())
}

/// Lockstep throughput against the in-process loop.
pub(super) fn lockstep(m: &mut String, l: &LockstepReport) -> fmt::Result {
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
        l.pair.ticks_per_s,
        ratio_text(l.pair.ratio)
    )?;
    writeln!(
        m,
        "| same, whole long run (start-up and flush included) | {:.0} | {} |",
        l.pair.whole_run_ticks_per_s,
        ratio_text(l.pair.whole_run_ratio)
    )?;
    writeln!(
        m,
        "| same, controller's steady rate (1 / median cycle) | {:.0} | {} |",
        l.pair.steady_ticks_per_s,
        ratio_text(l.pair.steady_ratio)
    )?;
    writeln!(
        m,
        "| in-process loop | {:.0} | 1 |",
        l.inprocess_ticks_per_s
    )?;
    if let Some(sp) = &l.split {
        writeln!(
            m,
            "| `--lockstep-placement split --spin-us {}`, long − short run | {:.0} | {} |",
            sp.spin_us,
            sp.pair.ticks_per_s,
            ratio_text(sp.pair.ratio)
        )?;
    }
    if let (Some(cpu), Some(h), Some(bound)) = (l.pair_cpu, &l.handover_rtt_ns, l.one_cpu_bound) {
        writeln!(
            m,
            "| estimated best of a pair on one CPU: in-process tick / (in-process tick + the floor below) | {:.0} | {} |",
            bound * l.inprocess_ticks_per_s,
            ratio_text(bound)
        )?;
        writeln!(
            m,
            "\nFloor: a bare iceoryx2 ping-pong of the loop's payloads on CPU {cpu} (where `fnnpid run` puts the pair), \
             both peers yielding between polls as the loop does: round trip p50 {:.0} ns, p99 {:.0} ns.",
            h.p50, h.p99
        )?;
    }
    if l.rounds.len() > 1 {
        let each = |f: fn(&crate::lockstep::LockstepRound) -> Option<f64>| {
            l.rounds
                .iter()
                .map(|r| f(r).map_or("–".into(), ratio_text))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            m,
            "\nMedian of {} rounds; per round, ratio {}, over the bound {}, split {}.",
            l.rounds.len(),
            each(|r| Some(r.ratio)),
            each(|r| r.ratio_over_bound),
            each(|r| r.split_ratio)
        )?;
    }
    writeln!(
        m,
        "\nLogger lost: {}.\n",
        l.log_lost.map_or("not reported".into(), |v| v.to_string())
    )?;
    Ok(())
}

/// Per-tick compute of each law and of the plant.
pub(super) fn compute(m: &mut String, c: &ComputeReport) -> fmt::Result {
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
    Ok(())
}

/// Peak memory, shared memory and CPU time of every process of every run.
pub(super) fn footprint(
    m: &mut String,
    footprint: &BTreeMap<String, BTreeMap<String, ProcUsage>>,
) -> fmt::Result {
    writeln!(m, "### Footprint\n")?;
    writeln!(m, "| run | process | peak RSS (VmHWM) MiB | RssShmem MiB | Pss_Shmem MiB | CPU s |\n| --- | --- | ---: | ---: | ---: | ---: |")?;
    for (run, procs) in footprint {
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
    Ok(())
}

/// The stages that failed, with why.
pub(super) fn errors(m: &mut String, errors: &BTreeMap<String, String>) -> fmt::Result {
    writeln!(m, "### Stages that failed\n")?;
    for (k, e) in errors {
        writeln!(m, "- {k}: {}", e.replace('\n', " "))?;
    }
    Ok(())
}
