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

mod report;
mod runs;
mod side;

use std::path::Path;

use anyhow::Result;

pub use self::report::{Distributions, JitterReport, JitterRound, JitterSettings, LoadedFloor};
use self::runs::Inputs;
pub use self::runs::LOADED_MARGIN_S;
pub use self::side::lateness_from_hlog;
pub(crate) use self::side::LoopSide;
use super::cyclictest;
use super::looprun::{Base, LoopSettings};
use super::stats::{Percentiles, Ratios};
use hdrhistogram::Histogram;
use runfolder::hist::{percentile_points, Column, CyclicHist};

/// The bench folder's histograms in `cyclictest -h`'s format: the floor
/// (cyclictest by default), the loop (sleep only, request held) and both as
/// two columns, floor first, for cyclictest's plotting scripts.
pub const HIST_FILES: [&str; 3] = ["cyclictest.hist", "loop.hist", "floor-and-loop.hist"];

/// The files of [`HIST_FILES`]: the loop's only when its `timing.hlog`s
/// were read.
fn hist_files(
    ct: &cyclictest::Outcome,
    lp: Option<Histogram<u64>>,
    rounds: u32,
) -> Vec<(String, CyclicHist)> {
    let floor = format!(
        "fnnpid bench: cyclictest, CPU latency request held, {rounds} round(s) merged: {}",
        ct.command
    );
    let lp = lp.map(|h| Column::of_histogram(&h, cyclictest::BUCKETS_US as usize));
    let looped = format!("fnnpid bench: controller release lateness, sleep only, CPU latency request held, {rounds} round(s) merged (timing.hlog)");
    let mut v = vec![(
        HIST_FILES[0].to_string(),
        CyclicHist {
            columns: vec![ct.column.clone()],
            notes: vec![floor.clone()],
        },
    )];
    if let Some(c) = lp {
        v.push((
            HIST_FILES[1].to_string(),
            CyclicHist {
                columns: vec![c.clone()],
                notes: vec![looped.clone()],
            },
        ));
        v.push((
            HIST_FILES[2].to_string(),
            CyclicHist {
                columns: vec![ct.column.clone(), c],
                notes: vec![format!("column 1: {floor}"), format!("column 2: {looped}")],
            },
        ));
    }
    v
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

/// Runs stage 2.
pub fn run(
    base: &Base<'_>,
    cyclictest_exe: &Path,
    s: JitterSettings,
    dir: &Path,
    mut tick: impl FnMut(),
) -> Result<JitterReport> {
    std::fs::create_dir_all(dir)?;
    let inputs = Inputs {
        base,
        cyclictest: cyclictest_exe,
        s: &s,
    };
    let rounds = s.run.rounds.max(1);
    let seconds = s.run.seconds / f64::from(rounds);
    let loops = ((seconds * 1e6) / s.run.interval_us as f64)
        .round()
        .max(1.0) as u64;
    let (mut ct, mut ct_laptop, mut ct_loaded) = (None, None, None);
    let mut loaded_error = None;
    let mut loaded_loop = [0u64; 2];
    let mut sides: [LoopSide; 4] = Default::default();
    let mut ct_rounds = Vec::new();
    for r in 0..rounds {
        let rd = dir.join(format!("round{}", r + 1));
        std::fs::create_dir_all(&rd)?;
        for c in round_order(r) {
            super::procs::check_interrupt()?;
            let (spin, request, side, name) = match c {
                Cond::Cyclictest | Cond::CyclictestLaptop => {
                    let (into, laptop, log) = match c {
                        Cond::CyclictestLaptop => (&mut ct_laptop, true, "cyclictest-laptop.log"),
                        _ => (&mut ct, false, "cyclictest.log"),
                    };
                    let o = inputs.cyclictest(loops, laptop, &rd.join(log))?;
                    if !laptop {
                        ct_rounds.push(o.percentiles());
                    }
                    cyclictest::Outcome::merge_into(into, o);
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
                    match inputs.loaded(cpu, seconds, loops, &rd.join("loaded"), &mut tick) {
                        Ok((o, l)) => {
                            cyclictest::Outcome::merge_into(&mut ct_loaded, o);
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
            let run = inputs.controller(seconds, spin, request, &rd.join(name), &mut tick)?;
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
            controller_cpu: s.loaded_controller_cpu.unwrap_or(s.run.cpu),
            command: o.command.clone(),
            beside: format!(
                "`fnnpid run --mode realtime` (plant_sim, logger, controller pinned to CPU {})",
                s.loaded_controller_cpu.unwrap_or(s.run.cpu)
            ),
            loop_misses: loaded_loop[0],
            loop_ticks: loaded_loop[1],
        }
    });
    let per_round = (0..sides[0].runs.len())
        .filter_map(|r| {
            let ct = ct_rounds.get(r)?;
            let of = |k: usize| {
                let t = &sides[k].runs.get(r)?.files.timing;
                Some(Ratios::of(
                    &Percentiles::from_run(&t.lateness_ns, t.ticks),
                    ct,
                ))
            };
            Some(JitterRound {
                sleep_over_cyclictest: of(0)?,
                spin_over_cyclictest: of(1)?,
            })
        })
        .collect();
    let hist = hist_files(&ct, sides[0].merged(), rounds);
    Ok(JitterReport {
        rounds: per_round,
        hist,
        settings: JitterSettings {
            run: LoopSettings { rounds, ..s.run },
            ..s
        },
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
        rt: sides[0].runs.first().map(|r| r.files.rt.clone()),
        rt_off: sides[2].runs.first().map(|r| r.files.rt.clone()),
        degraded: sides[0].runs.first().map(|r| r.files.degraded.clone()),
        degraded_off: sides[2].runs.first().map(|r| r.files.degraded.clone()),
        distribution: Distributions {
            sleep: sleep_dist,
            spin: spin_dist,
            sleep_off: sleep_off_dist,
            spin_off: spin_off_dist,
            cyclictest: percentile_points(&ct.hist),
            cyclictest_laptop: percentile_points(&ct_laptop.hist),
            cyclictest_loaded: ct_loaded
                .as_ref()
                .map(|o| percentile_points(&o.hist))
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
}
