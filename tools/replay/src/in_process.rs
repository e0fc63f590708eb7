//! Replay of any run folder in process, tick by tick as the controller's loop
//! ran it: realtime and triggered runs included.
//!
//! What a tick consumed is in the run folder: `telemetry.csv` gives, per
//! controller tick, the tick of the state it used (`state_tick`) and what it
//! did with its input (`flags`: `STALE`, `REJECTED`, `HOLD`, `SAFE`,
//! `SKIPPED`); the `ticks.csv` row of that tick holds that state (the logger
//! joins the row with the state of `state_tick`, the very sample the
//! controller received). The replay feeds the same [`Controller`] the inputs
//! through the same [`InputPolicy`] the loop runs: a fresh state steps the law
//! (the gap since the previous state, and with it the elapsed time the
//! force-error rate is taken over, follows from the state ticks), a stale or
//! rejected tick holds or sends the safe output, a skipped release sends
//! nothing new. Every commanded torque is compared with the recorded one,
//! every decision with the recorded flags, and the loop delay (the state's
//! `applied_age` fed to the law, telemetry's `delay_measured`, `delay_used`
//! recorded in `ticks.csv`) with the recorded one.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use controller::{ControlOutput, Controller, Observation};
use nalgebra::Vector2;
use shared::delay::DelayLog;
use shared::msg::telemetry_flags as tf;
use shared::safety::{self, Decision, InputPolicy};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::{
    bad, complete_state, foreign, write_outputs, BadInput, Difference, ReplayArgs, ReplaySummary,
    Replayed,
};
use runfolder::record::TickRecord;
use runfolder::telemetry::TelemetryRow;

/// One controller tick of `telemetry.csv` ([`runfolder::telemetry`]).
pub type Recorded = TelemetryRow;

/// What the law is fed of the state in `row`, the state of tick `tick`.
pub(crate) fn observation(row: &TickRecord, tick: u64) -> Observation {
    Observation {
        tick,
        t: row.t,
        q: Vector2::new(row.q[0], row.q[1]),
        dq: Vector2::new(row.dq[0], row.dq[1]),
        f_n: row.f_n,
        applied_age: row.applied(),
    }
}

/// The decision the flags of `r` record (none: a skipped release).
fn decision(r: &Recorded) -> Option<Decision> {
    if r.flags & tf::SKIPPED != 0 {
        None
    } else if r.flags & tf::SAFE != 0 {
        Some(Decision::Safe)
    } else if r.flags & tf::HOLD != 0 {
        Some(Decision::Hold)
    } else {
        Some(Decision::Step)
    }
}

/// What the tick of `r` received.
fn input(r: &Recorded) -> safety::Input {
    if r.flags & tf::STALE != 0 {
        safety::Input::Stale
    } else if r.flags & tf::REJECTED != 0 {
        safety::Input::Rejected
    } else {
        safety::Input::Fresh
    }
}

/// Every tick stepped the law on its own state: a lockstep recording, which
/// the `controller` process itself can replay.
pub fn is_lockstep(tel: &[Recorded]) -> bool {
    tel.iter().all(|r| {
        decision(r) == Some(Decision::Step)
            && input(r) == safety::Input::Fresh
            && r.state_tick == r.tick
    })
}

/// Replays `rows` (of `ticks.csv`) with their `tel` (of `telemetry.csv`) through
/// controller `kind` on `scenario`; torques compared bit for bit (`tol` 0) or
/// within `tol`.
pub fn replay(
    scenario: &Scenario,
    kind: ControllerKind,
    rows: &[TickRecord],
    tel: &[Recorded],
    tol: f64,
) -> Result<Replayed, BadInput> {
    if rows.is_empty() {
        return Err(BadInput("ticks.csv has no rows".into()));
    }
    let n = rows.len().min(tel.len());
    let mut ctrl = Controller::new(scenario, kind).map_err(|e| BadInput(e.to_string()))?;
    let mut policy = InputPolicy::<ControlOutput>::new(&scenario.runtime);
    // Telemetry's `delay_measured`, as the loop keeps it.
    let mut delay = DelayLog::new(scenario.controller.delay.declared_periods);
    let mut out = Replayed::default();
    for (i, (row, rec)) in rows.iter().zip(tel).take(n).enumerate() {
        if row.tick != i as u64 || rec.tick != i as u64 {
            return Err(BadInput(format!(
                "row {} holds tick {} in ticks.csv and {} in telemetry.csv (a replay needs every tick from 0; the run has gaps)",
                i + 1,
                row.tick,
                rec.tick
            )));
        }
        let sent = match decision(rec) {
            // A skipped release sent nothing; its telemetry repeats the last command.
            None => policy.held().unwrap_or_else(|| ctrl.safe_output()),
            Some(recorded) => {
                let d = policy.decide(input(rec));
                if d != recorded {
                    out.decisions_differing += 1;
                    out.first_decision_difference.get_or_insert(row.tick);
                }
                let o = match d {
                    Decision::Step => {
                        if !complete_state(row) {
                            return Err(BadInput(format!(
                                "ticks.csv: tick {} stepped on state {} but holds no complete state (its sample was lost by the logger)",
                                row.tick, rec.state_tick
                            )));
                        }
                        let o = ctrl.step(&observation(row, rec.state_tick));
                        delay.step(o.delay.measured, o.delay.declared);
                        policy.stepped(o);
                        o
                    }
                    Decision::Hold => policy.held().unwrap_or_else(|| ctrl.safe_output()),
                    Decision::Safe => policy.safe().unwrap_or_else(|| ctrl.safe_output()),
                    // The loop stopped here and published no telemetry for it.
                    Decision::PlantLost => {
                        out.ticks = i as u64;
                        return Ok(out);
                    }
                };
                policy.sent(o);
                o
            }
        };
        out.command(row, [sent.tau.x, sent.tau.y], tol);
        out.delay(row, delay.last_measured(), sent.delay.used);
    }
    out.ticks = n as u64;
    Ok(out)
}

/// The in-process replay of a recording that is not lockstep-shaped.
pub(super) fn run(
    args: &ReplayArgs,
    scenario: &Scenario,
    scenario_in: &Path,
    rows: &[TickRecord],
    tel: &[Recorded],
) -> Result<(ReplaySummary, Vec<Difference>)> {
    let kind = args.controller.unwrap_or(scenario.controller.kind);
    std::fs::create_dir_all(&args.out)
        .map_err(|e| bad(format!("cannot create --out `{}`: {e}", args.out.display())))?;
    let scenario_file = args.out.join(runfolder::SCENARIO_FILE);
    std::fs::write(&scenario_file, scenario.to_toml())
        .with_context(|| format!("cannot write {}", scenario_file.display()))?;
    let period = scenario.timing.period_s;
    let foreign = rows.iter().filter(|r| foreign(r, period)).count() as u64;
    shared::errln!(
        "replay: {} ticks of `{}` in process ({} law): a recording that is not lockstep, replayed with its recorded inputs",
        rows.len().min(tel.len()),
        args.run.display(),
        kind.name()
    );
    let started = Instant::now();
    let r = replay(scenario, kind, rows, tel, args.tolerance)?;
    let elapsed = started.elapsed().as_secs_f64();
    let summary = ReplaySummary::of(args, scenario_in, kind, "in-process", foreign, &r, elapsed);
    write_outputs(&args.out, &summary, &r.diffs)?;
    Ok((summary, r.diffs))
}
