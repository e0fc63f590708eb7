//! The logger's logic: join the state, command and telemetry streams by tick
//! into `ticks.csv` rows, write `telemetry.csv`, and account for every tick.
//!
//! The `logger` process (`src/main.rs`) only moves samples from its
//! iceoryx2 subscribers into a [`Logger`]; everything here is plain data and
//! files, so it is unit-tested without shared memory.
//!
//! # Accounting
//!
//! The controller publishes one telemetry sample per controller tick
//! `0 .. scenario.ticks()`. The logger counts a tick as *logged* when its
//! telemetry arrived, and as *lost* otherwise; lost ticks are written as gaps
//! (`first_tick,last_tick,count`) in `gaps.csv` and `log.json`, never silently.
//! `ticks_logged + ticks_lost == ticks` holds for every run, also one stopped
//! early (the ticks after the last one seen are then one final gap).
//!
//! # Ending
//!
//! The logger ends on the telemetry of the last tick ([`EndReason::LastTick`]);
//! on a command flagged `SAFE_STOP` (the controller gave up or was stopped: it
//! publishes nothing after it) once [`shared::process::SAFE_STOP_GRACE_MS`] have passed, to
//! take what is still on its way ([`EndReason::SafeStop`]; when the safety
//! envelope made the controller stop, `log.json` says which limit, where and
//! how much under `envelope`, see [`Logger::check_envelope`]); or on SIGTERM /
//! SIGINT ([`EndReason::Signal`], which wins over a safe stop seen during the
//! grace: whoever stops the logger knows better). [`end_reason`] decides.
//!
//! # Joining
//!
//! A `ticks.csv` row is one telemetry sample (controller tick `k`, which used
//! the state of tick `s = state_tick` and commanded `tau`) joined with the state
//! of tick `s`. The torque comes from the telemetry, which carries the command
//! of that very tick (on a stale tick in realtime several commands answer the
//! same state, so the command stream alone would be ambiguous); the command
//! stream is counted. The row's `applied_age` is the state's (−1 when it
//! reported none), `delay_measured` and `delay_used` the telemetry's. In
//! lockstep `k == s` for every tick, so the rows equal the in-process
//! simulation's. A row is written once its state is there, or once a
//! later state proves it will not come (then the state's values are NaN and the
//! row is counted as incomplete).
//!
//! # Recording
//!
//! With [`Logger::record`] (the process's default; `--no-mcap` turns it
//! off) the same samples also go to `run.mcap`, with `metadata.yaml` beside
//! it ([`recording`], docs/RECORDINGS.md): exactly the samples counted, so
//! its telemetry channel holds `ticks_logged` messages.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use shared::msg::{command_flags, telemetry_flags, JointCommand, PlantState, Telemetry};
use shared::safety::{envelope, Envelope, Reading, Violation};

use runfolder::csv::push_int;
use runfolder::{Decimation, LogFile, RunFolder, RunFolderError, TicksWriter};

mod end;
pub mod recording;
mod store;
#[cfg(test)]
mod tests;

pub use end::{controller_silence_limit, end_reason, EndReason};
use recording::{Recording, RecordingInfo};
pub use runfolder::Gap;
use store::{CsvFile, GapTracker, TickRing};

/// Slots of the join rings (states and commands kept by tick), a power of two.
pub const RING: usize = 1 << 13;
const MASK: u64 = RING as u64 - 1;

/// The columns of `telemetry.csv`, each with its value in a [`Telemetry`]:
/// the header ([`telemetry_header`]) and every row ([`push_telemetry_row`])
/// come from this one list, so they cannot fall out of step.
#[rustfmt::skip]
pub const TELEMETRY_COLUMNS: [(&str, TelemetryField); 13] = [
    ("tick", |t| t.tick.into()),
    ("state_tick", |t| t.state_tick.into()),
    ("lateness_ns", |t| t.lateness_ns.into()),
    ("compute_ns", |t| t.compute_ns.into()),
    ("cycle_ns", |t| t.cycle_ns.into()),
    ("state_age_ns", |t| t.state_age_ns.into()),
    ("misses", |t| t.misses.into()),
    ("stale", |t| t.stale.into()),
    ("rejected", |t| t.rejected.into()),
    ("consecutive_misses", |t| t.consecutive_misses.into()),
    ("flags", |t| t.flags.into()),
    ("delay_measured", |t| t.delay_measured.into()),
    ("delay_used", |t| t.delay_used.into()),
];

/// One column's value in a [`Telemetry`] (every column is an integer).
pub type TelemetryField = fn(&Telemetry) -> i128;

/// The header row of `telemetry.csv` (no line end).
pub fn telemetry_header() -> String {
    TELEMETRY_COLUMNS.map(|(name, _)| name).join(",")
}

/// Appends the row of `t` to `line`, with its line end; allocation-free
/// beyond `line`'s own growth.
pub fn push_telemetry_row(line: &mut String, t: &Telemetry) {
    for (i, (_, value)) in TELEMETRY_COLUMNS.iter().enumerate() {
        if i > 0 {
            line.push(',');
        }
        push_int(line, value(t));
    }
    line.push('\n');
}

/// Why the logger could not write its files.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    /// The run folder or `ticks.csv` could not be written.
    #[error(transparent)]
    Folder(#[from] RunFolderError),
    /// A file of the run folder could not be created or written.
    #[error("cannot write `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// `run.mcap` could not be written.
    #[error("cannot write `{path}`: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: mcap::McapError,
    },
}

/// Joins the three streams of one run and writes the logger's files.
pub struct Logger {
    dir: PathBuf,
    ticks: u64,
    states: TickRing<PlantState>,
    pending: VecDeque<Telemetry>,
    telemetry: GapTracker,
    state_gaps: GapTracker,
    rows_incomplete: u64,
    command_samples: u64,
    out_of_order: u64,
    beyond: u64,
    last_seen: bool,
    safe_stop: Option<u64>,
    ticks_csv: TicksWriter,
    telemetry_csv: CsvFile,
    line: String,
    every: u64,
    envelope: Option<Envelope>,
    violation: Option<Violation>,
    recording: Option<Recording>,
}

impl Logger {
    /// Creates `ticks.csv` and `telemetry.csv` in `dir` for a run of `ticks` ticks.
    pub fn create(dir: &Path, ticks: u64) -> Result<Self, LoggerError> {
        Ok(Self {
            dir: dir.to_path_buf(),
            ticks,
            states: TickRing::new(),
            pending: VecDeque::with_capacity(RING),
            telemetry: GapTracker::default(),
            state_gaps: GapTracker::default(),
            rows_incomplete: 0,
            command_samples: 0,
            out_of_order: 0,
            beyond: 0,
            last_seen: false,
            safe_stop: None,
            ticks_csv: RunFolder::create(dir)?.ticks_writer()?,
            telemetry_csv: CsvFile::create(
                dir.join(runfolder::TELEMETRY_FILE),
                &telemetry_header(),
            )?,
            line: String::with_capacity(1024),
            every: 1,
            envelope: None,
            violation: None,
            recording: None,
        })
    }

    /// Also records the run in `run.mcap` (and `metadata.yaml` at the end),
    /// with `info`'s metadata and attachments.
    pub fn record(&mut self, info: &RecordingInfo) -> Result<(), LoggerError> {
        self.recording = Some(Recording::create(&self.dir, info)?);
        Ok(())
    }

    /// Messages written to `run.mcap` so far on `c` (0 when not recording).
    pub fn recorded(&self, c: recording::Channel) -> u64 {
        self.recording.as_ref().map_or(0, |r| r.count(c))
    }

    /// Replays the safety envelope `e` (the scenario's,
    /// [`Envelope::for_scenario`]) over the rows as they are joined: the
    /// messages say that the controller stopped (`SAFE_STOP`), not why, and
    /// the envelope is a pure function of what each row holds (the state the
    /// law stepped on, the telemetry's `f_ref`, `x_cmd` and `SATURATED`), so
    /// the replay finds the controller's violation, the same limit, tick and
    /// value, and `log.json` names it (`envelope`). Rows of ticks that did
    /// not step the law (`STALE`, `REJECTED`, `SKIPPED`) and rows without
    /// their state are not checked, as the controller checks none of them;
    /// a logger that lost the rows where the limit was broken finds nothing,
    /// and `log.json` then has `end = "safe-stop"` alone (the controller's
    /// outcome, in `timing.json` and `summary.json`, names it still).
    pub fn check_envelope(&mut self, e: Envelope) {
        self.envelope = Some(e);
    }

    /// The first violation of the envelope replayed over the rows, if any.
    pub fn envelope_violation(&self) -> Option<Violation> {
        self.violation
    }

    /// The run comes through a bridge forwarding every `every`-th tick only:
    /// `log.json` then tells the ticks not sent from the ticks lost
    /// ([`Decimation`]). 1 (the default) is every tick.
    pub fn decimated_by(&mut self, every: u64) {
        self.every = every.max(1);
    }

    /// True once the telemetry of the last tick has been seen.
    pub fn saw_last_tick(&self) -> bool {
        self.last_seen
    }

    /// The tick of the controller's safe-stop command, once one was seen.
    pub fn safe_stop_tick(&self) -> Option<u64> {
        self.safe_stop
    }

    /// Ticks logged so far.
    pub fn ticks_logged(&self) -> u64 {
        self.telemetry.seen
    }

    /// Rows waiting for their state.
    pub fn rows_pending(&self) -> usize {
        self.pending.len()
    }

    /// Takes one state sample.
    pub fn on_state(&mut self, s: &PlantState) -> Result<(), LoggerError> {
        if s.tick >= self.ticks {
            self.beyond += 1;
            return Ok(());
        }
        self.state_gaps.see(s.tick);
        self.states.put(s.tick, *s);
        if let Some(r) = self.recording.as_mut() {
            r.state(s)?;
        }
        self.emit(false)
    }

    /// Takes one command sample (counted; the row's torque is the telemetry's;
    /// one flagged `SAFE_STOP` is noted, see [`Logger::safe_stop_tick`]).
    pub fn on_command(&mut self, c: &JointCommand) -> Result<(), LoggerError> {
        if c.flags & command_flags::SAFE_STOP != 0 && self.safe_stop.is_none() {
            self.safe_stop = Some(c.tick);
        }
        if c.tick >= self.ticks {
            self.beyond += 1;
        } else {
            self.command_samples += 1;
            if let Some(r) = self.recording.as_mut() {
                r.command(c)?;
            }
        }
        Ok(())
    }

    /// Takes one telemetry sample: writes its `telemetry.csv` line and queues
    /// its `ticks.csv` row.
    pub fn on_telemetry(&mut self, t: &Telemetry) -> Result<(), LoggerError> {
        if t.tick >= self.ticks {
            self.beyond += 1;
            return Ok(());
        }
        if !self.telemetry.see(t.tick) {
            self.out_of_order += 1;
            return Ok(());
        }
        if t.tick + 1 == self.ticks {
            self.last_seen = true;
        }
        if let Some(r) = self.recording.as_mut() {
            r.telemetry(t)?;
        }
        self.line.clear();
        push_telemetry_row(&mut self.line, t);
        self.telemetry_csv.write(&self.line)?;
        if self.pending.len() >= RING / 2 {
            // Far behind on the join: write the oldest row as it is.
            self.emit_front()?;
        }
        self.pending.push_back(*t);
        self.emit(false)
    }

    /// Writes every queued row whose state is there (or known lost); with
    /// `force`, writes them all.
    fn emit(&mut self, force: bool) -> Result<(), LoggerError> {
        while let Some(t) = self.pending.front() {
            let st = t.state_tick;
            let ready = self.states.get(st).is_some() || self.states.passed(st);
            if !(force || ready) {
                break;
            }
            self.emit_front()?;
        }
        Ok(())
    }

    fn emit_front(&mut self) -> Result<(), LoggerError> {
        let Some(t) = self.pending.pop_front() else {
            return Ok(());
        };
        let state = self.states.get(t.state_tick);
        if state.is_none() {
            self.rows_incomplete += 1;
        }
        let rec = runfolder::join::row(&t, state.as_ref());
        self.ticks_csv.push(&rec)?;
        let not_stepped =
            telemetry_flags::STALE | telemetry_flags::REJECTED | telemetry_flags::SKIPPED;
        if let (Some(e), Some(s), None) = (self.envelope.as_mut(), state, self.violation) {
            if t.flags & not_stepped == 0 {
                self.violation = e.check(&Reading {
                    tick: t.tick,
                    f_n: s.f_n,
                    f_ref: t.f_ref,
                    tracking_error_m: envelope::tracking_error(s.ee, t.x_cmd),
                    saturated: t.flags & telemetry_flags::SATURATED != 0,
                    dq: s.dq,
                });
            }
        }
        Ok(())
    }

    /// Writes the queued rows, `gaps.csv` and `log.json`, flushes everything
    /// and returns what `log.json` holds.
    pub fn finish(mut self, end: EndReason) -> Result<LogFile, LoggerError> {
        self.emit(true)?;
        self.ticks_csv.finish()?;
        self.telemetry_csv.flush()?;
        let last_seen_next = self.telemetry.next;
        self.telemetry.finish(self.ticks);
        self.state_gaps.finish(self.ticks);
        let summary = LogFile {
            ticks: self.ticks,
            ticks_logged: self.telemetry.seen,
            ticks_lost: self.telemetry.lost(),
            gaps: self.telemetry.gaps.clone(),
            rows_incomplete: self.rows_incomplete,
            state_samples: self.state_gaps.seen,
            state_lost: self.state_gaps.lost(),
            command_samples: self.command_samples,
            out_of_order: self.out_of_order,
            beyond_last_tick: self.beyond,
            lost_after_stop: match end {
                EndReason::Signal | EndReason::SafeStop | EndReason::ControllerGone => {
                    self.ticks.saturating_sub(last_seen_next)
                }
                EndReason::LastTick => 0,
            },
            safe_stop_tick: self.safe_stop,
            end,
            envelope: self.violation.map(|v| v.to_string()),
            decimation: (self.every > 1)
                .then(|| Decimation::of(self.every, self.ticks, &self.telemetry.gaps)),
        };
        runfolder::write_gaps(&self.dir.join(runfolder::GAPS_FILE), &summary.gaps)?;
        runfolder::write_json(&self.dir.join(runfolder::LOG_FILE), &summary)?;
        if let Some(r) = self.recording.take() {
            let log = std::fs::read(self.dir.join(runfolder::LOG_FILE)).unwrap_or_default();
            r.finish(
                accounting(&summary),
                &[(runfolder::LOG_FILE, "application/json", &log)],
            )?;
        }
        Ok(summary)
    }
}

/// The `fnnpid.accounting` metadata record of `run.mcap`: `log.json`'s counts.
fn accounting(l: &LogFile) -> std::collections::BTreeMap<String, String> {
    let gaps = l.gaps.len() as u64;
    [
        ("ticks", l.ticks),
        ("ticks_logged", l.ticks_logged),
        ("ticks_lost", l.ticks_lost),
        ("gaps", gaps),
        ("rows_incomplete", l.rows_incomplete),
        ("state_samples", l.state_samples),
        ("state_lost", l.state_lost),
        ("command_samples", l.command_samples),
        ("out_of_order", l.out_of_order),
        ("beyond_last_tick", l.beyond_last_tick),
        ("lost_after_stop", l.lost_after_stop),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .chain([("end".to_string(), l.end.as_str().to_string())])
    .collect()
}
