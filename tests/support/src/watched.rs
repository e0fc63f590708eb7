//! A child whose stdout lines are collected while it runs ([`Watched`]),
//! a free loopback port ([`free_port`]) and a run that waits for a bridge
//! ([`observed_run`]): the bridge tests' helpers.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::{fnnpid_run, run, succeeded, wait_until, ChildGuard};

/// A port of 127.0.0.1 free now (bound, then released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind 127.0.0.1:0");
    l.local_addr().expect("local address").port()
}

/// `fnnpid run` of `scenario` in realtime into `out` under `prefix`, its
/// plant waiting for one observer (a bridge); returns when it completed.
pub fn observed_run(scenario: &Path, out: &Path, prefix: &str) {
    let mut cmd = fnnpid_run("realtime", scenario, out, prefix);
    cmd.args(["--no-report", "--wait-observers", "1"]);
    let o = run("fnnpid run", &mut cmd, Duration::from_secs(180));
    succeeded("fnnpid run", &o);
}

/// A child whose stdout lines are collected while it runs.
pub struct Watched {
    name: String,
    child: ChildGuard,
    lines: Arc<Mutex<Vec<String>>>,
    reader: std::thread::JoinHandle<()>,
}

impl Watched {
    /// Starts `cmd` as `name` (stdout piped by [`ChildGuard::spawn`]).
    pub fn spawn(name: &str, cmd: &mut Command) -> Self {
        let mut child = ChildGuard::spawn(name, cmd);
        let out = child.take_stdout().expect("stdout");
        let lines = Arc::new(Mutex::new(Vec::new()));
        let sink = Arc::clone(&lines);
        let reader = std::thread::spawn(move || {
            for l in BufReader::new(out).lines().map_while(Result::ok) {
                sink.lock().expect("lines").push(l);
            }
        });
        Self {
            name: name.to_string(),
            child,
            lines,
            reader,
        }
    }

    /// The child's pid.
    pub fn pid(&self) -> u32 {
        self.child.pid()
    }

    /// The lines printed so far.
    pub fn lines(&self) -> Vec<String> {
        self.lines.lock().expect("lines").clone()
    }

    /// Waits for a line containing `needle`; fails the test after `timeout`.
    pub fn wait_for(&self, needle: &str, timeout: Duration) {
        let seen = wait_until(timeout, || self.lines().iter().any(|l| l.contains(needle)));
        assert!(
            seen,
            "{}: no line with `{needle}` within {timeout:?}; got:\n{}",
            self.name,
            self.lines().join("\n")
        );
    }

    /// Waits at most `timeout` for the exit; returns its code, stderr and
    /// every stdout line.
    pub fn finish_status(self, timeout: Duration) -> (Option<i32>, String, Vec<String>) {
        let (status, stderr) = self.child.wait_status(timeout);
        let _ = self.reader.join();
        let lines = self.lines.lock().expect("lines").clone();
        (status.code(), stderr, lines)
    }

    /// As [`Self::finish_status`], failing the test unless it exited 0;
    /// returns every line it printed.
    pub fn finish(self, timeout: Duration) -> Vec<String> {
        let name = self.name.clone();
        let (code, stderr, lines) = self.finish_status(timeout);
        assert!(
            code == Some(0),
            "{name} failed ({code:?}):\n{stderr}\nstdout:\n{}",
            lines.join("\n")
        );
        lines
    }
}
