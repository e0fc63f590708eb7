//! What a replay reports: each differing torque, the counts, `replay.json`,
//! `replay.csv`, and the lines printed at the end.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use shared::scenario::ControllerKind;

use super::ReplayArgs;
use runfolder::record::TickRecord;

/// One torque that differs from the recording.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Difference {
    /// Tick of the row.
    pub tick: u64,
    /// Joint, 1 or 2.
    pub joint: u8,
    /// Torque recorded (N·m).
    pub recorded: f64,
    /// Torque the controller commanded now (N·m).
    pub replayed: f64,
}

/// `replay.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ReplaySummary {
    /// The recorded run folder.
    pub run: String,
    /// The scenario file the controller ran.
    pub scenario: String,
    /// The control law.
    pub controller: &'static str,
    /// Ticks replayed.
    pub ticks: u64,
    /// Torques compared (2 per tick).
    pub compared: u64,
    /// Torques that differ.
    pub differences: u64,
    /// Ticks with at least one differing torque.
    pub ticks_differing: u64,
    /// First differing tick.
    pub first_difference_tick: Option<u64>,
    /// Largest |replayed − recorded| (N·m).
    pub max_abs_difference: f64,
    /// Tolerance used (0: bit for bit).
    pub tolerance: f64,
    /// Rows whose state is not their own tick's (recorded in realtime mode).
    pub rows_not_lockstep: u64,
    /// How the run was replayed: `controller-lockstep` (the `controller`
    /// process, in lockstep) or `in-process` (the recorded inputs through the
    /// same law and input policy).
    pub engine: &'static str,
    /// Ticks whose decision (step, hold, safe) differs from the recorded one
    /// (in-process replay).
    pub decisions_differing: u64,
    /// The first of those.
    pub first_decision_difference: Option<u64>,
    /// Ticks whose loop delay (telemetry's `delay_measured`, `delay_used`)
    /// differs from the recorded one; rows without a recorded delay (a
    /// folder older than contract v2) are not compared.
    pub delay_differing: u64,
    /// The first of those.
    pub first_delay_difference: Option<u64>,
    /// Replay speed (ticks per wall-clock second).
    pub ticks_per_s: f64,
}

/// Compares one replayed command with its row; `tol` 0 means bit for bit.
pub fn compare(row: &TickRecord, tau: [f64; 2], tol: f64, out: &mut Vec<Difference>) {
    for (j, (&a, &b)) in row.tau.iter().zip(&tau).enumerate() {
        let same = if tol == 0.0 {
            a.to_bits() == b.to_bits()
        } else {
            (a - b).abs() <= tol
        };
        if !same {
            out.push(Difference {
                tick: row.tick,
                joint: j as u8 + 1,
                recorded: a,
                replayed: b,
            });
        }
    }
}

/// What a replay found, whichever engine ran it.
#[derive(Debug, Clone, Default)]
pub struct Replayed {
    /// Ticks replayed.
    pub ticks: u64,
    /// Torques that differ.
    pub diffs: Vec<Difference>,
    /// Ticks with at least one differing torque.
    pub ticks_differing: u64,
    /// Ticks whose decision (step, hold, safe) is not the recorded one
    /// (in-process replay).
    pub decisions_differing: u64,
    /// The first of those.
    pub first_decision_difference: Option<u64>,
    /// Ticks whose loop delay differs from the recorded one ([`Replayed::delay`]).
    pub delay_differing: u64,
    /// The first of those.
    pub first_delay_difference: Option<u64>,
}

impl Replayed {
    /// Compares the loop delay of the tick of `row` as replayed
    /// (`measured`, `used`: telemetry's `delay_measured`, `delay_used`) with
    /// the recorded one, when the row has one.
    pub fn delay(&mut self, row: &TickRecord, measured: u32, used: u32) {
        if !(row.delay_measured.is_finite() && row.delay_used.is_finite()) {
            return;
        }
        if row.delay_measured != f64::from(measured) || row.delay_used != f64::from(used) {
            self.delay_differing += 1;
            self.first_delay_difference.get_or_insert(row.tick);
        }
    }

    /// Compares the command `tau` replayed for `row` ([`compare`]) and counts
    /// the tick if it differs.
    pub fn command(&mut self, row: &TickRecord, tau: [f64; 2], tol: f64) {
        let before = self.diffs.len();
        compare(row, tau, tol, &mut self.diffs);
        if self.diffs.len() > before {
            self.ticks_differing += 1;
        }
    }
}

impl ReplaySummary {
    /// `replay.json` of replay `r` of `args` by `engine` with law `kind`,
    /// `scenario_in` the scenario file it read, `foreign` rows not lockstep,
    /// in `elapsed_s` seconds.
    pub(crate) fn of(
        args: &ReplayArgs,
        scenario_in: &Path,
        kind: ControllerKind,
        engine: &'static str,
        foreign: u64,
        r: &Replayed,
        elapsed_s: f64,
    ) -> Self {
        ReplaySummary {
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
            engine,
            decisions_differing: r.decisions_differing,
            first_decision_difference: r.first_decision_difference,
            delay_differing: r.delay_differing,
            first_delay_difference: r.first_delay_difference,
            ticks_per_s: if elapsed_s > 0.0 {
                r.ticks as f64 / elapsed_s
            } else {
                0.0
            },
        }
    }
}

pub(super) fn write_outputs(
    out: &Path,
    summary: &ReplaySummary,
    diffs: &[Difference],
) -> Result<()> {
    let mut csv = String::from("tick,joint,recorded,replayed,difference\n");
    for d in diffs {
        let _ = writeln!(
            csv,
            "{},{},{:?},{:?},{:?}",
            d.tick,
            d.joint,
            d.recorded,
            d.replayed,
            d.replayed - d.recorded
        );
    }
    let path = out.join("replay.csv");
    std::fs::write(&path, csv).with_context(|| format!("cannot write {}", path.display()))?;
    let path = out.join("replay.json");
    let text = serde_json::to_string_pretty(summary)?;
    std::fs::write(&path, text + "\n").with_context(|| format!("cannot write {}", path.display()))
}

pub(super) fn print_result(s: &ReplaySummary, diffs: &[Difference]) {
    if s.delay_differing > 0 {
        shared::outln!(
            "replay: {} ticks measured or used another loop delay than recorded (delay_measured, delay_used); first at tick {}",
            s.delay_differing,
            s.first_delay_difference.unwrap_or(0)
        );
    }
    if s.decisions_differing > 0 {
        shared::outln!(
            "replay: {} ticks decided otherwise than recorded (step, hold, safe); first at tick {}",
            s.decisions_differing,
            s.first_decision_difference.unwrap_or(0)
        );
    }
    if s.differences == 0 {
        shared::outln!(
            "replay: {} ticks, {} torques compared, no difference ({:.0} ticks/s)",
            s.ticks,
            s.compared,
            s.ticks_per_s
        );
        return;
    }
    shared::outln!(
        "replay: {} ticks, {} of {} torques differ on {} ticks; first at tick {}, largest {:.3e} N·m",
        s.ticks,
        s.differences,
        s.compared,
        s.ticks_differing,
        s.first_difference_tick.unwrap_or(0),
        s.max_abs_difference
    );
    shared::outln!("replay:   tick joint              recorded              replayed");
    for d in diffs.iter().take(10) {
        shared::outln!(
            "replay: {:>6} {:>5} {:>21.15e} {:>21.15e}",
            d.tick,
            d.joint,
            d.recorded,
            d.replayed
        );
    }
    if diffs.len() > 10 {
        shared::outln!("replay:   … {} more in replay.csv", diffs.len() - 10);
    }
}
