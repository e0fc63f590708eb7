//! `fnnpid soak`: a long realtime run at 1 kHz with periodic logger restarts,
//! checked at the end for lost accounting and for resource growth.
//!
//! The soak starts `plant_sim`, `controller` and a first `logger` (the same
//! binaries `fnnpid run` starts, found next to this executable) under a fresh
//! prefix, and every `--logger-restart-every` stops the logger (SIGTERM: it
//! drains and writes its files) and starts a new one into the next segment
//! folder `OUT/logger-NNN`. At the end it checks:
//!
//! * the controller ran every tick of the scenario and ended normally;
//! * every tick is accounted for: each segment's `ticks_logged + ticks_lost`
//!   equals the ticks, its `ticks.csv` has one row per logged tick, no tick is
//!   logged by two segments, and the ticks logged by some segment plus the
//!   ticks no segment logged (lost across restarts) equal the ticks;
//! * no resource grew: resident memory, open files and shared-memory mappings
//!   of the plant and the controller, sampled from `/proc` two seconds into
//!   the run and one second before its end; and no iceoryx2 node of any of
//!   the soak's processes is left once they have exited.
//!
//! The verdict and every figure go to `OUT/soak.json`; exit code 0 when every
//! check holds, 1 when one fails, 2 for bad arguments.

mod account;
mod prepare;
mod procs;
mod report;
mod resources;

use std::collections::HashSet;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};

use crate::child::{describe, ChildProc};
use crate::procs::{stop_logger, Children, Spawner, StopTimes};
use crate::{cleanup, unique_prefix};
use account::{account_segment, nodes_of};
use prepare::prepare;
use procs::{first_failure, segment_dir, Procs};
use report::print_report;
pub use report::{Segment, SoakReport};
pub use resources::{Resources, RSS_SLACK_KB};
pub use shared::clock::parse_duration;

/// No logger restart this close to the end of the run (a restart every R
/// otherwise: at 20 s and R = 10 s, one at 10 s).
pub const LAST_RESTART_MARGIN: Duration = Duration::from_secs(2);

/// How long a stopped logger may take to drain and write.
const LOGGER_DRAIN: Duration = Duration::from_secs(20);
/// How long the plant and the controller may take to stop after SIGTERM.
const STOP_GRACE: Duration = Duration::from_secs(10);

/// Arguments of `fnnpid soak`.
#[derive(Debug, Clone, clap::Args)]
pub struct SoakArgs {
    /// How long the realtime run lasts: `90`, `90s`, `10m`, `1h`.
    #[arg(long, value_parser = parse_duration, default_value = "60s")]
    pub duration: Duration,
    /// Stop the logger and start a new one this often (0: never).
    #[arg(long, value_parser = parse_duration, default_value = "10s")]
    pub logger_restart_every: Duration,
    /// Folder for the soak's files (created; must be empty or an earlier soak's).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the soak; prints and writes the report. Exit code 0, 1 or 2.
pub fn run(args: &SoakArgs) -> Result<ExitCode> {
    let done = soak(args).map(|r| {
        print_report(&r, &args.out);
        if r.passed {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        }
    });
    crate::exit_on_usage("fnnpid soak", done)
}

/// Runs the soak and returns its report (also written to `OUT/soak.json`).
pub fn soak(args: &SoakArgs) -> Result<SoakReport> {
    let (scenario, scenario_file, bins) = prepare(args)?;
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    shared::namespace::namespace()?;
    if let Err(e) = cleanup::remove_dead_nodes() {
        shared::errln!("fnnpid soak: warning: {e}");
    }
    let ticks = scenario.ticks();
    let (tx, rx) = mpsc::channel();
    let prefix = unique_prefix();
    let mut procs = Procs {
        bins,
        spawner: Spawner::new(&scenario_file, &prefix, tx),
        rx,
    };
    let out = args.out.clone();
    let ctrl_dir = out.join("controller");
    std::fs::create_dir_all(&ctrl_dir)?;
    let began = Instant::now();
    let run_len = Duration::from_millis(ticks);
    let planned = planned_restarts(run_len, args.logger_restart_every);
    shared::errln!(
        "fnnpid soak: {} s realtime at 1 kHz, logger restart every {:?} ({planned} restarts), prefix {}, folder {}",
        ticks / 1000,
        args.logger_restart_every,
        prefix,
        out.display()
    );
    if planned == 0 && !args.logger_restart_every.is_zero() {
        shared::errln!(
            "fnnpid soak: note: no logger restart falls in this run (none in its last {:?}): \
             restarts are not exercised; give --logger-restart-every below {:?}, or a longer \
             --duration",
            LAST_RESTART_MARGIN,
            run_len.saturating_sub(LAST_RESTART_MARGIN)
        );
    }

    let mut seg_dirs = vec![segment_dir(&out, 0)];
    let mut logger = procs.logger(&seg_dirs[0])?;
    let mut plant = procs.spawn("plant_sim", &["--wait-subscribers".into(), "2".into()])?;
    let mut controller = procs.spawn(
        "controller",
        &["--out".into(), ctrl_dir.display().to_string()],
    )?;
    let loop_start = Instant::now();
    let mut exits = Vec::new();
    let mut failures = Vec::new();
    let (mut first, mut last) = (None, None);
    let mut next_restart = loop_start + args.logger_restart_every;
    let mut restarts = 0u64;
    let mut interrupted = false;
    loop {
        procs.drain_lines();
        if shared::signal::stop_requested() {
            interrupted = true;
            failures.push("interrupted".to_string());
            break;
        }
        let el = loop_start.elapsed();
        let sample = || {
            (
                Resources::sample(plant.pid()).unwrap_or_default(),
                Resources::sample(controller.pid()).unwrap_or_default(),
            )
        };
        if first.is_none() && el >= Duration::from_secs(2) {
            first = Some(sample());
        }
        if el + Duration::from_secs(1) <= run_len {
            last = Some(sample());
        }
        if controller.poll().is_some() && plant.poll().is_some() {
            break;
        }
        if let Some(f) = first_failure([("controller", &mut controller), ("plant", &mut plant)]) {
            failures.push(f);
            break;
        }
        // Every R, as the command line says, but none in the run's last
        // LAST_RESTART_MARGIN: a logger started then would have next to
        // nothing left to log.
        let restart_due = !args.logger_restart_every.is_zero()
            && Instant::now() >= next_restart
            && restart_allowed(el, run_len);
        if restart_due {
            let s = stop_logger(&mut logger, Duration::ZERO, LOGGER_DRAIN);
            logger.join_readers();
            exits.push(describe(s));
            let dir = segment_dir(&out, seg_dirs.len());
            seg_dirs.push(dir.clone());
            logger = procs.logger(&dir)?;
            restarts += 1;
            next_restart += args.logger_restart_every;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    // The loop is over (or failed): stop what runs, drain the logger, reap all.
    procs.drain_lines();
    let mut kids = Children {
        logger,
        plant: Some(plant),
        controller: Some(controller),
    };
    let logger_exit = kids.stop_all(StopTimes {
        grace: STOP_GRACE,
        logger_finish: if interrupted {
            Duration::ZERO
        } else {
            LOGGER_DRAIN
        },
        logger_drain: LOGGER_DRAIN,
    });
    exits.push(describe(logger_exit));
    for c in kids.all() {
        c.join_readers();
    }
    for (name, c) in [
        ("controller", kids.controller.as_mut()),
        ("plant", kids.plant.as_mut()),
    ] {
        if let Some(s) = c.and_then(ChildProc::poll).filter(|s| !s.success()) {
            let f = format!("{name} ended with {}", describe(s));
            if !failures.iter().any(|x| x.starts_with(name)) {
                failures.push(f);
            }
        }
    }

    // Accounting.
    let t = match runfolder::read_timing(&ctrl_dir) {
        Ok(t) => t.map(|t| t.timing),
        Err(e) => {
            failures.push(format!("{e}"));
            None
        }
    };
    let controller_ticks = t.as_ref().map_or(0, |t| t.ticks);
    if controller_ticks != ticks {
        failures.push(format!(
            "the controller ran {controller_ticks} of {ticks} ticks"
        ));
    }
    let mut covered = vec![0u8; ticks as usize];
    let mut segments = Vec::new();
    for (i, dir) in seg_dirs.iter().enumerate() {
        let exit = exits.get(i).cloned().unwrap_or_default();
        match account_segment(dir, ticks, &mut covered) {
            Ok((logged, lost)) => segments.push(Segment {
                dir: dir.clone(),
                exit: exit.clone(),
                ticks_logged: logged,
                ticks_lost: lost,
            }),
            Err(e) => failures.push(format!("{}: {e:#}", dir.display())),
        }
        if exit != "exit code 0" {
            failures.push(format!("logger segment {i} ended with {exit}"));
        }
    }
    let ticks_logged = covered.iter().filter(|&&c| c > 0).count() as u64;
    let ticks_logged_twice = covered.iter().filter(|&&c| c > 1).count() as u64;
    let ticks_lost = ticks - ticks_logged;
    if ticks_logged_twice > 0 {
        failures.push(format!("{ticks_logged_twice} ticks logged by two segments"));
    }

    // Resources.
    let (p0, c0) = first.unwrap_or_default();
    let (p1, c1) = last.unwrap_or_default();
    if first.is_none() || last.is_none() {
        failures.push("resources were not sampled".into());
    }
    failures.extend(p0.growth(&p1, "plant"));
    failures.extend(c0.growth(&c1, "controller"));
    let pids: HashSet<u32> = procs.spawner.pids().iter().map(|p| *p as u32).collect();
    let nodes_left = nodes_of(&pids);
    if nodes_left > 0 {
        failures.push(format!(
            "{nodes_left} iceoryx2 node(s) of the soak's processes left"
        ));
    }

    let report = SoakReport {
        passed: failures.is_empty(),
        failures,
        duration_s: args.duration.as_secs_f64(),
        wall_s: began.elapsed().as_secs_f64(),
        ticks,
        controller_ticks,
        misses: t.as_ref().map_or(0, |t| t.misses),
        max_consecutive_misses: t
            .as_ref()
            .map_or(0, |t| u64::from(t.max_consecutive_misses)),
        lateness_ns: t.map(|t| t.lateness_ns),
        segments,
        logger_restarts: restarts,
        ticks_logged,
        ticks_lost,
        ticks_logged_twice,
        plant: [p0, p1],
        controller: [c0, c1],
        nodes_left,
    };
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(out.join("soak.json"), json + "\n").context("writing soak.json")?;
    Ok(report)
}

/// True when a logger restart at `el` into a run of `run_len` is made:
/// more than [`LAST_RESTART_MARGIN`] of the run is left.
fn restart_allowed(el: Duration, run_len: Duration) -> bool {
    el + LAST_RESTART_MARGIN < run_len
}

/// How many logger restarts a run of `run_len` has with one every `every`:
/// at `every`, `2·every`, … while more than [`LAST_RESTART_MARGIN`] of the
/// run is left (0 when `every` is 0).
pub fn planned_restarts(run_len: Duration, every: Duration) -> u64 {
    if every.is_zero() {
        return 0;
    }
    let mut n = 0;
    let mut at = every;
    while restart_allowed(at, run_len) {
        n += 1;
        at += every;
    }
    n
}

#[cfg(test)]
mod tests;
