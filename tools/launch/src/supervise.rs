//! `fnnpid run`, steps 3 to 5: start the logger, wait until it is subscribed,
//! start the plant and the controller, watch them, and stop and reap all
//! three (see [`super`] for the order of events).

use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Result;
use indicatif::ProgressBar;

use super::child::{ChildProc, Line};
use super::placement::Placement;
use super::plan::{Plan, RunArgs};
use super::procs::{wait_until_ready, Children, LoggerStart, Spawner, StopTimes, LOGGER_READY};
use super::progress::Progress;
use super::sampler::{self, Sample, Sampler};
use super::Mode;

/// Grace period for a child to stop after SIGTERM.
pub const STOP_GRACE: Duration = Duration::from_secs(5);
/// How long the logger may take to drain after the loop ended.
pub const LOGGER_DRAIN: Duration = Duration::from_secs(10);
/// How long the logger may take to end by itself once the loop stopped
/// without an interrupt (it ends on the last tick, or after its safe-stop
/// grace), before it is told to.
pub const LOGGER_FINISH: Duration =
    Duration::from_millis(shared::process::SAFE_STOP_GRACE_MS + 2500);
/// How long an external plant may take to exit by itself after the controller
/// completed (its last command carries FINAL) before it gets SIGTERM.
pub const PLANT_EXIT: Duration = Duration::from_secs(5);
/// How the children are stopped at the end of a run.
const STOP_TIMES: StopTimes = StopTimes {
    grace: STOP_GRACE,
    logger_finish: LOGGER_FINISH,
    logger_drain: LOGGER_DRAIN,
};

/// How the supervision ended.
pub enum Outcome {
    /// Every child ended well.
    Done,
    /// A child failed: why, with its stderr tail.
    Failed(String),
    /// A stop signal arrived.
    Interrupted,
}

/// Starts, watches and stops the children; `loop_time` receives the time from
/// the plant's start to the end of plant and controller, `sampled` (on a
/// clock) what the machine did meanwhile and the sampling interval (µs),
/// for `misses.csv` ([`super::misses`]).
pub fn supervise(
    args: &RunArgs,
    plan: &Plan,
    loop_time: &mut Option<Duration>,
    sampled: &mut Option<(Vec<Sample>, u64)>,
) -> Result<Outcome> {
    let (tx, rx) = mpsc::channel::<Line>();
    let cpus = shared::affinity::usable_cpus();
    // `--lockstep-placement split`: plant and controller a CPU each, the rest free.
    let split = args.split_cpus(&cpus);
    let place = match split {
        Some(_) => Placement::none(),
        None => Placement::choose(args.mode, &cpus, plan.scenario.runtime.cpu),
    };
    if let Some([a, b]) = split {
        shared::errln!(
            "fnnpid run: lockstep placement split: plant on CPU {a}, controller on CPU {b}"
        );
    }
    if let Some(line) = place.describe() {
        shared::errln!("fnnpid run: {line}");
    }
    let mut spawner = Spawner::new(&plan.scenario_file, &plan.prefix, tx.clone());
    let out_arg = ["--out".to_string(), plan.out.display().to_string()];
    shared::errln!(
        "fnnpid run: {} ({} mode, {} ticks, controller {}), prefix {}, folder {}",
        plan.scenario_file.display(),
        args.mode.as_str(),
        plan.scenario.ticks(),
        plan.kind.name(),
        plan.prefix,
        plan.out.display()
    );
    if plan.plant.external {
        shared::errln!(
            "fnnpid run: plant {} --mode {}",
            plan.plant.exe.display(),
            plan.plant.mode(args.mode).as_str()
        );
    }

    // 1. The logger, and wait until it is subscribed.
    let logger_exe = plan.bin_dir.join("logger");
    let no_mcap = ["--no-mcap".to_string()];
    let logger_extra: &[String] = if args.no_mcap { &no_mcap } else { &[] };
    let logger_args = (logger_extra, args.mode, &out_arg[..]);
    let others = place.others.as_deref();
    let logger = spawner.spawn("logger", &logger_exe, logger_args, others)?;
    let mut kids = Children {
        logger,
        plant: None,
        controller: None,
    };
    let at_once = StopTimes {
        logger_finish: Duration::ZERO,
        ..STOP_TIMES
    };
    let start = wait_until_ready(&mut kids.logger, &rx, LOGGER_READY, |l| {
        show(None, &l, args.verbose)
    });
    match start {
        LoggerStart::Ready => {}
        LoggerStart::Interrupted => {
            kids.stop_all(at_once);
            return Ok(Outcome::Interrupted);
        }
        LoggerStart::Exited(status) => return Ok(Outcome::Failed(kids.logger.failure(status))),
        LoggerStart::TimedOut => {
            kids.stop_all(at_once);
            return Ok(Outcome::Failed(format!(
                "the logger did not get ready within {LOGGER_READY:?}"
            )));
        }
    }

    // 2. Plant and controller (the progress subscription first, so no port
    // joins while the loop runs).
    let progress = Progress::new(plan, args.mode);
    let loop_start = Instant::now();
    // The plant writes no files; it starts once the controller, the logger
    // and `--wait-observers` observers subscribe to its state.
    let p = &plan.plant;
    let subscribers = 2 + usize::from(args.wait_observers);
    let wait = ["--wait-subscribers".to_string(), subscribers.to_string()];
    let pair = place.pair.as_deref();
    let wait = [&wait[..], &args.lockstep_args()[..]].concat();
    let plant_args = (&p.args[..], p.mode(args.mode), &wait[..]);
    let plant_cpu = split.map(|c| [c[0]]);
    let plant_cpus = plant_cpu.as_ref().map(|c| &c[..]).or(pair);
    kids.plant = Some(spawner.spawn(p.name(), &p.exe, plant_args, plant_cpus)?);
    let mut ctrl_args = out_arg.to_vec();
    ctrl_args.extend(["--controller".to_string(), plan.kind.name().to_string()]);
    ctrl_args.extend(args.lockstep_args());
    let ctrl_cpu = split.map(|c| [c[1]]);
    let pair = ctrl_cpu.as_ref().map(|c| &c[..]).or(pair);
    let ctrl_exe = plan.bin_dir.join("controller");
    let ctrl = (&[][..], args.mode, &ctrl_args[..]);
    kids.controller = Some(spawner.spawn("controller", &ctrl_exe, ctrl, pair)?);
    // What the machine does while the loop runs, from this process (never
    // the loop's): joined with the controller's misses.csv at the end.
    let sampler = match (args.mode, kids.controller.as_ref()) {
        (Mode::Lockstep, _) | (_, None) => None,
        (_, Some(c)) => {
            let seconds = plan.scenario.timing.duration_s;
            let every = sampler::interval_for(seconds);
            let capacity = (seconds * 1.2 / every.as_secs_f64()) as usize + 10_000;
            Sampler::start(c.pid(), every, capacity)
        }
    };
    // The launcher pins itself only now: a child the placement leaves free
    // inherits the launcher's CPU set, which is then still every usable CPU.
    if let Some(o) = &place.others {
        // Best effort: an unpinned launcher only competes with the loop.
        let _ = shared::affinity::pin_to(o);
    }

    // 3. Watch.
    let plant_name = plan.plant.name();
    let mut loop_done_at: Option<Instant> = None;
    // When the controller completed, and when the plant, still running then,
    // was told to stop (its exit status is then not held against it).
    let mut controller_done_at: Option<Instant> = None;
    let mut plant_told: Option<Instant> = None;
    let outcome = loop {
        while let Ok(l) = rx.try_recv() {
            show(progress.bar.as_ref(), &l, args.verbose);
        }
        progress.update();
        if shared::signal::stop_requested() {
            break Outcome::Interrupted;
        }
        let mut failed = None;
        for c in kids.all() {
            if let Some(status) = c.poll() {
                if !status.success() && !excused(c.name, plant_told) {
                    failed = Some(c.name);
                }
            }
        }
        if let Some(name) = failed {
            if let Some(c) = kids.all().find(|c| c.name == name) {
                if let Some(status) = c.poll() {
                    c.join_readers();
                    break Outcome::Failed(c.failure(status));
                }
            }
        }
        let controller_ok = kids
            .controller
            .as_mut()
            .and_then(ChildProc::poll)
            .is_some_and(|s| s.success());
        if let Some(plant) = kids.plant.as_mut().filter(|_| controller_ok) {
            if plant.poll().is_none() {
                let since = *controller_done_at.get_or_insert_with(Instant::now);
                match plant_told {
                    None if since.elapsed() > PLANT_EXIT => {
                        note(
                            progress.bar.as_ref(),
                            &format!(
                                "fnnpid run: warning: `{plant_name}` did not exit within {PLANT_EXIT:?} \
                                 of the controller's FINAL command; sending SIGTERM"
                            ),
                        );
                        plant.signal(libc::SIGTERM);
                        plant_told = Some(Instant::now());
                    }
                    Some(t) if t.elapsed() > STOP_GRACE => plant.signal(libc::SIGKILL),
                    _ => {}
                }
            }
        }
        let loop_done = kids.plant.as_mut().is_some_and(|c| c.poll().is_some())
            && kids.controller.as_mut().is_some_and(|c| c.poll().is_some());
        if loop_done && kids.logger.poll().is_some() {
            loop_time.get_or_insert_with(|| loop_start.elapsed());
            break Outcome::Done;
        }
        if loop_done {
            let since = *loop_done_at.get_or_insert_with(|| {
                *loop_time = Some(loop_start.elapsed());
                Instant::now()
            });
            if since.elapsed() > LOGGER_DRAIN {
                // The logger missed the last tick: make it write what it has.
                kids.logger.signal(libc::SIGTERM);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    progress.finish();
    *sampled = sampler.map(|s| {
        let us = s.interval.as_micros() as u64;
        (s.finish(), us)
    });
    // Unless interrupted, the logger ends by itself (last tick, or the
    // controller's safe stop), so its log.json says how the run ended.
    kids.stop_all(match outcome {
        Outcome::Interrupted => at_once,
        _ => STOP_TIMES,
    });
    for c in kids.all() {
        c.join_readers();
    }
    drop(tx);
    while let Ok(l) = rx.try_recv() {
        show(None, &l, args.verbose);
    }
    // A child that failed while being stopped still counts as a failure.
    if let Outcome::Done = outcome {
        for c in kids.all() {
            if let Some(status) = c.poll() {
                if !status.success() && !excused(c.name, plant_told) {
                    return Ok(Outcome::Failed(c.failure(status)));
                }
            }
        }
    }
    Ok(outcome)
}

/// A plant that was still running when the controller had completed and was
/// then told to stop: its exit status is not held against the run.
fn excused(child: &str, plant_told: Option<Instant>) -> bool {
    plant_told.is_some() && (child == "plant" || child == "plant_sim")
}

/// Prints a message of the launcher above the progress bar.
fn note(bar: Option<&ProgressBar>, text: &str) {
    match bar {
        Some(b) if !b.is_hidden() => b.println(text),
        _ => shared::errln!("{text}"),
    }
}

fn show(bar: Option<&ProgressBar>, l: &Line, verbose: bool) {
    if !verbose && !l.stderr {
        return;
    }
    let text = format!("[{}] {}", l.child, l.text);
    match bar {
        Some(b) if !b.is_hidden() => b.println(text),
        _ => shared::errln!("{text}"),
    }
}
