//! The two lateness tables of `bench.md`: the controller against cyclictest
//! at one interval (stage 2), and the rate sweep beside cyclictest at each
//! rate (stage 3).

use std::fmt::{self, Write as _};

use super::cells::{compact, num, ratio_text, rows_ratio, rows_us, sci};
use crate::jitter::JitterReport;
use crate::rate::{RateReport, CLEAN_CYCLICTEST_FACTOR, CLEAN_MISS_RATIO, PHASES};

/// Wake-up lateness: the controller against cyclictest, with and without the CPU latency request.
pub(super) fn jitter(m: &mut String, j: &JitterReport) -> fmt::Result {
    let s = &j.settings;
    writeln!(
            m,
            "### Wake-up lateness at {} µs, SCHED_FIFO {}, CPU {}, {} s per condition in {} interleaved round(s) (spin {} µs)\n",
            s.run.interval_us, s.run.priority, s.run.cpu, s.run.seconds, s.run.rounds, s.spin_us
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
    rows_us(
        m,
        &[
            ("cyclictest, request (default)", &j.cyclictest_ns),
            ("controller, sleep only, request", &j.sleep_ns),
            ("controller, with spin, request", &j.spin_ns),
            ("cyclictest --laptop, no request", &j.cyclictest_laptop_ns),
            ("controller, sleep only, no request", &j.sleep_off_ns),
            ("controller, with spin, no request", &j.spin_off_ns),
        ],
    )?;
    if let Some(l) = &j.loaded {
        let name = "cyclictest, request, loaded (beside the loop)";
        rows_us(m, &[(name, &l.cyclictest_ns)])?;
    }
    rows_ratio(
        m,
        &[
            (
                "ratio sleep / cyclictest, request",
                &j.sleep_over_cyclictest,
            ),
            ("ratio spin / cyclictest, request", &j.spin_over_cyclictest),
            (
                "ratio sleep / cyclictest --laptop, no request",
                &j.sleep_off_over_cyclictest_laptop,
            ),
            (
                "ratio spin / cyclictest --laptop, no request",
                &j.spin_off_over_cyclictest_laptop,
            ),
            (
                "ratio cyclictest --laptop / default (the request's effect on the floor)",
                &j.cyclictest_laptop_over_cyclictest,
            ),
            (
                "ratio sleep no request / request (its effect on the loop)",
                &j.sleep_off_over_sleep,
            ),
        ],
    )?;
    if let Some(l) = &j.loaded {
        rows_ratio(
            m,
            &[
                ("ratio loaded / unloaded cyclictest", &l.over_unloaded),
                (
                    "ratio sleep, request / loaded cyclictest",
                    &l.sleep_over_loaded,
                ),
            ],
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
    Ok(())
}

/// Rate sweep: each rate beside cyclictest at its interval.
pub(super) fn rate(m: &mut String, r: &RateReport) -> fmt::Result {
    writeln!(
        m,
        "### Rate sweep (realtime, plant + controller + logger, {} s per rate in {} interleaved round(s))\n",
        r.seconds, r.rounds
    )?;
    let phases = r.rows.iter().any(|row| !row.phases_p99_ns.is_empty());
    write!(
        m,
        "| rate | ticks | misses | miss ratio | clean limit | clean | lateness p99 µs | cyclictest p99 µs | ratio p99 | lateness p99.9 µs |"
    )?;
    if phases {
        write!(m, " p99 µs {} |", PHASES.join(" / "))?;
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
            if row.clean() { "yes" } else { "**no**" },
            num(row.lateness_p99_ns / 1e3),
            num(row.cyclictest_p99_ns / 1e3),
            ratio_text(row.lateness_over_cyclictest_p99.unwrap_or(f64::NAN)),
            num(row.lateness_p999_ns / 1e3),
        )?;
        if phases {
            let ph: Vec<String> = PHASES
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
    let causes: Vec<String> = r
        .rows
        .iter()
        .filter_map(|row| {
            let c = row.misses_by_cause.as_ref().filter(|c| c.rows > 0)?;
            Some(format!(
                "{} Hz: {} ({} of {} put down to a cause)",
                row.hz,
                c.text(),
                c.attributed,
                c.rows
            ))
        })
        .collect();
    if !causes.is_empty() {
        writeln!(
            m,
            "\nMisses by cause (`misses.csv` of each run): {}.",
            causes.join("; ")
        )?;
    }
    for row in r.rows.iter().filter(|r| r.error.is_some()) {
        let e = row.error.as_deref().unwrap_or("");
        writeln!(m, "\n{} Hz failed: {}", row.hz, e.replace('\n', " "))?;
    }
    writeln!(
        m,
        "\nEach row pools its rounds: ticks and misses summed, lateness from the runs' merged histograms, \
         each phase's p99 the worst round's. \
         Clean: every round's run completed and the pooled miss ratio ≤ max({CLEAN_MISS_RATIO:e}, {CLEAN_CYCLICTEST_FACTOR} × \
         cyclictest's late-slot share) at that rate; the late-slot share counts the release slots its wake-ups \
         later than one period covered (⌊L / interval⌋ for a wake-up L late) over the slots of its run. \
         Highest rate at which it and every lower rate are clean: {} Hz.\n",
        r.max_clean_hz
    )?;
    Ok(())
}
