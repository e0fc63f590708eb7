//! The soak's processes: started by the launcher's [`Spawner`], a logger
//! waited for until it has subscribed, and the first child that failed.

use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;

use anyhow::{anyhow, bail, Context, Result};
use shared::Mode;

use crate::child::{describe, failure_line, ChildProc, Line};
use crate::procs::{wait_until_ready, LoggerStart, Spawner, LOGGER_READY};

/// The processes of the soak, started by the launcher's [`Spawner`].
pub(super) struct Procs {
    pub(super) bins: PathBuf,
    pub(super) spawner: Spawner,
    pub(super) rx: Receiver<Line>,
}

impl Procs {
    /// Starts `name` from the binaries' folder, realtime, with `extra`
    /// arguments.
    pub(super) fn spawn(&mut self, name: &'static str, extra: &[String]) -> Result<ChildProc> {
        let exe = self.bins.join(name);
        self.spawner
            .spawn(name, &exe, (&[], Mode::Realtime, extra), None)
    }

    /// Starts a logger into `dir` and waits until it has subscribed.
    pub(super) fn logger(&mut self, dir: &Path) -> Result<ChildProc> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut l = self.spawn("logger", &["--out".to_string(), dir.display().to_string()])?;
        match wait_until_ready(&mut l, &self.rx, LOGGER_READY, |_| {}) {
            LoggerStart::Ready => Ok(l),
            LoggerStart::Exited(s) => Err(anyhow!(l.failure(s)))
                .with_context(|| format!("starting a logger into {}", dir.display())),
            LoggerStart::Interrupted => bail!("interrupted while a logger started"),
            LoggerStart::TimedOut => {
                bail!("the logger did not get ready within {LOGGER_READY:?}")
            }
        }
    }

    /// Drops the children's output lines read so far.
    pub(super) fn drain_lines(&self) {
        while self.rx.try_recv().is_ok() {}
    }
}

/// The first of `children` that has exited unsuccessfully, reported as
/// `fnnpid run` reports a failed child ([`failure_line`]) under the soak's
/// name for it.
pub(super) fn first_failure<const N: usize>(
    children: [(&str, &mut ChildProc); N],
) -> Option<String> {
    children.into_iter().find_map(|(name, child)| {
        let s = child.poll().filter(|s| !s.success())?;
        Some(failure_line(name, &describe(s), &child.stderr_tail()))
    })
}

/// The folder of logger segment `n`: `OUT/logger-NNN`.
pub(super) fn segment_dir(out: &Path, n: usize) -> PathBuf {
    out.join(format!("logger-{n:03}"))
}
