//! The `logger` process: subscribes to the state, command and telemetry
//! services of one run and writes `ticks.csv`, `telemetry.csv`, `gaps.csv` and
//! `log.json` into the run folder (logic in `logger`).
//!
//! It never slows the loop: its subscriptions have a large buffer with safe
//! overflow, so when it falls behind the oldest samples are overwritten, and the
//! lost ticks show up as gaps. It ends on the telemetry of the last tick; on
//! the controller's safe stop (a command flagged `SAFE_STOP`) after draining
//! for `shared::process::SAFE_STOP_GRACE_MS`, the ticks never run being the final
//! gap (`end = "safe-stop"` in `log.json`); when no telemetry came for
//! `logger::controller_silence_limit` (the scenario's
//! `runtime.lockstep_timeout_ms` plus 1 s) after some had arrived, the
//! controller being killed or hung (`end = "controller-gone"`); or on
//! SIGTERM / SIGINT after draining what is buffered (`end = "signal"`). It
//! exits 0 in all four cases, 2 on bad input, 1 on an error.
//!
//! With `--zenoh ENDPOINT` it logs a run bridged by `fnnpid bridge` instead
//! (`source::Source::Remote`): the same files and the same accounting, ticks the
//! bridge did not send (`--every N`) or lost written as gaps, and the
//! bridge's end-of-run signal (its token withdrawn) ending it like a silent
//! controller (`end = "controller-gone"`) unless the last tick or a safe stop
//! came first.
//!
//! It also writes `run.mcap` and `metadata.yaml` (the run folder as a
//! rosbag2 directory, docs/RECORDINGS.md) unless `--no-mcap` is given.
//!
//! ```text
//! logger --scenario run/scenario.toml --prefix fnnpid-demo --out run [--mode lockstep|realtime|triggered]
//! logger --scenario run/scenario.toml --prefix fnnpid-demo --out run --zenoh tcp/127.0.0.1:7447
//! ```

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use logger::recording::RecordingInfo;
use logger::{end_reason, Logger};
use shared::feed::Feed;
use shared::process::Usage;
use shared::process::SAFE_STOP_GRACE_MS;
use shared::Mode;
use source::Source;

mod source;

/// Writes the run folder of one run from its iceoryx2 services.
#[derive(Debug, Parser)]
#[command(name = "logger", version)]
struct Args {
    /// The run's scenario file and prefix.
    #[command(flatten)]
    run: shared::process::RunArgs,
    /// Run folder to write into (must exist).
    #[arg(long)]
    out: PathBuf,
    /// Mode of the run: `lockstep` sizes the services for a whole run
    /// (`runtime.logger_buffer`), `realtime` / `triggered` (the default) for
    /// runs on a clock (`runtime.realtime_logger_buffer`). Otherwise the logger
    /// works the same in every mode.
    #[arg(long, value_enum)]
    mode: Option<Mode>,
    /// Log a run bridged to Zenoh (`fnnpid bridge`) instead, through the
    /// bridge at ENDPOINT (e.g. `tcp/127.0.0.1:7447`); `--mode` does not apply.
    #[arg(long, value_name = "ENDPOINT", conflicts_with = "mode")]
    zenoh: Option<String>,
    /// Do not write `run.mcap` and `metadata.yaml` (the CSV files only).
    #[arg(long)]
    no_mcap: bool,
}

/// Sleep between passes that found nothing.
const IDLE: Duration = Duration::from_micros(500);

/// The `fnnpid.run` metadata and the attachments of `run.mcap`: the
/// scenario file as given, the run's names and the real-time settings the
/// scenario asks for (what the controller was granted is its `timing.json`
/// `rt`, written after the logger's last sample: not known here).
fn recording_info(args: &Args, scenario: &shared::Scenario) -> Result<RecordingInfo> {
    let text = std::fs::read(&args.run.scenario)
        .with_context(|| format!("reading `{}`", args.run.scenario.display()))?;
    let mut info = RecordingInfo::new();
    let rt = &scenario.runtime;
    let mode = match (&args.zenoh, args.mode) {
        (Some(_), _) => "bridged".to_string(),
        (None, Some(m)) => m.as_str().to_string(),
        (None, None) => "realtime or triggered".to_string(),
    };
    for (k, v) in [
        ("scenario", scenario.name.clone()),
        ("prefix", args.run.prefix.clone()),
        ("mode", mode),
        ("ticks", scenario.ticks().to_string()),
        ("rt_requested_priority", rt.priority.to_string()),
        (
            "rt_requested_cpu",
            rt.cpu.map_or("none".into(), |c| c.to_string()),
        ),
        ("rt_requested_lock_memory", rt.lock_memory.to_string()),
        ("rt_requested_spin_ns", rt.spin_ns.to_string()),
        (
            "rt_granted",
            "see timing.json `rt` / summary.json `rt`".to_string(),
        ),
    ] {
        info.metadata.insert(k.to_string(), v);
    }
    info.attachments.push((
        "scenario.toml".to_string(),
        "application/toml".to_string(),
        text,
    ));
    Ok(info)
}

/// Bad input (prefix, scenario, run folder) is a [`Usage`] error: exit code 2,
/// nothing subscribed.
fn main() -> ExitCode {
    shared::process::main::<Args>("logger", &shared::signal::TERMINAL_STOP_SIGNALS, |a| {
        run(a).map(|()| ExitCode::SUCCESS)
    })
}

fn run(args: &Args) -> Result<()> {
    let scenario = args.run.load()?;
    if !args.out.is_dir() {
        return Err(Usage(format!(
            "run folder `{}` does not exist",
            args.out.display()
        ))
        .into());
    }
    let ticks = scenario.ticks();
    let mut log = Logger::create(&args.out, ticks).map_err(|e| Usage(e.to_string()))?;
    // The messages say that the controller safe-stopped, not why: the
    // logger replays the scenario's envelope to name the limit in log.json.
    log.check_envelope(shared::safety::Envelope::for_scenario(&scenario));
    if !args.no_mcap {
        log.record(&recording_info(args, &scenario)?)
            .context("creating run.mcap")?;
    }

    let mut source = match &args.zenoh {
        Some(endpoint) => {
            let feed = bridge::ZenohFeed::new(std::slice::from_ref(endpoint), &args.run.prefix)
                .map_err(|e| match e.is_input() {
                    true => anyhow::Error::from(Usage(e.to_string())),
                    false => e.into(),
                })?;
            shared::outln!(
                "logger: ready: prefix {} ticks {ticks} via {}",
                args.run.prefix,
                feed.describe()
            );
            Source::Remote(feed)
        }
        None => {
            // The services' size depends on the mode. Existing services are
            // taken as they are; missing ones are created for `--mode`
            // (default: on a clock).
            let lockstep = args.mode == Some(Mode::Lockstep);
            let ipc = source::Ipc::open(
                &args.run.prefix,
                scenario.runtime.logger_buffer_for(lockstep),
            )?;
            shared::outln!(
                "logger: ready: prefix {} ticks {ticks} buffer {}",
                args.run.prefix,
                ipc.buffer()
            );
            Source::Ipc(ipc)
        }
    };

    let mut safe_stop_seen: Option<Instant> = None;
    // A killed or hung controller says nothing: once telemetry has arrived,
    // this long without any ends the run (a live one ends by itself sooner).
    let silence_limit = logger::controller_silence_limit(scenario.runtime.lockstep_timeout_ms);
    let mut last_telemetry: Option<Instant> = None;
    let end = loop {
        let (n, tele) = source.pass(&mut log)?;
        if tele > 0 {
            last_telemetry = Some(Instant::now());
        }
        let silent = last_telemetry.is_some_and(|t| t.elapsed() >= silence_limit);
        if silent && log.safe_stop_tick().is_none() {
            shared::outln!(
                "logger: no telemetry for {} ms: the controller is gone (killed or hung)",
                silence_limit.as_millis()
            );
        }
        if let (Some(tick), None) = (log.safe_stop_tick(), safe_stop_seen) {
            shared::outln!(
                "logger: the controller safe-stopped after tick {tick}; draining for {SAFE_STOP_GRACE_MS} ms"
            );
            safe_stop_seen = Some(Instant::now());
        }
        let safe_stop_for = safe_stop_seen.map(|t| t.elapsed());
        // A bridged run whose bridge withdrew its token has nothing more to
        // send: as a silent controller, unless a rule above ends it first.
        let gone = silent || source.ended();
        if let Some(end) = end_reason(
            log.saw_last_tick(),
            shared::signal::stop_requested(),
            safe_stop_for,
            gone,
        ) {
            break end;
        }
        if n == 0 {
            std::thread::sleep(IDLE);
        }
    };
    // Drain what is still buffered (the last state and command, or everything
    // that arrived before the stop request), until nothing has come for the
    // source's settle time.
    let grace = source.settle_time();
    let mut quiet_since = Instant::now();
    loop {
        if source.pass(&mut log)?.0 > 0 {
            quiet_since = Instant::now();
        } else if quiet_since.elapsed() >= grace {
            break;
        } else {
            std::thread::sleep(IDLE);
        }
    }
    log.decimated_by(source.every());
    let summary = log.finish(end).context("writing the run folder")?;
    if let Some(e) = &summary.envelope {
        shared::outln!("logger: the controller safe-stopped on the {e}");
    }
    shared::outln!(
        "logger: {} ticks logged, {} lost in {} gaps, {} incomplete rows (end: {})",
        summary.ticks_logged,
        summary.ticks_lost,
        summary.gaps.len(),
        summary.rows_incomplete,
        summary.end.as_str()
    );
    Ok(())
}
