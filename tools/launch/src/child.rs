//! One child process of a run: started so it cannot outlive the launcher,
//! its output kept (the last lines) for error messages, stopped and reaped.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Lines of a child's stderr (and stdout) kept for error messages.
const TAIL_LINES: usize = 20;

/// A line one child printed.
#[derive(Debug, Clone)]
pub struct Line {
    /// Which child.
    pub child: &'static str,
    /// From its stderr (else stdout).
    pub stderr: bool,
    /// The text, without newline.
    pub text: String,
}

/// A started child.
pub struct ChildProc {
    /// Its role: `logger`, `plant_sim` or `controller`.
    pub name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    readers: Vec<JoinHandle<()>>,
}

impl ChildProc {
    /// Starts `exe args…` in process group `pgid` (0: a new group led by the
    /// child) with `PR_SET_PDEATHSIG = SIGTERM`, so the child is told to stop if
    /// the launcher dies, however it dies; on the CPUs `cpus` when given (set
    /// before the exec, so every thread of the child inherits it). Every
    /// output line goes to `lines`.
    pub fn spawn_on(
        name: &'static str,
        exe: &Path,
        args: &[String],
        pgid: i32,
        lines: Sender<Line>,
        cpus: Option<&[usize]>,
    ) -> std::io::Result<Self> {
        let parent = std::process::id() as libc::pid_t;
        let set = cpus.map(shared::affinity::cpu_set);
        let mut cmd = Command::new(exe);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(pgid);
        // SAFETY: only async-signal-safe calls (prctl, getppid, _exit,
        // sched_setaffinity through affinity::apply) between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                if let Some(set) = &set {
                    shared::affinity::apply(set)?;
                }
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The launcher may have died before the prctl took effect.
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn()?;
        let stderr_tail = Arc::new(Mutex::new(VecDeque::with_capacity(TAIL_LINES)));
        let mut readers = Vec::new();
        if let Some(out) = child.stdout.take() {
            readers.push(reader(name, false, out, lines.clone(), None));
        }
        if let Some(err) = child.stderr.take() {
            readers.push(reader(name, true, err, lines, Some(stderr_tail.clone())));
        }
        Ok(Self {
            name,
            child,
            status: None,
            stderr_tail,
            readers,
        })
    }

    /// Process id.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// The exit status, once the child has exited (reaping it).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
        self.status
    }

    /// Sends `sig` to the child if it has not been reaped yet.
    pub fn signal(&mut self, sig: i32) {
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own unreaped child: its pid cannot be reused.
            unsafe {
                libc::kill(self.pid(), sig);
            }
        }
    }

    /// Waits up to `grace` for the child to exit, then kills it; always reaps.
    pub fn wait_or_kill(&mut self, grace: Duration) -> ExitStatus {
        let start = Instant::now();
        while start.elapsed() < grace {
            if let Some(s) = self.poll() {
                return s;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.signal(libc::SIGKILL);
        match self.child.wait() {
            Ok(s) => {
                self.status = Some(s);
                s
            }
            // Only possible if already reaped; report it as killed.
            Err(_) => *self
                .status
                .get_or_insert(ExitStatus::from_raw(libc::SIGKILL)),
        }
    }

    /// The last lines of its stderr.
    pub fn stderr_tail(&self) -> String {
        self.stderr_tail
            .lock()
            .map(|t| t.iter().cloned().collect::<Vec<_>>().join("\n"))
            .unwrap_or_default()
    }

    /// The line that reports it failed with `status` ([`failure_line`]
    /// under its own name and its stderr tail).
    pub(crate) fn failure(&self, status: ExitStatus) -> String {
        failure_line(self.name, &describe(status), &self.stderr_tail())
    }

    /// Waits (briefly) for the output readers to reach the end of the pipes.
    pub fn join_readers(&mut self) {
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}

impl Drop for ChildProc {
    fn drop(&mut self) {
        // Never leave a child running or unreaped (a zombie keeps its iceoryx2
        // node alive).
        if self.poll().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

fn reader(
    name: &'static str,
    stderr: bool,
    pipe: impl Read + Send + 'static,
    lines: Sender<Line>,
    tail: Option<Arc<Mutex<VecDeque<String>>>>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        for text in BufReader::new(pipe).lines().map_while(Result::ok) {
            if let Some(tail) = &tail {
                if let Ok(mut t) = tail.lock() {
                    if t.len() == TAIL_LINES {
                        t.pop_front();
                    }
                    t.push_back(text.clone());
                }
            }
            let _ = lines.send(Line {
                child: name,
                stderr,
                text,
            });
        }
    })
}

/// Describes an exit status: `exit code 3`, `killed by signal 9`.
pub fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown exit".to_string(),
    }
}

/// How a failed child is reported, by `fnnpid run` and `fnnpid soak` alike:
/// `NAME failed (HOW): ERROR` and the stderr tail; without an error line (a
/// process killed by a signal says nothing) the tail alone, not its last
/// line as if it were the reason. `HOW` is [`describe`]'s.
pub(crate) fn failure_line(name: &str, how: &str, tail: &str) -> String {
    let error = tail.lines().rev().find(|l| l.contains("error"));
    match (error, tail.trim().is_empty()) {
        (Some(e), _) => {
            format!("{name} failed ({how}): {e}\n--- last lines of its stderr ---\n{tail}")
        }
        (None, true) => format!("{name} failed ({how}), with nothing on its stderr"),
        (None, false) => {
            format!("{name} failed ({how})\n--- last lines of its stderr ---\n{tail}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::failure_line;

    #[test]
    fn a_failure_quotes_its_error_line_and_never_an_unrelated_last_line() {
        let tail = "plant: waiting for a controller\nplant: error: no controller within 30000 ms\n";
        assert!(failure_line("plant", "exit code 1", tail).starts_with(
            "plant failed (exit code 1): plant: error: no controller within 30000 ms\n"
        ));
        let killed = failure_line(
            "plant",
            "killed by signal 9",
            "hwio: waiting for a controller\n",
        );
        assert!(
            killed.starts_with("plant failed (killed by signal 9)\n---"),
            "{killed}"
        );
        assert_eq!(
            failure_line("plant", "killed by signal 9", ""),
            "plant failed (killed by signal 9), with nothing on its stderr"
        );
    }
}
