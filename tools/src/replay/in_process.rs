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
//! nothing new. Every commanded torque is compared with the recorded one, and
//! every decision with the recorded flags.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use controller::{ControlOutput, Controller, Observation};
use nalgebra::Vector2;
use shared::msg::telemetry_flags as tf;
use shared::safety::{self, Decision, InputPolicy};
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::{bad, compare, write_outputs, BadInput, Difference, ReplayArgs, ReplaySummary};
use runfolder::record::TickRecord;

/// One controller tick of `telemetry.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Recorded {
    /// Controller tick.
    pub tick: u64,
    /// Tick of the state the tick used.
    pub state_tick: u64,
    /// Telemetry flags (`shared::msg::telemetry_flags`).
    pub flags: u32,
}

impl Recorded {
    /// The decision the flags record.
    fn decision(&self) -> Option<Decision> {
        if self.flags & tf::SKIPPED != 0 {
            None
        } else if self.flags & tf::SAFE != 0 {
            Some(Decision::Safe)
        } else if self.flags & tf::HOLD != 0 {
            Some(Decision::Hold)
        } else {
            Some(Decision::Step)
        }
    }

    /// What the tick received.
    fn input(&self) -> safety::Input {
        if self.flags & tf::STALE != 0 {
            safety::Input::Stale
        } else if self.flags & tf::REJECTED != 0 {
            safety::Input::Rejected
        } else {
            safety::Input::Fresh
        }
    }
}

/// Reads `tick`, `state_tick` and `flags` of every line of `telemetry.csv`.
pub fn read_telemetry(path: &Path) -> Result<Vec<Recorded>, BadInput> {
    let bad = |m: String| BadInput(format!("{}: {m}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot read: {e}")))?;
    let mut lines = BufReader::new(file).lines();
    let header = lines
        .next()
        .ok_or_else(|| bad("empty file".into()))?
        .map_err(|e| bad(e.to_string()))?;
    let names: Vec<&str> = header.trim_end().split(',').collect();
    let col = |n: &str| {
        names
            .iter()
            .position(|c| *c == n)
            .ok_or_else(|| bad(format!("missing column `{n}`")))
    };
    let (ct, cs, cf) = (col("tick")?, col("state_tick")?, col("flags")?);
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let line = line.map_err(|e| bad(e.to_string()))?;
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.trim_end().split(',').collect();
        let num = |c: usize| -> Result<u64, BadInput> {
            cells.get(c).and_then(|v| v.parse().ok()).ok_or_else(|| {
                bad(format!(
                    "line {}: bad or missing value in column {}",
                    i + 2,
                    c + 1
                ))
            })
        };
        out.push(Recorded {
            tick: num(ct)?,
            state_tick: num(cs)?,
            flags: u32::try_from(num(cf)?).map_err(|_| bad(format!("line {}: flags", i + 2)))?,
        });
    }
    Ok(out)
}

/// Every tick stepped the law on its own state: a lockstep recording, which
/// the `controller` process itself can replay.
pub fn is_lockstep(tel: &[Recorded]) -> bool {
    tel.iter().all(|r| {
        r.decision() == Some(Decision::Step)
            && r.input() == safety::Input::Fresh
            && r.state_tick == r.tick
    })
}

/// What an in-process replay found.
#[derive(Debug, Clone, Default)]
pub struct Replayed {
    /// Ticks replayed.
    pub ticks: u64,
    /// Torques that differ.
    pub diffs: Vec<Difference>,
    /// Ticks with at least one differing torque.
    pub ticks_differing: u64,
    /// Ticks whose decision (step, hold, safe) is not the recorded one.
    pub decisions_differing: u64,
    /// The first of those.
    pub first_decision_difference: Option<u64>,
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
        let sent = match rec.decision() {
            // A skipped release sent nothing; its telemetry repeats the last command.
            None => policy.held().unwrap_or_else(|| ctrl.safe_output()),
            Some(recorded) => {
                let d = policy.decide(rec.input());
                if d != recorded {
                    out.decisions_differing += 1;
                    out.first_decision_difference.get_or_insert(row.tick);
                }
                let o = match d {
                    Decision::Step => {
                        let state = [row.t, row.q[0], row.q[1], row.dq[0], row.dq[1], row.f_n];
                        if !state.iter().all(|v| v.is_finite()) {
                            return Err(BadInput(format!(
                                "ticks.csv: tick {} stepped on state {} but holds no complete state (its sample was lost by the logger)",
                                row.tick, rec.state_tick
                            )));
                        }
                        let o = ctrl.step(&Observation {
                            tick: rec.state_tick,
                            t: row.t,
                            q: Vector2::new(row.q[0], row.q[1]),
                            dq: Vector2::new(row.dq[0], row.dq[1]),
                            f_n: row.f_n,
                        });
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
        let before = out.diffs.len();
        compare(row, [sent.tau.x, sent.tau.y], tol, &mut out.diffs);
        if out.diffs.len() > before {
            out.ticks_differing += 1;
        }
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
    let scenario_file = args.out.join("scenario.toml");
    std::fs::write(&scenario_file, scenario.to_toml())
        .with_context(|| format!("cannot write {}", scenario_file.display()))?;
    let period = scenario.timing.period_s;
    let foreign = rows
        .iter()
        .filter(|r| (r.t - r.tick as f64 * period).abs() > 0.25 * period)
        .count() as u64;
    eprintln!(
        "replay: {} ticks of `{}` in process ({} law): a recording that is not lockstep, replayed with its recorded inputs",
        rows.len().min(tel.len()),
        args.run.display(),
        kind.name()
    );
    let started = Instant::now();
    let r = replay(scenario, kind, rows, tel, args.tolerance)?;
    let elapsed = started.elapsed().as_secs_f64();
    let summary = ReplaySummary {
        run: args.run.display().to_string(),
        scenario: scenario_in.display().to_string(),
        controller: kind.name(),
        ticks: r.ticks,
        compared: 2 * r.ticks,
        differences: r.diffs.len() as u64,
        ticks_differing: r.ticks_differing,
        first_difference_tick: r.diffs.first().map(|d| d.tick),
        max_abs_difference: r
            .diffs
            .iter()
            .map(|d| (d.replayed - d.recorded).abs())
            .fold(0.0, f64::max),
        tolerance: args.tolerance,
        rows_not_lockstep: foreign,
        engine: "in-process",
        decisions_differing: r.decisions_differing,
        first_decision_difference: r.first_decision_difference,
        ticks_per_s: if elapsed > 0.0 {
            r.ticks as f64 / elapsed
        } else {
            0.0
        },
    };
    write_outputs(&args.out, &summary, &r.diffs)?;
    Ok((summary, r.diffs))
}
