//! Spawning and stopping the processes of a run, shared by `fnnpid run`
//! ([`super::supervise`]) and `fnnpid soak` ([`crate::soak`]):
//!
//! * [`Spawner`] starts each child with the standard arguments
//!   (`--scenario S --prefix P --mode M`), all in one process group led by
//!   the first, and keeps their pids;
//! * [`wait_until_ready`] waits for a logger's `logger: ready` line;
//! * [`Children::stop_all`] stops the loop first (controller and plant), then
//!   the logger, so that it drains the last samples, and reaps every child.

use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::sync::mpsc::{Receiver, Sender};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use shared::Mode;

use super::child::{ChildProc, Line};

/// Starts the children of one run, all in one process group.
pub struct Spawner {
    scenario: PathBuf,
    prefix: String,
    lines: Sender<Line>,
    pgid: i32,
    pids: Vec<i32>,
}

impl Spawner {
    /// Children run `scenario` under `prefix`; their output lines go to `lines`.
    pub fn new(scenario: &Path, prefix: &str, lines: Sender<Line>) -> Self {
        Self {
            scenario: scenario.to_path_buf(),
            prefix: prefix.to_string(),
            lines,
            pgid: 0,
            pids: Vec::new(),
        }
    }

    /// `--scenario S --prefix P --mode M`.
    pub fn standard_args(&self, mode: Mode) -> Vec<String> {
        vec![
            "--scenario".to_string(),
            self.scenario.display().to_string(),
            "--prefix".to_string(),
            self.prefix.clone(),
            "--mode".to_string(),
            mode.as_str().to_string(),
        ]
    }

    /// Starts `exe` as child `name` with `before`, the standard arguments for
    /// `mode`, then `after`, on the CPUs `cpus` when given. The first child
    /// started leads the group.
    pub fn spawn(
        &mut self,
        name: &'static str,
        exe: &Path,
        args: (&[String], Mode, &[String]),
        cpus: Option<&[usize]>,
    ) -> Result<ChildProc> {
        let (before, mode, after) = args;
        let mut a = before.to_vec();
        a.extend(self.standard_args(mode));
        a.extend_from_slice(after);
        let c = ChildProc::spawn_on(name, exe, &a, self.pgid, self.lines.clone(), cpus)
            .with_context(|| format!("cannot start `{}`", exe.display()))?;
        if self.pgid == 0 {
            self.pgid = c.pid();
        }
        self.pids.push(c.pid());
        Ok(c)
    }

    /// The pids of every child started so far.
    pub fn pids(&self) -> &[i32] {
        &self.pids
    }
}

/// How long a logger may take to set up its subscriptions (`fnnpid run` and
/// `fnnpid soak` alike).
pub const LOGGER_READY: Duration = Duration::from_secs(20);

/// How the wait for a logger's readiness ended.
#[derive(Debug)]
pub enum LoggerStart {
    /// It printed `logger: ready`: its subscriptions exist.
    Ready,
    /// It exited first.
    Exited(ExitStatus),
    /// A stop signal arrived.
    Interrupted,
    /// Not ready in time.
    TimedOut,
}

/// Waits up to `within` for `logger` to print `logger: ready` on stdout;
/// every other line read meanwhile goes to `other`.
pub fn wait_until_ready(
    logger: &mut ChildProc,
    rx: &Receiver<Line>,
    within: Duration,
    mut other: impl FnMut(Line),
) -> LoggerStart {
    let until = Instant::now() + within;
    while Instant::now() < until {
        if shared::signal::stop_requested() {
            return LoggerStart::Interrupted;
        }
        if let Some(status) = logger.poll() {
            logger.join_readers();
            return LoggerStart::Exited(status);
        }
        match rx.recv_timeout(Duration::from_millis(20)) {
            Ok(l) if l.child == logger.name && !l.stderr && l.text.starts_with("logger: ready") => {
                return LoggerStart::Ready;
            }
            Ok(l) => other(l),
            Err(_) => {}
        }
    }
    LoggerStart::TimedOut
}

/// How long each step of [`Children::stop_all`] may take.
#[derive(Debug, Clone, Copy)]
pub struct StopTimes {
    /// For the controller and the plant to exit after SIGTERM, before SIGKILL.
    pub grace: Duration,
    /// For the logger to end by itself once the loop stopped (zero: it is told
    /// at once, as on an interrupt).
    pub logger_finish: Duration,
    /// For the logger to drain and write after SIGTERM, before SIGKILL.
    pub logger_drain: Duration,
}

/// The children of one run.
pub struct Children {
    /// The logger (started first).
    pub logger: ChildProc,
    /// The plant, once started.
    pub plant: Option<ChildProc>,
    /// The controller, once started.
    pub controller: Option<ChildProc>,
}

impl Children {
    /// Every child started, logger first.
    pub fn all(&mut self) -> impl Iterator<Item = &mut ChildProc> {
        std::iter::once(&mut self.logger)
            .chain(self.plant.as_mut())
            .chain(self.controller.as_mut())
    }

    /// Stops the loop first, then the logger, so it drains the last samples;
    /// reaps every child and returns the logger's exit status.
    pub fn stop_all(&mut self, t: StopTimes) -> ExitStatus {
        for c in [self.controller.as_mut(), self.plant.as_mut()]
            .into_iter()
            .flatten()
        {
            c.signal(libc::SIGTERM);
        }
        for c in [self.controller.as_mut(), self.plant.as_mut()]
            .into_iter()
            .flatten()
        {
            c.wait_or_kill(t.grace);
        }
        self.stop_logger(t)
    }

    /// Gives the logger `logger_finish` to end by itself, then SIGTERM, then
    /// SIGKILL after `logger_drain` ([`stop_logger`]); returns its exit status.
    pub fn stop_logger(&mut self, t: StopTimes) -> ExitStatus {
        stop_logger(&mut self.logger, t.logger_finish, t.logger_drain)
    }
}

/// Gives `logger` `finish` to end by itself, then SIGTERM (it drains and
/// writes its files), then SIGKILL after `drain`; returns its exit status.
pub fn stop_logger(logger: &mut ChildProc, finish: Duration, drain: Duration) -> ExitStatus {
    let by = Instant::now() + finish;
    while logger.poll().is_none() && Instant::now() < by {
        std::thread::sleep(Duration::from_millis(10));
    }
    logger.signal(libc::SIGTERM);
    logger.wait_or_kill(drain)
}

/// The directory of the process binaries: next to this executable (or its
/// parent, for a test executable in `deps/`); an error names the first of
/// `needed` missing there.
pub fn bin_dir(needed: &[&str]) -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    for b in needed {
        if !dir.join(b).is_file() {
            return Err(format!(
                "`{b}` not found in {} (build all binaries: `cargo build --workspace --release`)",
                dir.display()
            ));
        }
    }
    Ok(dir)
}
