//! The monitor's loops: the live view of one run, the lister of live runs,
//! and their `--once` plain-text forms. Cheap by design: the feed is drained
//! and keys are read every [`POLL`] (a poll(2) on the terminal, never a spin;
//! a terminal that goes away ends the loop, `keys.rs`),
//! the screen redrawn at most every [`REDRAW`] (10 Hz), the run's processes
//! read once a second.

use std::time::{Duration, Instant};

use anyhow::Result;
use iceoryx2::prelude::Node;
use ratatui::DefaultTerminal;
use shared::feed::{self, Feed, FeedStatus, IpcFeed};
use shared::services::{Ipc, Service};

use crate::keys::{Input, Key, Keys};
use crate::model::View;
use crate::procs::{self, RunInfo};
use crate::text::{RunRow, Screen};
use crate::ui;

/// Longest wait for a key between two drains of the feed.
pub const POLL: Duration = Duration::from_millis(50);
/// Shortest time between two frames.
pub const REDRAW: Duration = Duration::from_millis(100);
/// How often the run's processes and the list of runs are read again.
pub const REFRESH: Duration = Duration::from_secs(1);

/// Why a loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The user quit (`q`, Esc, Ctrl-C).
    Quit,
    /// A signal asked the process to stop, or (SIGHUP) the terminal went away.
    Signal(i32),
}

/// The key of one wait; the terminal gone is a hang-up.
fn next_key(keys: &mut Keys, timeout: Duration) -> Result<Option<Key>, Exit> {
    match keys.wait(timeout) {
        Input::Key(k) => Ok(Some(k)),
        Input::Nothing => Ok(None),
        Input::Gone => Err(Exit::Signal(libc::SIGHUP)),
    }
}

/// The run being watched and what is known of it.
pub struct Watch<'a> {
    feed: &'a mut dyn Feed,
    prefix: String,
    view: View,
    info: RunInfo,
    others: Vec<String>,
    error: Option<String>,
    status: FeedStatus,
    lister: Option<&'a Node<Ipc>>,
    refreshed: Option<Instant>,
}

impl<'a> Watch<'a> {
    /// Watches `feed` (run `prefix`) over a window of `window_s` seconds;
    /// `lister` names the other runs while this one is not there.
    pub fn new(
        feed: &'a mut dyn Feed,
        prefix: &str,
        window_s: f64,
        lister: Option<&'a Node<Ipc>>,
    ) -> Self {
        Self {
            feed,
            prefix: prefix.to_string(),
            view: View::new(window_s, None),
            info: RunInfo::default(),
            others: Vec::new(),
            error: None,
            status: FeedStatus::Waiting,
            lister,
            refreshed: None,
        }
    }

    /// Takes what arrived, and once a second what the processes tell.
    pub fn step(&mut self) {
        if self.status != FeedStatus::Ended {
            let view = &mut self.view;
            // A feed retrying after an error says nothing new in between:
            // the error stands until the run is live.
            if let Err(e) = self.feed.drain(&mut |m| view.on_message(m)) {
                self.error = Some(e.to_string());
            }
            self.status = self.feed.status();
            if self.status != FeedStatus::Waiting {
                self.error = None;
            }
        }
        if self.status == FeedStatus::Ended || self.refreshed.is_some_and(|t| t.elapsed() < REFRESH)
        {
            return;
        }
        self.refreshed = Some(Instant::now());
        self.info = RunInfo::gather(&self.prefix).or(&self.info);
        if let Some(n) = self.info.normal {
            self.view.set_normal(n);
        }
        self.others = match (self.status, self.lister) {
            (FeedStatus::Waiting, Some(node)) => feed::live_run_prefixes(node).unwrap_or_default(),
            _ => Vec::new(),
        };
    }

    /// Where the run is.
    pub fn status(&self) -> FeedStatus {
        self.status
    }

    /// What to show now.
    pub fn screen(&self) -> Screen<'_> {
        Screen {
            prefix: &self.prefix,
            source: self.feed.describe(),
            status: self.status,
            view: &self.view,
            info: &self.info,
            others: &self.others,
            error: self.error.as_deref(),
        }
    }
}

/// The live view until the user quits; the last view stays once the run ended.
pub fn watch(term: &mut DefaultTerminal, keys: &mut Keys, w: &mut Watch) -> Result<Exit> {
    let mut drawn: Option<Instant> = None;
    let mut dirty = true;
    loop {
        if let Some(sig) = shared::signal::stop_signal() {
            return Ok(Exit::Signal(sig));
        }
        let before = w.status();
        w.step();
        dirty |= w.status() != before || w.status() != FeedStatus::Ended;
        if dirty && drawn.is_none_or(|t| t.elapsed() >= REDRAW) {
            term.draw(|f| ui::draw(f, &w.screen()))?;
            drawn = Some(Instant::now());
            dirty = false;
        }
        // Once ended nothing changes: wait for keys at leisure.
        let wait = if w.status() == FeedStatus::Ended {
            REDRAW * 5
        } else {
            POLL
        };
        match next_key(keys, wait) {
            Err(gone) => return Ok(gone),
            Ok(Some(Key::Quit)) => return Ok(Exit::Quit),
            // Any key redraws; so does a resize, at the next frame.
            Ok(Some(_)) => dirty = true,
            Ok(None) => dirty |= w.status() == FeedStatus::Ended,
        }
    }
}

/// One probe per live run: its newest telemetry (buffer 2), for the list.
struct Probe {
    prefix: String,
    feed: IpcFeed,
    tick: Option<u64>,
    misses: Option<u64>,
}

/// The live runs on this machine, kept up to date.
pub struct Lister<'a> {
    node: &'a Node<Ipc>,
    probes: Vec<Probe>,
    modes: Vec<(String, Option<String>)>,
    refreshed: Option<Instant>,
    /// The last error listing the runs.
    pub error: Option<String>,
}

impl<'a> Lister<'a> {
    /// Lists with `node`'s iceoryx2 configuration.
    pub fn new(node: &'a Node<Ipc>) -> Self {
        Self {
            node,
            probes: Vec::new(),
            modes: Vec::new(),
            refreshed: None,
            error: None,
        }
    }

    /// Finds new runs and drops gone ones (once a second), reads the probes.
    pub fn step(&mut self) {
        if self.refreshed.is_none_or(|t| t.elapsed() >= REFRESH) {
            self.refreshed = Some(Instant::now());
            match feed::live_run_prefixes(self.node) {
                Ok(live) => {
                    self.error = None;
                    self.probes.retain(|p| live.contains(&p.prefix));
                    for p in live {
                        if self.probes.iter().any(|q| q.prefix == p) {
                            continue;
                        }
                        match IpcFeed::new("monitor-list", &p, &[Service::Telemetry], 2) {
                            Ok(feed) => self.probes.push(Probe {
                                prefix: p,
                                feed,
                                tick: None,
                                misses: None,
                            }),
                            Err(e) => self.error = Some(e.to_string()),
                        }
                    }
                }
                Err(e) => self.error = Some(e.to_string()),
            }
            let all = procs::all_processes();
            self.modes = self
                .probes
                .iter()
                .map(|p| {
                    let info = RunInfo::from_procs(&procs::processes_of(&all, &p.prefix), false);
                    (p.prefix.clone(), info.mode)
                })
                .collect();
        }
        for p in &mut self.probes {
            let (tick, misses) = (&mut p.tick, &mut p.misses);
            let _ = p.feed.drain(&mut |m| {
                if let shared::feed::Message::Telemetry(t) = m {
                    *tick = Some(t.tick);
                    *misses = Some(t.misses);
                }
            });
        }
        self.probes
            .retain_mut(|p| p.feed.status() != FeedStatus::Ended);
    }

    /// The runs now, sorted by prefix.
    pub fn rows(&self) -> Vec<RunRow> {
        self.probes
            .iter()
            .map(|p| RunRow {
                prefix: p.prefix.clone(),
                mode: self
                    .modes
                    .iter()
                    .find(|(q, _)| *q == p.prefix)
                    .and_then(|(_, m)| m.clone()),
                tick: p.tick,
                misses: p.misses,
            })
            .collect()
    }
}

/// The lister until the user picks a run (its prefix) or quits.
pub fn pick(
    term: &mut DefaultTerminal,
    keys: &mut Keys,
    lister: &mut Lister,
) -> Result<Result<String, Exit>> {
    let mut selected = 0usize;
    let mut drawn: Option<Instant> = None;
    loop {
        if let Some(sig) = shared::signal::stop_signal() {
            return Ok(Err(Exit::Signal(sig)));
        }
        lister.step();
        let rows = lister.rows();
        selected = selected.min(rows.len().saturating_sub(1));
        if drawn.is_none_or(|t| t.elapsed() >= REDRAW) {
            let note = match (&lister.error, rows.is_empty()) {
                (Some(e), _) => format!("error: {e}"),
                (None, true) => {
                    "no live runs on this machine (waiting for one)   q quit".to_string()
                }
                (None, false) => "↑/↓ and enter, or the run's number: open   q quit".to_string(),
            };
            term.draw(|f| ui::draw_runs(f, &rows, selected, &note))?;
            drawn = Some(Instant::now());
        }
        let pressed = match next_key(keys, POLL) {
            Ok(k) => k,
            Err(gone) => return Ok(Err(gone)),
        };
        if pressed.is_some() {
            drawn = None;
        }
        let chosen = match pressed {
            Some(Key::Quit) => return Ok(Err(Exit::Quit)),
            Some(Key::Up) => {
                selected = selected.saturating_sub(1);
                None
            }
            Some(Key::Down) => {
                selected = (selected + 1).min(rows.len().saturating_sub(1));
                None
            }
            Some(Key::Enter) => rows.get(selected),
            Some(Key::Number(n)) => rows.get(n - 1),
            _ => None,
        };
        if let Some(r) = chosen {
            return Ok(Ok(r.prefix.clone()));
        }
    }
}

/// `--once` with a prefix: waits up to `wait` for the run, watches it for
/// `span` (or until it ends), and returns the plain snapshot; `Err` with the
/// message when the run did not come.
pub fn once(w: &mut Watch, wait: Duration, span: Duration) -> Result<String, String> {
    let start = Instant::now();
    while w.status() == FeedStatus::Waiting {
        if start.elapsed() >= wait || shared::signal::stop_requested() {
            w.refreshed = None;
            w.step();
            return Err(match &w.error {
                Some(e) => e.clone(),
                None => w.screen().status_line().replace(" (waiting for one)", ""),
            });
        }
        w.step();
        std::thread::sleep(POLL);
    }
    let live = Instant::now();
    while w.status() == FeedStatus::Live
        && live.elapsed() < span
        && !shared::signal::stop_requested()
    {
        std::thread::sleep(POLL);
        w.step();
    }
    w.refreshed = None;
    w.step();
    Ok(w.screen().plain())
}

/// `--once` without a prefix: the live runs as a table.
pub fn once_list(lister: &mut Lister) -> String {
    lister.step();
    // Give the probes a moment to receive a sample each.
    for _ in 0..6 {
        std::thread::sleep(POLL);
        lister.step();
    }
    let rows = lister.rows();
    if rows.is_empty() {
        return "no live runs on this machine\n".to_string();
    }
    crate::text::runs_table(&rows)
}
