//! Helpers for the integration tests of the workspace: the cross-process tests
//! in `tests/tests/` and the process tests of `plant_sim` and `controller`.
//!
//! * [`TestEnv`]: a fresh temporary directory and a unique iceoryx2 prefix per
//!   test, so tests running in parallel never meet ([`TestEnv::with_scenario`]:
//!   with its scenario written in it; [`unique_prefix`]: the prefix alone);
//! * [`bin`]: the path of a workspace binary (`fnnpid`, `plant_sim`,
//!   `controller`, `logger`), found next to the test executable;
//! * [`ChildGuard`]: a child process that is killed (SIGKILL) and reaped when the
//!   guard is dropped, so a failing test leaves no process behind;
//! * [`leftover_ipc_files`], [`pid_alive`] and [`pid_state`]: what the
//!   "nothing left behind" assertions look at; [`pids_with_arg`],
//!   [`child_pids`]: processes found in `/proc`;
//! * [`succeeded`], [`exited_with`], [`shown`]: a finished child exited as it
//!   should (its output shown if not);
//! * [`process`], [`fnnpid_run`], [`run_fnnpid`], [`completed_run`]: the
//!   command lines of the bench's processes under a test's prefix;
//!   [`start_logger`], [`logged_run`]: a run started by hand, logger first;
//!   [`launched_children`], [`kill_launcher`]: a launcher's children;
//! * [`missing_prerequisite`] (and [`prerequisite`], [`is_root`]): what a test
//!   does when something it needs (root, Python's `iceoryx2`) is not there: a
//!   failure under CI, a "skipped: why" line on a developer's machine;
//! * [`read_only_bind`]: a command run where a path is read-only, even to
//!   root (a private mount namespace);
//! * [`LoopPeer`]: the plant or the controller played by the test, its
//!   services and ports opened in that side's handshake order;
//! * [`scenario`]: a minimal valid scenario's text to build test scenarios on.
//!
//! The binaries of the other workspace packages are not exposed to this crate
//! through `CARGO_BIN_EXE_*`; `cargo test --workspace` (the README's test
//! command) builds every binary of the workspace into the same target directory
//! as the test executable, which is where [`bin`] looks.

pub mod scenario;

mod alloc;
mod checks;
mod peer;
mod prereq;
mod procfs;
mod python;
mod watched;

pub use alloc::{allocations, CountingAlloc};
pub use checks::{exited_with, shown, succeeded};
pub use peer::LoopPeer;
pub use prereq::{
    can_unshare_mounts, is_root, missing_prerequisite, prerequisite, read_only_bind, under_ci,
};
pub use procfs::{child_pids, cpus_allowed, pid_alive, pid_state, pids_with_arg, program_of};
pub use python::{python, python_imports, python_ready, which};
pub use watched::{free_port, observed_run, Watched};

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The iceoryx2 config of the tests (the user's namespace, as every process
/// of the bench uses it: `shared::services::config`).
pub fn iox_config() -> &'static iceoryx2::config::Config {
    shared::services::config().unwrap_or_else(|e| panic!("no iceoryx2 namespace: {e}"))
}

/// Directories where iceoryx2 keeps this user's files on Linux: `/dev/shm`
/// and the user's iceoryx2 root.
pub fn ipc_dirs() -> [PathBuf; 2] {
    [
        PathBuf::from("/dev/shm"),
        PathBuf::from(iox_config().global.root_path().as_str()),
    ]
}

/// Path of a workspace binary, next to the test executable
/// (`target/<profile>/deps/cross_process-…` → `target/<profile>/<name>`).
///
/// Panics with a message saying how to build it when it is missing: a test
/// cannot run without its processes.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("path of the test executable");
    let mut dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.ends_with("deps") {
        dir.pop();
    }
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "binary `{}` not found at {}; build all workspace binaries first \
         (`cargo test --workspace` does, or `cargo build --workspace --bins` with the same profile)",
        name,
        path.display()
    );
    path
}

/// Path of a file of the repository (`scenarios/paper.toml`, …).
pub fn repo_file(rel: &str) -> PathBuf {
    // This crate is `tests/support`: the repository is two levels up.
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// The workspace binary `name` with the arguments that the bench processes
/// and `fnnpid run` all take: `--scenario`, `--prefix`, `--mode` (as the
/// launcher's `Spawner::standard_args` gives them to its children), after
/// `first`.
fn with_run_args(name: &str, first: &[&str], scenario: &Path, prefix: &str, mode: &str) -> Command {
    let mut cmd = Command::new(bin(name));
    cmd.args(first)
        .arg("--scenario")
        .arg(scenario)
        .args(["--prefix", prefix, "--mode", mode]);
    cmd
}

/// The command of the bench process `name` (`plant_sim`, `controller`,
/// `logger`) with the arguments all three take: `--scenario`, `--prefix`,
/// `--mode`.
pub fn process(name: &str, scenario: &Path, prefix: &str, mode: &str) -> Command {
    with_run_args(name, &[], scenario, prefix, mode)
}

/// The command `fnnpid run --scenario scenario --prefix prefix --mode mode
/// --out out`.
pub fn fnnpid_run(mode: &str, scenario: &Path, out: &Path, prefix: &str) -> Command {
    let mut cmd = with_run_args("fnnpid", &["run"], scenario, prefix, mode);
    cmd.arg("--out").arg(out);
    cmd
}

/// Runs [`fnnpid_run`] to completion (at most two minutes) and returns its
/// output.
pub fn run_fnnpid(mode: &str, scenario: &Path, out: &Path, prefix: &str) -> Output {
    run(
        "fnnpid run",
        &mut fnnpid_run(mode, scenario, out, prefix),
        Duration::from_secs(120),
    )
}

/// [`run_fnnpid`], asserting that the run succeeded (its output shown if
/// not); returns its output.
pub fn completed_run(mode: &str, scenario: &Path, out: &Path, prefix: &str) -> Output {
    let o = run_fnnpid(mode, scenario, out, prefix);
    succeeded(&format!("fnnpid run --mode {mode}"), &o);
    o
}

/// Pids of the processes of run `prefix` other than `launcher` (its
/// children, which carry the prefix on their command lines).
fn run_pids_besides(prefix: &str, launcher: u32) -> Vec<u32> {
    pids_with_arg(prefix)
        .into_iter()
        .filter(|p| *p != launcher)
        .collect()
}

/// Waits (30 s at the most) until the launcher `launcher` of run `prefix` has
/// started its three children and returns their pids; fails the test if not.
pub fn launched_children(prefix: &str, launcher: u32) -> Vec<u32> {
    let three = wait_until(Duration::from_secs(30), || {
        run_pids_besides(prefix, launcher).len() == 3
    });
    assert!(
        three,
        "the launcher did not start three children: {:?}",
        run_pids_besides(prefix, launcher)
    );
    run_pids_besides(prefix, launcher)
}

/// Kills `launcher` with SIGKILL (it gets no chance to stop anything) and
/// waits until it and its children `kids` are gone: the children go by
/// themselves (`PR_SET_PDEATHSIG`). Fails the test if one survives.
pub fn kill_launcher(launcher: &mut ChildGuard, kids: &[u32]) {
    launcher.signal(libc::SIGKILL);
    assert!(
        wait_until(Duration::from_secs(5), || launcher.try_wait().is_some()),
        "the killed launcher did not exit"
    );
    assert!(
        wait_until(Duration::from_secs(20), || kids
            .iter()
            .all(|p| !pid_alive(*p))),
        "children survived the launcher: {:?}",
        kids.iter().filter(|p| pid_alive(**p)).collect::<Vec<_>>()
    );
}

/// Starts the `logger` of run `prefix` in `mode` (which sizes the services it
/// creates), writing into `dir` (created), and waits until it is subscribed
/// to all three services (its `telemetry` subscription comes last), so a run
/// started next cannot begin before the logger sees tick 0. The wait only
/// looks: it never creates a service, which would size it for the logger.
pub fn start_logger(prefix: &str, scenario: &Path, dir: &Path, mode: &str) -> ChildGuard {
    use shared::services;
    std::fs::create_dir_all(dir).expect("run folder");
    let mut logger = ChildGuard::spawn(
        "logger",
        process("logger", scenario, prefix, mode)
            .arg("--out")
            .arg(dir),
    );
    let node = services::node("test-logger-ready").expect("test node");
    let ready = wait_until(Duration::from_secs(30), || {
        assert!(logger.try_wait().is_none(), "the logger exited early");
        services::open_existing::<shared::msg::Telemetry>(&node, prefix)
            .is_ok_and(|f| services::peers(&f).1 >= 1)
    });
    assert!(ready, "the logger did not subscribe within 30 s");
    logger
}

/// A run started by hand, as a user would in three terminals: [`start_logger`]
/// into `dir`, then `plant_sim` (waiting for its two state subscribers, the
/// controller and the logger) and the `controller` (writing into `dir` too),
/// all in `mode`. Returns (logger, plant, controller).
pub fn logged_run(
    env: &TestEnv,
    scenario: &Path,
    dir: &Path,
    mode: &str,
) -> (ChildGuard, ChildGuard, ChildGuard) {
    let logger = start_logger(&env.prefix, scenario, dir, mode);
    let plant = ChildGuard::spawn(
        "plant_sim",
        process("plant_sim", scenario, &env.prefix, mode).args(["--wait-subscribers", "2"]),
    );
    let controller = ChildGuard::spawn(
        "controller",
        process("controller", scenario, &env.prefix, mode)
            .arg("--out")
            .arg(dir),
    );
    (logger, plant, controller)
}

/// `name` as a prefix or a directory name may hold it: its first 16 ASCII
/// letters and digits.
fn short_name(name: &str) -> String {
    name.chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(16)
        .collect()
}

/// An iceoryx2 prefix no other test or run uses: `t<pid>x<n>x<name>`
/// (`name` shortened, `n` counting the calls of this test process).
pub fn unique_prefix(name: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    format!("t{}x{}x{}", std::process::id(), n, short_name(name))
}

/// One test's private directory and iceoryx2 prefix.
pub struct TestEnv {
    /// The temporary directory (removed on drop).
    pub dir: tempfile::TempDir,
    /// A prefix no other test or run uses.
    pub prefix: String,
}

impl TestEnv {
    /// A fresh directory and a prefix of its own ([`unique_prefix`]).
    pub fn new(name: &str) -> Self {
        let dir = tempfile::Builder::new()
            .prefix(&format!("fnnpid-{}-", short_name(name)))
            .tempdir()
            .expect("temporary directory");
        Self {
            dir,
            prefix: unique_prefix(name),
        }
    }

    /// A fresh [`TestEnv`] (`name`) with its scenario, `scenarios/paper.toml`
    /// changed by `edit` ([`scenario_with`]), written to `scenario.toml` in
    /// its directory; returns the env, the scenario's path and its ticks.
    pub fn with_scenario(
        name: &str,
        edit: impl FnOnce(&mut shared::scenario::ScenarioSpec),
    ) -> (Self, PathBuf, u64) {
        let env = Self::new(name);
        let scenario = env.path("scenario.toml");
        let ticks = scenario_with(&scenario, edit);
        (env, scenario, ticks)
    }

    /// [`TestEnv::with_scenario`] with the [`short_scenario`] of
    /// `duration_s` s.
    pub fn with_short_scenario(name: &str, duration_s: f64) -> (Self, PathBuf, u64) {
        let env = Self::new(name);
        let scenario = env.path("scenario.toml");
        let ticks = short_scenario(&scenario, duration_s, None);
        (env, scenario, ticks)
    }

    /// A path inside the test's directory.
    pub fn path(&self, rel: &str) -> PathBuf {
        self.dir.path().join(rel)
    }
}

/// Writes `scenarios/paper.toml` with `timing.duration_s` replaced by
/// `duration_s` (and, if given, `timing.period_s`) to `dest`; returns the
/// number of ticks of the written scenario.
///
/// Deadline misses are counted but never stop the run
/// (`runtime.max_consecutive_misses = 0`): this machine is shared and can stall
/// for tens of milliseconds, and tests assert behaviour and counts, not timing.
/// A test of the safe stop sets its own limit with [`scenario_with`].
pub fn short_scenario(dest: &Path, duration_s: f64, period_s: Option<f64>) -> u64 {
    scenario_with(dest, |spec| {
        spec.runtime.max_consecutive_misses = Some(0);
        spec.timing.duration_s = duration_s;
        if let Some(p) = period_s {
            spec.timing.period_s = p;
        }
    })
}

/// Writes `scenarios/paper.toml` changed by `edit` to `dest`; returns the
/// number of ticks of the written scenario.
pub fn scenario_with(dest: &Path, edit: impl FnOnce(&mut shared::scenario::ScenarioSpec)) -> u64 {
    let src = repo_file("scenarios/paper.toml");
    let text = std::fs::read_to_string(&src)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", src.display()));
    let mut spec: shared::scenario::ScenarioSpec =
        toml::from_str(&text).unwrap_or_else(|e| panic!("{} does not parse: {e}", src.display()));
    edit(&mut spec);
    let scenario = shared::Scenario::from_spec(spec, "short scenario")
        .unwrap_or_else(|e| panic!("short scenario is invalid: {e}"));
    std::fs::write(dest, scenario.to_toml()).expect("write scenario");
    scenario.ticks()
}

/// A child process killed and reaped when dropped.
pub struct ChildGuard {
    child: Option<Child>,
    name: String,
}

impl ChildGuard {
    /// Starts `cmd` with stdout and stderr captured.
    pub fn spawn(name: &str, cmd: &mut Command) -> Self {
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Self {
            child: Some(child),
            name: name.to_string(),
        }
    }

    /// Process id of the child.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(Child::id).unwrap_or(0)
    }

    /// The child's stdout, to read its lines while it runs (the output of
    /// [`ChildGuard::wait_output`] then has no stdout).
    pub fn take_stdout(&mut self) -> Option<std::process::ChildStdout> {
        self.child.as_mut().and_then(|c| c.stdout.take())
    }

    /// The child's stderr (the output of [`ChildGuard::wait_output`] then
    /// has no stderr); dropping it closes the pipe's reading end.
    pub fn take_stderr(&mut self) -> Option<std::process::ChildStderr> {
        self.child.as_mut().and_then(|c| c.stderr.take())
    }

    /// Sends `sig` to the child.
    pub fn signal(&self, sig: i32) {
        // SAFETY: kill(2) with a pid we own and have not reaped yet.
        unsafe {
            libc::kill(self.pid() as i32, sig);
        }
    }

    /// Waits at most `timeout` for the child to exit; returns its status and
    /// stderr (the child is killed and the test fails on timeout).
    pub fn wait_status(self, timeout: Duration) -> (ExitStatus, String) {
        let out = self.wait_output(timeout);
        (
            out.status,
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    /// Sends SIGTERM and waits at most `timeout`; asserts that the child
    /// stopped on it (exit code 128 + 15, its output shown if not) and
    /// returns its output.
    pub fn terminate(self, timeout: Duration) -> Output {
        self.signal(libc::SIGTERM);
        let name = self.name.clone();
        let out = self.wait_output(timeout);
        exited_with(&format!("{name} on SIGTERM"), &out, 128 + libc::SIGTERM);
        out
    }

    /// Has the child exited (reaping it if so)?
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        self.child
            .as_mut()
            .and_then(|c| c.try_wait().ok().flatten())
    }

    /// Waits at most `timeout` for the child to exit and returns its output;
    /// on timeout the child is killed and the test fails.
    pub fn wait_output(mut self, timeout: Duration) -> Output {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if self.try_wait().is_some() {
                let child = self.child.take().expect("child");
                return child.wait_with_output().expect("collect output");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let child = self.child.take().expect("child");
        // SAFETY: as in `signal`.
        unsafe {
            libc::kill(child.id() as i32, libc::SIGKILL);
        }
        let out = child.wait_with_output().expect("collect output");
        panic!(
            "{} did not finish within {timeout:?}; stderr:\n{}",
            self.name,
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Runs `cmd` to completion (at most `timeout`) and returns its output.
pub fn run(name: &str, cmd: &mut Command, timeout: Duration) -> Output {
    ChildGuard::spawn(name, cmd).wait_output(timeout)
}

/// Files in [`ipc_dirs`] (recursively) whose name contains `prefix`.
pub fn leftover_ipc_files(prefix: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if e.file_name().to_string_lossy().contains(prefix) {
                out.push(p.clone());
            }
            if p.is_dir() {
                walk(&p, prefix, out);
            }
        }
    }
    let mut out = Vec::new();
    for d in ipc_dirs() {
        walk(&d, prefix, &mut out);
    }
    out
}

/// Names of the iceoryx2 services that exist under `prefix`.
pub fn leftover_services(prefix: &str) -> Vec<String> {
    services_under(iox_config(), prefix)
}

/// Names of the services under `prefix` in the namespace of `config`.
pub fn services_under(config: &iceoryx2::config::Config, prefix: &str) -> Vec<String> {
    use iceoryx2::prelude::*;
    let mut out = Vec::new();
    let want = format!("{prefix}/");
    let _ = ipc::Service::list(config, |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(&want) {
            out.push(name);
        }
        CallbackProgression::Continue
    });
    out
}

/// iceoryx2 nodes (alive or dead, not yet cleaned) owned by process `pid`.
pub fn nodes_of_pid(pid: u32) -> usize {
    use iceoryx2::node::NodeView;
    use iceoryx2::prelude::*;
    let mut n = 0;
    let _ = Node::<ipc::Service>::list(iox_config(), |state| {
        let details = match &state {
            NodeState::Alive(v) => v.details().clone(),
            NodeState::Dead(v) => v.details().clone(),
            _ => None,
        };
        if details.is_some_and(|d| d.process_id().value() as u32 == pid) {
            n += 1;
        }
        CallbackProgression::Continue
    });
    n
}

/// Asserts that nothing of the run `prefix` is left: no process with the
/// prefix on its command line, no service under it, no file in the iceoryx2
/// directories that names it.
pub fn assert_nothing_left(prefix: &str) {
    let gone = wait_until(Duration::from_secs(10), || pids_with_arg(prefix).is_empty());
    assert!(
        gone,
        "processes of prefix {prefix} still alive: {:?}",
        pids_with_arg(prefix)
    );
    let clean = wait_until(Duration::from_secs(5), || {
        leftover_services(prefix).is_empty()
    });
    assert!(
        clean,
        "services of prefix {prefix} left behind: {:?}",
        leftover_services(prefix)
    );
    let files = leftover_ipc_files(prefix);
    assert!(
        files.is_empty(),
        "shared-memory files of prefix {prefix} left behind: {files:?}"
    );
}

/// Waits up to `timeout` for `cond` to hold.
pub fn wait_until(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    cond()
}

/// Reads a JSON file (`log.json`, `summary.json`, …); panics naming the file.
pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// Parses a CSV file with a header into its header and rows of fields.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}
