//! Replay: play a recorded run folder's states into the real `controller`
//! process, tick by tick in lockstep, and report where its commands differ
//! from the recorded ones — the regression test to run after changing a gain
//! or the code. A run recorded by the same build replays with no difference.
//!
//! The replay takes the plant's side of the contract on a fresh prefix: it
//! creates the `command` subscriber and the `state` publisher (handshake order),
//! starts `controller --mode lockstep` on the run's `scenario.toml` (or
//! `--scenario`), and for each row `k` of `ticks.csv` publishes a `PlantState`
//! (tick `k`, the row's `t`, `q`, `dq`, end-effector position, `f_n`, the force
//! `f_n·n` along the surface normal, penetration; `ee_vel` is not recorded and
//! is sent as 0 — the controller does not read it; the row's `applied_age`,
//! with `APPLIED_REPORTED`, when it has one), waits for command `k` and
//! compares its torques with the row's `tau1`, `tau2` (bit for bit, or within
//! `--tolerance`), and the loop delay of its telemetry `k` (`delay_measured`,
//! `delay_used`) with the row's, when the row has them.
//!
//! Written into `--out`: `replay.csv` (`tick,joint,recorded,replayed,difference`,
//! one line per differing torque), `replay.json` (counts, first difference,
//! largest difference), `scenario.toml` (what the controller ran) and the
//! controller's `timing.json`/`timing.hlog` under `controller/`.
//!
//! That is the replay of a lockstep recording (every tick stepped on its own
//! state). Any other recording (realtime, triggered, or lockstep with rejected
//! states) is replayed in process ([`in_process`]): the same `Controller` and
//! the same input policy the loop runs, fed what each tick consumed as
//! `telemetry.csv` and `ticks.csv` recorded it, so every command is
//! reproduced exactly too, and each tick's decision (step, hold, safe) is
//! checked against the recorded one. `replay.json` `engine` says which ran.
//!
//! The rows and the telemetry come from `ticks.csv` and `telemetry.csv` or
//! from `run.mcap` (`--from`, [`runfolder::recording::read_run`]): the same
//! rows, the same verdict.
//!
//! Exit codes: 0 no difference, 1 differences found or the replay failed, 2 bad
//! input.

pub mod in_process;
mod outcome;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use shared::clock::now_ns;
use shared::msg::{state_flags, PlantState, Telemetry};
use shared::ports::{Handshake, PlantPorts};
use shared::scenario::ControllerKind;
use shared::services;
use shared::signal::stop_requested;
use shared::{Mode, Scenario};

pub use self::outcome::{compare, Difference, ReplaySummary, Replayed};
use self::outcome::{print_result, write_outputs};
use launch::child::{describe, ChildProc};
use launch::procs::Spawner;
use launch::{cleanup, unique_prefix};
use runfolder::record::TickRecord;
use runfolder::recording::{read_run, Source};
use runfolder::telemetry::TELEMETRY_FILE;
use runfolder::{MCAP_FILE, SCENARIO_FILE};

/// Arguments of `fnnpid replay` (and of the `replay` binary).
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// Recorded run folder (its `scenario.toml` and `ticks.csv`, or `run.mcap`).
    #[arg(long)]
    pub run: PathBuf,
    /// Where the recorded ticks are read from: `csv` (ticks.csv and
    /// telemetry.csv), `mcap` (run.mcap, the same rows), `auto` (ticks.csv if
    /// present, else run.mcap).
    #[arg(long, value_name = "auto|csv|mcap", default_value = "auto")]
    pub from: Source,
    /// Control law, overriding the scenario's `controller.kind`
    /// (none, pid, fuzzy-pid, fnn-pid).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// Folder for `replay.csv`, `replay.json` and the controller's timing (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Scenario the controller runs (default: the run's `scenario.toml`); give
    /// an edited copy to see what a gain change does to the commands.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Largest torque difference (N·m) still counted as equal (default 0: bit for bit).
    #[arg(long, default_value_t = 0.0)]
    pub tolerance: f64,
    /// Service prefix (default: `fnnpid-<pid>-<random>`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// The `controller` binary (default: next to this executable).
    #[arg(long)]
    pub controller_bin: Option<PathBuf>,
    /// Replay in process (the recorded inputs through the law and the input
    /// policy) also a lockstep recording, which otherwise goes through the
    /// `controller` process.
    #[arg(long)]
    pub in_process: bool,
}

/// Receive buffer of the replay's telemetry subscription: it reads telemetry
/// `k` right after command `k`, so a few samples are plenty.
const TELEMETRY_BUFFER: usize = 16;

/// Bad input: exit code 2 ([`launch::exit_on_usage`]).
pub use shared::process::Usage as BadInput;

/// The row holds a complete state (every value a replay feeds is finite; a
/// state the logger lost is NaN).
pub(crate) fn complete_state(r: &TickRecord) -> bool {
    [r.t, r.q[0], r.q[1], r.dq[0], r.dq[1], r.f_n]
        .iter()
        .all(|v| v.is_finite())
}

/// The row holds a state that is not its own tick's (`t ≠ tick·period`, by
/// more than a quarter period): a realtime recording.
pub(crate) fn foreign(r: &TickRecord, period_s: f64) -> bool {
    (r.t - r.tick as f64 * period_s).abs() > 0.25 * period_s
}

/// Checks that the rows are ticks `0, 1, 2, …` with finite states; returns how
/// many rows hold a state that is not their own tick's (`foreign`).
pub fn check_rows(rows: &[TickRecord], period_s: f64) -> Result<u64, BadInput> {
    if rows.is_empty() {
        return Err(BadInput("ticks.csv has no rows".into()));
    }
    for (i, r) in rows.iter().enumerate() {
        if r.tick != i as u64 {
            return Err(BadInput(format!(
                "ticks.csv: row {} holds tick {} (a replay needs every tick from 0; the run has gaps)",
                i + 1,
                r.tick
            )));
        }
        if !complete_state(r) {
            return Err(BadInput(format!(
                "ticks.csv: tick {} has no complete state (NaN: its state sample was lost by the logger)",
                r.tick
            )));
        }
    }
    Ok(rows.iter().filter(|r| foreign(r, period_s)).count() as u64)
}

/// Runs a replay; returns the process exit code.
pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    let done = replay(args).map(|(summary, diffs)| {
        print_result(&summary, &diffs);
        if summary.differences == 0
            && summary.decisions_differing == 0
            && summary.delay_differing == 0
        {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }
    });
    launch::exit_on_usage("replay", done)
}

pub(crate) fn bad(msg: String) -> anyhow::Error {
    BadInput(msg).into()
}

fn state_of(r: &TickRecord, normal: [f64; 2]) -> PlantState {
    let (reported, applied_age) = match r.applied() {
        Some(age) => (state_flags::APPLIED_REPORTED, age),
        None => (0, 0),
    };
    PlantState {
        tick: r.tick,
        stamp_ns: now_ns(),
        t: r.t,
        q: r.q,
        dq: r.dq,
        ee: r.x,
        ee_vel: [0.0; 2],
        force: [r.f_n * normal[0], r.f_n * normal[1]],
        f_n: r.f_n,
        penetration: if r.penetration.is_finite() {
            r.penetration
        } else {
            0.0
        },
        flags: reported,
        applied_age,
    }
}

/// The wait for the controller's answer to one tick.
struct Wait {
    tick: u64,
    end: Instant,
    timeout_ms: u64,
}

impl Wait {
    /// Polls `poll` until it gives the `what` of this tick (samples of other
    /// ticks skipped); every `every` empty polls, fails when the controller
    /// died (`dead` says why), a signal asked to stop, or the time is up.
    fn next<T>(
        &self,
        what: &str,
        every: u32,
        mut poll: impl FnMut() -> Result<Option<(u64, T)>>,
        mut dead: impl FnMut() -> Option<String>,
    ) -> Result<T> {
        let mut polls = 0u32;
        loop {
            if let Some((tick, v)) = poll()? {
                if tick == self.tick {
                    return Ok(v);
                }
                continue;
            }
            polls += 1;
            if polls.is_multiple_of(every) {
                if let Some(why) = dead() {
                    bail!(why);
                }
                if stop_requested() {
                    bail!("stopped by a signal at tick {}", self.tick);
                }
                if Instant::now() >= self.end {
                    bail!(
                        "no {what} for tick {} within {} ms",
                        self.tick,
                        self.timeout_ms
                    );
                }
                std::thread::yield_now();
            }
        }
    }
}

fn replay(args: &ReplayArgs) -> Result<(ReplaySummary, Vec<Difference>)> {
    // 1. Input: the ticks, then the scenario (the run's, else the one
    // attached to its recording).
    let read = read_run(&args.run, args.from).map_err(|e| bad(e.to_string()))?;
    let rows = read.rows;
    let run_scenario_file = args.run.join(SCENARIO_FILE);
    let attached = read.attachments.iter().find(|a| a.name == SCENARIO_FILE);
    let (scenario_in, scenario) = match (&args.scenario, attached) {
        (Some(p), _) => (p.clone(), Scenario::load(p)),
        (None, Some(a)) if !run_scenario_file.is_file() => {
            let from = args.run.join(MCAP_FILE);
            let text = String::from_utf8_lossy(&a.data);
            let origin = format!("{}: {SCENARIO_FILE}", from.display());
            (from, Scenario::parse(&text, &origin))
        }
        (None, _) => (
            run_scenario_file.clone(),
            Scenario::load(&run_scenario_file),
        ),
    };
    let scenario = scenario.map_err(|e| bad(e.to_string()))?;
    let period = scenario.timing.period_s;
    if !(args.tolerance >= 0.0 && args.tolerance.is_finite()) {
        return Err(bad(format!(
            "--tolerance {} must be a finite number >= 0",
            args.tolerance
        )));
    }
    if let Some(tel) = &read.telemetry {
        if args.in_process || !in_process::is_lockstep(tel) {
            return in_process::run(args, &scenario, &scenario_in, &rows, tel);
        }
    } else if args.in_process {
        return Err(bad(format!(
            "{} not found: an in-process replay needs the run's telemetry",
            args.run.join(TELEMETRY_FILE).display()
        )));
    }
    let foreign = check_rows(&rows, period)?;
    let prefix = args.prefix.clone().unwrap_or_else(unique_prefix);
    services::validate_prefix(&prefix).map_err(bad)?;
    let kind = args.controller.unwrap_or(scenario.controller.kind);
    let controller_bin = match &args.controller_bin {
        Some(p) => p.clone(),
        None => std::env::current_exe()
            .context("cannot locate this executable")?
            .with_file_name("controller"),
    };
    if !controller_bin.is_file() {
        return Err(bad(format!(
            "controller binary not found at {} (build the workspace, or pass --controller-bin)",
            controller_bin.display()
        )));
    }
    std::fs::create_dir_all(args.out.join("controller"))
        .map_err(|e| bad(format!("cannot create --out `{}`: {e}", args.out.display())))?;

    // The controller runs as many ticks as were recorded.
    let n = (rows.len() as u64).min(scenario.ticks());
    let mut spec = scenario.spec().clone();
    spec.timing.duration_s = n as f64 * period;
    let run_scenario = Scenario::from_spec(spec, "replay scenario")
        .map_err(|e| bad(format!("cannot shorten the scenario to {n} ticks: {e}")))?;
    if run_scenario.ticks() != n {
        return Err(bad(format!(
            "the scenario cannot be cut to exactly {n} ticks (got {})",
            run_scenario.ticks()
        )));
    }
    let scenario_file = args.out.join(SCENARIO_FILE);
    std::fs::write(&scenario_file, run_scenario.to_toml())
        .with_context(|| format!("cannot write {}", scenario_file.display()))?;
    if foreign > 0 {
        shared::errln!(
            "replay: warning: {foreign} rows hold a state that is not their tick's own (a realtime recording); \
             their commands differ in lockstep by design"
        );
    }

    // 2. Ports (plant side), then the controller.
    let _ = cleanup::remove_dead_nodes();
    let rt = &run_scenario.runtime;
    let ports = PlantPorts::open("replay", &prefix, rt.logger_buffer)?;
    // The controller's telemetry, for its loop delay: subscribed before the
    // handshake, so telemetry 0 is not missed (the service has no history).
    let tel_node = services::node("replay-telemetry")?;
    let tel_service = services::open::<Telemetry>(&tel_node, &prefix, rt.logger_buffer)?;
    let telemetry = services::subscriber(&tel_service, &prefix, TELEMETRY_BUFFER)?;
    let (tx, _rx) = mpsc::channel();
    let mut after = vec![
        "--out".to_string(),
        args.out.join("controller").display().to_string(),
    ];
    if let Some(k) = args.controller {
        after.push("--controller".into());
        after.push(k.name().into());
    }
    let mut child = Spawner::new(&scenario_file, &prefix, tx).spawn(
        "controller",
        &controller_bin,
        (&[], Mode::Lockstep, &after),
        None,
    )?;
    shared::errln!(
        "replay: {} ticks of `{}` into `{}` ({} law) on prefix `{prefix}`",
        n,
        args.run.display(),
        controller_bin.display(),
        kind.name()
    );

    let dead = |c: &mut ChildProc| -> Option<String> {
        c.poll().map(|s| {
            c.join_readers();
            format!(
                "the controller exited ({}) before the replay ended:\n{}",
                describe(s),
                c.stderr_tail()
            )
        })
    };

    // 3. Handshake: the controller's command publisher exists (it subscribed first).
    let mut why = None;
    let handshake = ports.wait_for_controller(1, rt.startup_timeout_ms, || {
        why = dead(&mut child);
        why.is_none()
    })?;
    match handshake {
        Handshake::Ready => {}
        Handshake::Stopped(_) => bail!("stopped by a signal before the controller was ready"),
        Handshake::Abandoned => bail!(why.unwrap_or_default()),
    }

    // 4. Tick by tick.
    let normal = run_scenario.surface.unit_normal();
    let timeout = Duration::from_millis(rt.lockstep_timeout_ms);
    let mut found = Replayed {
        ticks: n,
        ..Replayed::default()
    };
    let started = Instant::now();
    for row in rows.iter().take(n as usize) {
        ports
            .publish(state_of(row, normal))
            .with_context(|| format!("state {}", row.tick))?;
        let wait = Wait {
            tick: row.tick,
            end: Instant::now() + timeout,
            timeout_ms: rt.lockstep_timeout_ms,
        };
        let next_command = || Ok(ports.next_command()?.map(|c| (c.tick, c)));
        let cmd = wait.next("command", 1024, next_command, || dead(&mut child))?;
        found.command(row, cmd.tau, args.tolerance);
        // Telemetry k follows command k at once.
        let next_telemetry = || {
            let t = telemetry
                .receive()
                .map_err(|e| anyhow::anyhow!("telemetry of tick {}: {e:?}", row.tick))?;
            Ok(t.map(|t| (t.tick, *t.payload())))
        };
        let tel = wait.next("telemetry", 1, next_telemetry, || dead(&mut child))?;
        found.delay(row, tel.delay_measured, tel.delay_used);
    }
    let elapsed = started.elapsed().as_secs_f64();

    // 5. The controller ends by itself after the last tick.
    let status = child.wait_or_kill(Duration::from_secs(10));
    child.join_readers();
    if !status.success() {
        bail!(
            "the controller ended with {}:\n{}",
            describe(status),
            child.stderr_tail()
        );
    }
    drop((telemetry, tel_service, ports));
    drop(tel_node);

    let summary = ReplaySummary::of(
        args,
        &scenario_in,
        kind,
        "controller-lockstep",
        foreign,
        &found,
        elapsed,
    );
    write_outputs(&args.out, &summary, &found.diffs)?;
    Ok((summary, found.diffs))
}

#[cfg(test)]
mod tests;
