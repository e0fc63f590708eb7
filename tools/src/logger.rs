//! The logger's logic: join the state, command and telemetry streams by tick
//! into `ticks.csv` rows, write `telemetry.csv`, and account for every tick.
//!
//! The `logger` process (`src/bin/logger.rs`) only moves samples from its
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
//! publishes nothing after it) once [`SAFE_STOP_GRACE_MS`] have passed, to
//! take what is still on its way ([`EndReason::SafeStop`]); or on SIGTERM /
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
//! stream is counted. In lockstep `k == s` for every tick, so the rows equal the
//! in-process simulation's. A row is written once its state is there, or once a
//! later state proves it will not come (then the state's values are NaN and the
//! row is counted as incomplete).

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;
use shared::msg::{command_flags, JointCommand, PlantState, Telemetry};

use crate::record::TickRecord;
use crate::runfolder::{RunFolder, RunFolderError, TicksWriter};

/// Slots of the join rings (states and commands kept by tick), a power of two.
pub const RING: usize = 1 << 13;
const MASK: u64 = RING as u64 - 1;

/// How long the logger keeps draining after it saw the controller's safe stop
/// before it writes its files and exits (ms).
pub const SAFE_STOP_GRACE_MS: u64 = 500;

/// Columns of `telemetry.csv`.
pub const TELEMETRY_COLUMNS: &str = "tick,state_tick,lateness_ns,compute_ns,cycle_ns,state_age_ns,misses,stale,rejected,consecutive_misses,flags";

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
}

/// A run of consecutive ticks whose telemetry never reached the logger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Gap {
    /// First lost tick.
    pub first_tick: u64,
    /// Last lost tick (inclusive).
    pub last_tick: u64,
    /// Number of ticks lost: `last_tick - first_tick + 1`.
    pub count: u64,
}

/// How the logger's run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// It saw the telemetry of the last tick.
    LastTick,
    /// It was asked to stop (SIGTERM / SIGINT) before that.
    Signal,
    /// The controller ended early with a safe stop (a command flagged
    /// `SAFE_STOP`); the ticks it never ran are the final gap.
    SafeStop,
    /// The controller went silent before its last tick (killed, or hung):
    /// no telemetry for [`controller_silence_limit`] after some had arrived.
    ControllerGone,
}

/// How long the logger waits for more telemetry, once some arrived, before it
/// ends with [`EndReason::ControllerGone`]: the scenario's
/// `runtime.lockstep_timeout_ms` (after which a live controller would have
/// ended by itself) plus one second.
pub fn controller_silence_limit(lockstep_timeout_ms: u64) -> std::time::Duration {
    std::time::Duration::from_millis(lockstep_timeout_ms.saturating_add(1_000))
}

/// How the logger's run ends now, if it does: `last_tick` (the last tick's
/// telemetry was seen), `signal` (a stop was requested), `safe_stop_for` (how
/// long ago the controller's safe stop was seen), `controller_silent` (no
/// telemetry for [`controller_silence_limit`] after some arrived). `None`: go on.
pub fn end_reason(
    last_tick: bool,
    signal: bool,
    safe_stop_for: Option<std::time::Duration>,
    controller_silent: bool,
) -> Option<EndReason> {
    let grace = std::time::Duration::from_millis(SAFE_STOP_GRACE_MS);
    if last_tick {
        Some(EndReason::LastTick)
    } else if signal {
        Some(EndReason::Signal)
    } else if safe_stop_for.is_some_and(|d| d >= grace) {
        Some(EndReason::SafeStop)
    } else if controller_silent {
        Some(EndReason::ControllerGone)
    } else {
        None
    }
}

/// The content of `log.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LogSummary {
    /// Ticks of the scenario.
    pub ticks: u64,
    /// Ticks whose telemetry was received (rows of `ticks.csv`).
    pub ticks_logged: u64,
    /// Ticks lost (sum of the gaps' counts).
    pub ticks_lost: u64,
    /// The lost runs of ticks.
    pub gaps: Vec<Gap>,
    /// Rows written without their state (NaN in its place).
    pub rows_incomplete: u64,
    /// State samples received.
    pub state_samples: u64,
    /// State samples lost (gaps in the plant's tick numbers).
    pub state_lost: u64,
    /// Command samples received.
    pub command_samples: u64,
    /// Telemetry samples that repeated or went back in tick (ignored).
    pub out_of_order: u64,
    /// Samples with a tick at or beyond `ticks` (ignored).
    pub beyond_last_tick: u64,
    /// Of `ticks_lost`, the ticks after the last one seen when the logger was
    /// stopped early or the controller safe-stopped (most were never run).
    pub lost_after_stop: u64,
    /// Tick of the controller's command flagged `SAFE_STOP` (its last), if one
    /// was seen.
    pub safe_stop_tick: Option<u64>,
    /// How the run ended.
    pub end: EndReason,
}

/// Counts ticks seen in increasing order and records the ticks skipped.
#[derive(Debug, Default)]
struct GapTracker {
    next: u64,
    seen: u64,
    gaps: Vec<Gap>,
}

impl GapTracker {
    /// Notes `tick`; false if it is not newer than the last one seen.
    fn see(&mut self, tick: u64) -> bool {
        if tick < self.next {
            return false;
        }
        if tick > self.next {
            self.gaps.push(Gap {
                first_tick: self.next,
                last_tick: tick - 1,
                count: tick - self.next,
            });
        }
        self.next = tick + 1;
        self.seen += 1;
        true
    }

    /// Closes the count at `total` ticks.
    fn finish(&mut self, total: u64) {
        if self.next < total {
            self.gaps.push(Gap {
                first_tick: self.next,
                last_tick: total - 1,
                count: total - self.next,
            });
            self.next = total;
        }
    }

    fn lost(&self) -> u64 {
        self.gaps.iter().map(|g| g.count).sum()
    }
}

/// Samples kept by tick number in a fixed ring (no allocation after creation).
struct TickRing<T: Copy> {
    slots: Vec<Option<(u64, T)>>,
    newest: Option<u64>,
}

impl<T: Copy> TickRing<T> {
    fn new() -> Self {
        Self {
            slots: vec![None; RING],
            newest: None,
        }
    }

    fn put(&mut self, tick: u64, value: T) {
        self.slots[(tick & MASK) as usize] = Some((tick, value));
        self.newest = Some(self.newest.map_or(tick, |n| n.max(tick)));
    }

    fn get(&self, tick: u64) -> Option<T> {
        match self.slots[(tick & MASK) as usize] {
            Some((t, v)) if t == tick => Some(v),
            _ => None,
        }
    }

    /// True when a sample newer than `tick` was seen: `tick`'s will not come.
    fn passed(&self, tick: u64) -> bool {
        self.newest.is_some_and(|n| n > tick)
    }
}

/// A CSV file written through a buffer, remembering its path for errors.
struct CsvFile {
    path: PathBuf,
    out: BufWriter<File>,
}

impl CsvFile {
    fn create(path: PathBuf, header: &str) -> Result<Self, LoggerError> {
        let file = File::create(&path).map_err(|source| LoggerError::Io {
            path: path.clone(),
            source,
        })?;
        let mut f = Self {
            path,
            out: BufWriter::with_capacity(1 << 16, file),
        };
        f.write(header)?;
        f.write("\n")?;
        Ok(f)
    }

    fn write(&mut self, s: &str) -> Result<(), LoggerError> {
        self.out
            .write_all(s.as_bytes())
            .map_err(|source| LoggerError::Io {
                path: self.path.clone(),
                source,
            })
    }

    fn flush(&mut self) -> Result<(), LoggerError> {
        self.out.flush().map_err(|source| LoggerError::Io {
            path: self.path.clone(),
            source,
        })
    }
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
            telemetry_csv: CsvFile::create(dir.join("telemetry.csv"), TELEMETRY_COLUMNS)?,
            line: String::with_capacity(1024),
        })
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
        self.line.clear();
        let _ = writeln!(
            self.line,
            "{},{},{},{},{},{},{},{},{},{},{}",
            t.tick,
            t.state_tick,
            t.lateness_ns,
            t.compute_ns,
            t.cycle_ns,
            t.state_age_ns,
            t.misses,
            t.stale,
            t.rejected,
            t.consecutive_misses,
            t.flags
        );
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
        let nan2 = [f64::NAN; 2];
        let rec = TickRecord {
            tick: t.tick,
            t: state.map_or(t.t, |s| s.t),
            q: state.map_or(nan2, |s| s.q),
            dq: state.map_or(nan2, |s| s.dq),
            x: state.map_or(nan2, |s| s.ee),
            x_ref: t.x_ref,
            x_cmd: t.x_cmd,
            f_n: state.map_or(f64::NAN, |s| s.f_n),
            f_ref: t.f_ref,
            tau: t.tau,
            gains_position: t.gains_position,
            gains_force: t.gains_force,
            penetration: state.map_or(f64::NAN, |s| s.penetration),
        };
        self.ticks_csv.push(&rec)?;
        Ok(())
    }

    /// Writes the queued rows, `gaps.csv` and `log.json`, flushes everything
    /// and returns what `log.json` holds.
    pub fn finish(mut self, end: EndReason) -> Result<LogSummary, LoggerError> {
        self.emit(true)?;
        self.ticks_csv.finish()?;
        self.telemetry_csv.flush()?;
        let last_seen_next = self.telemetry.next;
        self.telemetry.finish(self.ticks);
        self.state_gaps.finish(self.ticks);
        let summary = LogSummary {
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
        };
        let mut gaps = CsvFile::create(self.dir.join("gaps.csv"), "first_tick,last_tick,count")?;
        for g in &summary.gaps {
            gaps.write(&format!("{},{},{}\n", g.first_tick, g.last_tick, g.count))?;
        }
        gaps.flush()?;
        let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
        let path = self.dir.join("log.json");
        std::fs::write(&path, json + "\n").map_err(|source| LoggerError::Io { path, source })?;
        Ok(summary)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tick: u64) -> PlantState {
        PlantState {
            tick,
            t: tick as f64 * 1e-3,
            q: [tick as f64, 0.5],
            ..Default::default()
        }
    }
    fn cmd(tick: u64) -> JointCommand {
        JointCommand {
            tick,
            tau: [1.0, -(tick as f64)],
            ..Default::default()
        }
    }
    fn tel(tick: u64) -> Telemetry {
        Telemetry {
            tick,
            state_tick: tick,
            t: tick as f64 * 1e-3,
            f_ref: 10.0,
            tau: [1.0, -(tick as f64)],
            ..Default::default()
        }
    }

    fn rows(dir: &Path) -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("ticks.csv")).unwrap_or_default();
        text.lines().skip(1).map(str::to_string).collect()
    }

    #[test]
    fn complete_run_logs_every_tick_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 50).unwrap();
        for k in 0..50 {
            // Arrival order across streams varies; within a stream it is kept.
            log.on_telemetry(&tel(k)).unwrap();
            log.on_command(&cmd(k)).unwrap();
            log.on_state(&state(k)).unwrap();
        }
        assert!(log.saw_last_tick());
        let s = log.finish(EndReason::LastTick).unwrap();
        assert_eq!(
            (s.ticks_logged, s.ticks_lost, s.rows_incomplete),
            (50, 0, 0)
        );
        let r = rows(dir.path());
        assert_eq!(r.len(), 50);
        for (k, line) in r.iter().enumerate() {
            assert!(line.starts_with(&format!("{k},")), "row {k}: {line}");
            assert!(!line.contains("NaN"), "row {k}: {line}");
        }
        let gaps = std::fs::read_to_string(dir.path().join("gaps.csv")).unwrap();
        assert_eq!(gaps, "first_tick,last_tick,count\n");
    }

    #[test]
    fn lost_telemetry_is_written_as_gaps_and_accounts_for_every_tick() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 100).unwrap();
        for k in (3..100).filter(|k| !(40..45).contains(k) && *k != 70) {
            log.on_state(&state(k)).unwrap();
            log.on_command(&cmd(k)).unwrap();
            log.on_telemetry(&tel(k)).unwrap();
        }
        let s = log.finish(EndReason::LastTick).unwrap();
        assert_eq!(s.ticks_logged + s.ticks_lost, 100);
        assert_eq!(s.ticks_lost, 3 + 5 + 1);
        let want = [(0, 2, 3), (40, 44, 5), (70, 70, 1)];
        let got: Vec<_> = s
            .gaps
            .iter()
            .map(|g| (g.first_tick, g.last_tick, g.count))
            .collect();
        assert_eq!(got, want);
        let gaps = std::fs::read_to_string(dir.path().join("gaps.csv")).unwrap();
        assert_eq!(
            gaps,
            "first_tick,last_tick,count\n0,2,3\n40,44,5\n70,70,1\n"
        );
        assert_eq!(rows(dir.path()).len() as u64, s.ticks_logged);
    }

    #[test]
    fn stopped_early_counts_the_unseen_tail_as_a_gap() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 10).unwrap();
        for k in 0..4 {
            log.on_state(&state(k)).unwrap();
            log.on_command(&cmd(k)).unwrap();
            log.on_telemetry(&tel(k)).unwrap();
        }
        assert!(!log.saw_last_tick());
        let s = log.finish(EndReason::Signal).unwrap();
        assert_eq!((s.ticks_logged, s.ticks_lost), (4, 6));
        assert_eq!(
            s.gaps,
            vec![Gap {
                first_tick: 4,
                last_tick: 9,
                count: 6
            }]
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("log.json")).unwrap())
                .unwrap();
        assert_eq!(json["ticks_logged"], 4);
        assert_eq!(json["ticks_lost"], 6);
        assert_eq!(json["end"], "signal");
        assert_eq!(json["lost_after_stop"], 6);
    }

    #[test]
    fn a_row_waits_for_its_state_and_is_written_incomplete_once_it_is_lost() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 10).unwrap();
        log.on_telemetry(&tel(0)).unwrap();
        log.on_telemetry(&tel(1)).unwrap();
        assert_eq!(log.rows_pending(), 2);
        log.on_state(&state(0)).unwrap();
        assert_eq!(
            log.rows_pending(),
            1,
            "row 0 is written once its state is there"
        );
        // State 1 lost: state 2 proves it will not come.
        log.on_state(&state(2)).unwrap();
        assert_eq!(log.rows_pending(), 0);
        let s = log.finish(EndReason::Signal).unwrap();
        assert_eq!(s.rows_incomplete, 1);
        let r = rows(dir.path());
        assert_eq!(r.len(), 2);
        assert!(!r[0].contains("NaN"));
        assert!(r[1].contains("NaN"));
    }

    #[test]
    fn repeated_and_out_of_range_ticks_are_ignored_and_counted() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 3).unwrap();
        for k in [0, 1, 1, 0, 2, 7] {
            log.on_state(&state(k)).unwrap();
            log.on_command(&cmd(k)).unwrap();
            log.on_telemetry(&tel(k)).unwrap();
        }
        let s = log.finish(EndReason::LastTick).unwrap();
        assert_eq!((s.ticks_logged, s.ticks_lost), (3, 0));
        assert_eq!(s.out_of_order, 2);
        assert_eq!(s.beyond_last_tick, 3);
    }
    #[test]
    fn safe_stop_is_noted_and_ends_with_the_unrun_ticks_as_one_gap() {
        let dir = tempfile::tempdir().unwrap();
        let mut log = Logger::create(dir.path(), 100).unwrap();
        for k in 0..30 {
            log.on_state(&state(k)).unwrap();
            log.on_command(&cmd(k)).unwrap();
            assert_eq!(log.safe_stop_tick(), None);
            log.on_telemetry(&tel(k)).unwrap();
        }
        // The controller gives up after tick 29: its safe command repeats that tick.
        let last = JointCommand {
            flags: command_flags::SAFE_STOP | command_flags::SAFE | command_flags::FINAL,
            ..cmd(29)
        };
        log.on_command(&last).unwrap();
        assert_eq!(log.safe_stop_tick(), Some(29));
        assert!(!log.saw_last_tick());
        let s = log.finish(EndReason::SafeStop).unwrap();
        assert_eq!(
            (s.ticks_logged, s.ticks_lost, s.lost_after_stop),
            (30, 70, 70)
        );
        assert_eq!(
            s.gaps,
            vec![Gap {
                first_tick: 30,
                last_tick: 99,
                count: 70
            }]
        );
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("log.json")).unwrap())
                .unwrap();
        assert_eq!(json["end"], "safe-stop");
        assert_eq!(json["safe_stop_tick"], 29);
        assert_eq!(rows(dir.path()).len(), 30);
        assert_eq!(
            std::fs::read_to_string(dir.path().join("gaps.csv")).unwrap(),
            "first_tick,last_tick,count\n30,99,70\n"
        );
    }

    #[test]
    fn end_reason_waits_out_the_safe_stop_grace_and_a_signal_wins() {
        use std::time::Duration;
        let grace = Duration::from_millis(SAFE_STOP_GRACE_MS);
        assert_eq!(end_reason(false, false, None, false), None);
        assert_eq!(end_reason(false, false, Some(Duration::ZERO), false), None);
        assert_eq!(end_reason(false, false, Some(grace / 2), false), None);
        assert_eq!(
            end_reason(false, false, Some(grace), false),
            Some(EndReason::SafeStop)
        );
        assert_eq!(
            end_reason(false, true, Some(grace / 2), false),
            Some(EndReason::Signal)
        );
        assert_eq!(
            end_reason(true, true, Some(grace), false),
            Some(EndReason::LastTick)
        );
    }

    #[test]
    fn a_silent_controller_ends_the_run_unless_a_stronger_reason_holds() {
        use std::time::Duration;
        let grace = Duration::from_millis(SAFE_STOP_GRACE_MS);
        assert_eq!(
            end_reason(false, false, None, true),
            Some(EndReason::ControllerGone)
        );
        assert_eq!(
            end_reason(false, false, Some(grace), true),
            Some(EndReason::SafeStop)
        );
        assert_eq!(end_reason(false, true, None, true), Some(EndReason::Signal));
        assert_eq!(
            controller_silence_limit(5_000),
            Duration::from_millis(6_000)
        );
        assert_eq!(
            serde_json::to_value(EndReason::ControllerGone).unwrap(),
            serde_json::json!("controller-gone")
        );
    }
}
