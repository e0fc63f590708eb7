//! `fnnpid monitor` in a real terminal: tmux runs it (`new-session -x 120 -y
//! 40`), `send-keys` types, `capture-pane -p` reads the screen, against a real
//! realtime run under `fnnpid run`. The monitor must show the run (prefix,
//! ticks advancing, force), say when it ends and keep the view, list it when
//! started without a prefix, never publish (each service keeps its one
//! publisher, the run logs every tick), and let the run's services go when the
//! run ends. tmux is a prerequisite (`.ci/run` installs it).

use std::cell::RefCell;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::{self};
use test_support::{
    assert_nothing_left, bin, child_pids, fnnpid_run, json, leftover_services,
    missing_prerequisite, pid_alive, run, short_scenario, succeeded, wait_until, ChildGuard,
    TestEnv,
};

/// A private tmux server (its own socket), killed with all its sessions when
/// dropped, also when the test fails; then every monitor it ran must be gone
/// (one still there after 5 s is killed, and the test that did not already
/// fail fails).
struct Tmux {
    socket: String,
    monitors: RefCell<Vec<u32>>,
}

impl Tmux {
    /// A tmux server of the test `env`'s own (socket `<prefix>-tmux`); `None`
    /// after [`missing_prerequisite`] when tmux is not installed.
    fn for_test(env: &TestEnv) -> Option<Self> {
        let ok = Command::new("tmux")
            .arg("-V")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            missing_prerequisite("tmux is not installed (apt-get install tmux)");
        }
        ok.then(|| Self {
            socket: format!("{}-tmux", env.prefix),
            monitors: RefCell::new(Vec::new()),
        })
    }

    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.env("TERM", "xterm-256color").arg("-L").arg(&self.socket);
        c
    }

    /// A detached 120×40 session running `shell` (it stays open after the
    /// command, so its last screen can be read); returns the pid of the
    /// command (the pane's shell's child).
    fn session(&self, name: &str, shell: &str) -> u32 {
        let out = self
            .cmd()
            .args(["new-session", "-d", "-x", "120", "-y", "40", "-s", name])
            .arg(format!("{shell}; echo monitor-exited-$?; sleep 600"))
            .output()
            .expect("tmux new-session");
        assert!(
            out.status.success(),
            "tmux new-session: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let pane = self
            .cmd()
            .args(["list-panes", "-t", name, "-F", "#{pane_pid}"])
            .output()
            .expect("tmux list-panes");
        let shell: u32 = String::from_utf8_lossy(&pane.stdout)
            .trim()
            .parse()
            .expect("pane pid");
        let mut child = None;
        wait_until(Duration::from_secs(10), || {
            child = child_pids(shell).first().copied();
            child.is_some()
        });
        let pid = child.expect("the pane's command started");
        self.monitors.borrow_mut().push(pid);
        pid
    }

    /// Kills the server and its sessions: their terminals go away.
    fn kill_server(&self) {
        let _ = self.cmd().arg("kill-server").stderr(Stdio::null()).status();
    }

    /// The monitors started that are still alive 5 s after their terminals went.
    fn survivors(&self) -> Vec<u32> {
        self.kill_server();
        let alive = || -> Vec<u32> {
            self.monitors
                .borrow()
                .iter()
                .copied()
                .filter(|&p| pid_alive(p))
                .collect()
        };
        wait_until(Duration::from_secs(5), || alive().is_empty());
        alive()
    }

    fn screen(&self, name: &str) -> String {
        let out = self
            .cmd()
            .args(["capture-pane", "-p", "-t", name])
            .output()
            .expect("tmux capture-pane");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn keys(&self, name: &str, keys: &str) {
        let ok = self
            .cmd()
            .args(["send-keys", "-t", name, keys])
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "tmux send-keys {keys}");
    }

    /// Waits up to `timeout` for the screen of `name` to satisfy `cond`;
    /// fails with the screen when it does not.
    fn wait_for(&self, name: &str, what: &str, timeout: Duration, cond: impl Fn(&str) -> bool) {
        let seen = wait_until(timeout, || cond(&self.screen(name)));
        assert!(
            seen,
            "{what}: not on the screen of `{name}`:\n{}",
            self.screen(name)
        );
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").stderr(Stdio::null()).status();
    }
}

/// The number after `tick ` in the header.
fn tick_on(screen: &str) -> Option<u64> {
    let at = screen.find("│tick ")? + "│tick ".len();
    screen[at..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

fn monitor_cmd(args: &str) -> String {
    format!("{} monitor {args}", bin("fnnpid").display())
}

/// Publishers of the run's three services now, read with a node of the
/// test's own (a port factory only: no port).
fn publishers(prefix: &str) -> [usize; 3] {
    let node = services::node("monitor-test").expect("node");
    let state = services::open_existing::<PlantState>(&node, prefix);
    let command = services::open_existing::<JointCommand>(&node, prefix);
    let telemetry = services::open_existing::<Telemetry>(&node, prefix);
    match (state, command, telemetry) {
        (Ok(s), Ok(c), Ok(t)) => [
            services::peers(&s).0,
            services::peers(&c).0,
            services::peers(&t).0,
        ],
        _ => [0; 3],
    }
}

fn start_run(scenario: &Path, dir: &Path, prefix: &str) -> ChildGuard {
    ChildGuard::spawn(
        "fnnpid run",
        fnnpid_run("realtime", scenario, dir, prefix).arg("--no-report"),
    )
}

#[test]
fn the_monitor_shows_a_live_run_and_its_end_and_the_lister_lists_it() {
    let env = TestEnv::new("monitor");
    let Some(tmux) = Tmux::for_test(&env) else {
        return;
    };
    let prefix = env.prefix.as_str();
    let scenario = env.path("scenario.toml");
    let ticks = short_scenario(&scenario, 4.0, None);

    // Before the run: the monitor says there is none, and waits.
    tmux.session("view", &monitor_cmd(&format!("--prefix {prefix}")));
    tmux.wait_for("view", "no run yet", Duration::from_secs(20), |s| {
        s.contains(&format!("No run with prefix {prefix} on this machine"))
    });
    assert!(
        leftover_services(prefix).is_empty(),
        "a waiting monitor created a service"
    );

    let dir = env.path("run");
    let run_child = start_run(&scenario, &dir, prefix);
    tmux.wait_for("view", "the live run", Duration::from_secs(30), |s| {
        s.contains(&format!(
            "prefix {prefix}  LIVE  mode realtime  law fnn-pid"
        )) && tick_on(s).is_some()
    });
    let first = tick_on(&tmux.screen("view")).expect("tick");
    tmux.wait_for("view", "ticks advancing", Duration::from_secs(10), |s| {
        tick_on(s).is_some_and(|k| k > first)
    });
    let screen = tmux.screen("view");
    assert!(
        screen.contains("force f_n") && screen.contains(" N vs set-point f_ref"),
        "{screen}"
    );
    assert!(screen.contains("rt granted: controller "), "{screen}");

    // A plain snapshot for scripts, while the run is live.
    let once = run(
        "fnnpid monitor --once",
        Command::new(bin("fnnpid"))
            .args(["monitor", "--once", "--for", "300ms", "--prefix", prefix]),
        Duration::from_secs(30),
    );
    let text = String::from_utf8_lossy(&once.stdout);
    assert!(
        once.status.success() && text.contains("LIVE") && text.contains("lateness per second"),
        "{text}"
    );

    // Started without a prefix: the list shows the run; its number opens it.
    tmux.session("list", &monitor_cmd(""));
    tmux.wait_for(
        "list",
        "the run in the list",
        Duration::from_secs(20),
        |s| s.contains("live runs on this machine") && s.contains(prefix) && s.contains("realtime"),
    );
    let row = tmux
        .screen("list")
        .lines()
        .position(|l| l.contains(prefix))
        .expect("row");
    let number: String = tmux
        .screen("list")
        .lines()
        .nth(row)
        .unwrap_or_default()
        .chars()
        .filter(char::is_ascii_digit)
        .take(1)
        .collect();
    tmux.keys("list", &number);
    tmux.wait_for("list", "the picked run", Duration::from_secs(20), |s| {
        s.contains(&format!("fnnpid monitor: {prefix}")) && s.contains("LIVE")
    });

    // Two monitors take the services' last subscriber slots: a third one
    // says so (and would join once one closes).
    let third = run(
        "fnnpid monitor --once (third)",
        Command::new(bin("fnnpid")).args(["monitor", "--once", "--wait", "1s", "--prefix", prefix]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&third.stderr);
    assert_eq!(third.status.code(), Some(1), "{err}");
    assert!(err.contains("has no subscriber slot left"), "{err}");

    // Observers only: every service still has exactly its one publisher.
    assert_eq!(
        publishers(prefix),
        [1, 1, 1],
        "publishers of state, command, telemetry"
    );

    succeeded(
        "fnnpid run",
        &run_child.wait_output(Duration::from_secs(60)),
    );
    for session in ["view", "list"] {
        tmux.wait_for(
            session,
            "the end of the run",
            Duration::from_secs(20),
            |s| s.contains("Run ended (completed) at tick") && s.contains("force f_n"),
        );
    }
    // The run's own accounting is whole: the monitors cost it no tick.
    let log = json(&dir.join("log.json"));
    assert_eq!(log["ticks_logged"].as_u64(), Some(ticks), "{log}");
    // The ended monitors hold nothing of the run: its services are gone.
    assert!(
        wait_until(Duration::from_secs(10), || leftover_services(prefix)
            .is_empty()),
        "services left while the monitors show the ended run: {:?}",
        leftover_services(prefix)
    );

    // q quits and gives the terminal back (exit status 0).
    for session in ["view", "list"] {
        tmux.keys(session, "q");
        tmux.wait_for(
            session,
            "the monitor's exit",
            Duration::from_secs(10),
            |s| s.contains("monitor-exited-0"),
        );
    }
    drop(tmux);
    assert_nothing_left(prefix);
}

#[test]
fn without_a_terminal_or_a_run_the_monitor_says_so() {
    let env = TestEnv::new("monitor-none");
    let out = run(
        "fnnpid monitor",
        Command::new(bin("fnnpid")).args(["monitor", "--prefix", &env.prefix]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("stdout is not one; use --once"), "{err}");

    let out = run(
        "fnnpid monitor --once",
        Command::new(bin("fnnpid")).args([
            "monitor",
            "--once",
            "--wait",
            "300ms",
            "--prefix",
            &env.prefix,
        ]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "no run with prefix {} on this machine; live runs: ",
            env.prefix
        )),
        "{err}"
    );
    assert_nothing_left(&env.prefix);
}

#[test]
fn a_monitor_whose_terminal_goes_away_exits() {
    let env = TestEnv::new("monitor-hup");
    let Some(tmux) = Tmux::for_test(&env) else {
        return;
    };
    // One waiting for a run, one listing: both block on their terminal.
    let view = tmux.session("view", &monitor_cmd(&format!("--prefix {}", env.prefix)));
    let list = tmux.session("list", &monitor_cmd(""));
    tmux.wait_for("view", "the waiting view", Duration::from_secs(20), |s| {
        s.contains("No run with prefix")
    });
    tmux.wait_for("list", "the list", Duration::from_secs(20), |s| {
        s.contains("live runs on this machine")
    });
    // The sessions go (as when a tmux server or an ssh link dies): the
    // monitors must exit, not spin on a terminal reading end-of-file.
    assert_eq!(
        tmux.survivors(),
        Vec::<u32>::new(),
        "monitors {view} and {list}"
    );
    drop(tmux);
    assert_nothing_left(&env.prefix);
}
