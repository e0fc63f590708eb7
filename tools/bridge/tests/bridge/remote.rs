//! The far side receives every tick (or every N-th) in order, and a remote
//! logger's folder accounts for every tick like the local logger's.

use std::process::Command;
use std::time::Duration;

use test_support::{assert_nothing_left, bin, json, observed_run, ChildGuard, TestEnv};

use crate::{
    bridge, contract_example, endpoint, free_port, printed_ticks, python_subscriber, socket_inodes,
    sockets, Watched,
};

/// `logger --zenoh` of `env`'s run into `dir` (created).
fn remote_logger(
    env: &TestEnv,
    scenario: &std::path::Path,
    dir: &std::path::Path,
    port: u16,
) -> ChildGuard {
    std::fs::create_dir_all(dir).expect("remote run folder");
    let mut cmd = Command::new(bin("logger"));
    cmd.arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(dir)
        .args(["--prefix", &env.prefix, "--zenoh", &endpoint(port)]);
    ChildGuard::spawn("remote logger", &mut cmd)
}

/// Starts the far side (the contract's Python example, then a remote logger)
/// and waits until the bridge sees the subscriptions of both: the example
/// subscribes to telemetry only, the logger to state last.
fn far_side(
    env: &TestEnv,
    bridge: &Watched,
    port: u16,
    scenario: &std::path::Path,
) -> Option<(Watched, ChildGuard)> {
    let script = contract_example(env.dir.path())?;
    let python = python_subscriber(&script, env, port);
    let telemetry = format!("a subscriber of fnnpid/{}/telemetry", env.prefix);
    bridge.wait_for(&telemetry, Duration::from_secs(30));
    let logger = remote_logger(env, scenario, &env.path("remote"), port);
    let state = format!("a subscriber of fnnpid/{}/state", env.prefix);
    bridge.wait_for(&state, Duration::from_secs(30));
    Some((python, logger))
}

/// Waits for the far side and the bridge to end by themselves; returns the
/// lines of the Python subscriber and of the bridge.
fn finish(bridge: Watched, python: Watched, logger: ChildGuard) -> (Vec<String>, Vec<String>) {
    let py = python.finish(Duration::from_secs(60));
    let (l, l_err) = logger.wait_status(Duration::from_secs(60));
    assert!(l.success(), "the remote logger failed ({l}):\n{l_err}");
    (py, bridge.finish(Duration::from_secs(60)))
}

#[test]
fn a_remote_subscriber_gets_every_tick_in_order_and_the_remote_folder_equals_the_local_one() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("bridgeall", 1.5);
    let port = free_port();
    let bridge = bridge(&env, port, 1);
    let Some((python, logger)) = far_side(&env, &bridge, port, &scenario) else {
        return;
    };
    // The far side listens nowhere and has no UDP socket: it only connects.
    let inodes = socket_inodes(logger.pid());
    for table in ["tcp", "tcp6"] {
        let listening: Vec<_> = sockets(table, &inodes)
            .into_iter()
            .filter(|s| s.2 == "0A")
            .collect();
        assert!(
            listening.is_empty(),
            "the remote logger listens: {listening:?}"
        );
    }
    for table in ["udp", "udp6"] {
        let udp = sockets(table, &inodes);
        assert!(udp.is_empty(), "the remote logger has UDP sockets: {udp:?}");
    }
    let local = env.path("local");
    observed_run(&scenario, &local, &env.prefix);
    let (py, bridge_lines) = finish(bridge, python, logger);

    // Every telemetry tick, in order, decoded by the page's example alone.
    let got = printed_ticks(&py);
    let want: Vec<u64> = (0..ticks).collect();
    assert_eq!(
        got.len(),
        want.len(),
        "ticks received by the Python subscriber"
    );
    assert_eq!(got, want, "every tick, in order");
    assert!(
        bridge_lines
            .iter()
            .any(|l| l.contains(&format!("{ticks} telemetry samples"))),
        "{bridge_lines:?}"
    );

    // The remote folder accounts for every tick, and holds what the local
    // logger wrote.
    let remote = env.path("remote");
    let (r, l) = (
        json(&remote.join("log.json")),
        json(&local.join("log.json")),
    );
    for log in [&r, &l] {
        let (logged, lost) = (log["ticks_logged"].as_u64(), log["ticks_lost"].as_u64());
        assert_eq!(log["ticks"].as_u64(), Some(ticks), "{log}");
        assert_eq!(logged.zip(lost).map(|(a, b)| a + b), Some(ticks), "{log}");
    }
    assert_eq!(r["ticks_lost"], 0, "loopback loses nothing: {r}");
    assert_eq!(r["end"], "last-tick", "{r}");
    assert!(r.get("decimation").is_none(), "{r}");
    for f in ["ticks.csv", "telemetry.csv", "gaps.csv"] {
        let a = std::fs::read_to_string(remote.join(f)).expect(f);
        let b = std::fs::read_to_string(local.join(f)).expect(f);
        if a != b {
            let first = a.lines().zip(b.lines()).position(|(x, y)| x != y);
            panic!(
                "{f} of the remote logger differs from the local one: {} against {} lines, \
                 first difference at line {first:?}; local log.json {l}, remote {r}",
                a.lines().count(),
                b.lines().count(),
            );
        }
    }
    assert_eq!(r["state_samples"], l["state_samples"]);
    assert_eq!(r["command_samples"], l["command_samples"]);
    assert_nothing_left(&env.prefix);
}

#[test]
fn every_n_sends_every_n_th_tick_in_order_and_the_remote_logger_accounts_for_the_rest() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("bridgeevery", 1.0);
    let every = 7;
    let port = free_port();
    let bridge = bridge(&env, port, every);
    let Some((python, logger)) = far_side(&env, &bridge, port, &scenario) else {
        return;
    };
    // The monitor shows the bridged run too (a snapshot, no terminal).
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["monitor", "--once", "--wait", "60s", "--for", "300ms"])
        .args(["--zenoh", &endpoint(port), "--prefix", &env.prefix]);
    let monitor = ChildGuard::spawn("fnnpid monitor --zenoh", &mut cmd);
    observed_run(&scenario, &env.path("local"), &env.prefix);
    let (py, _) = finish(bridge, python, logger);
    let m = monitor.wait_output(Duration::from_secs(60));
    let text = String::from_utf8_lossy(&m.stdout);
    assert!(
        m.status.success(),
        "fnnpid monitor --zenoh failed ({}): {}",
        m.status,
        String::from_utf8_lossy(&m.stderr)
    );
    assert!(
        text.contains(&format!("source Zenoh fnnpid/{}/*", env.prefix)) && text.contains("tick "),
        "{text}"
    );

    let mut want: Vec<u64> = (0..ticks).filter(|k| k % every == 0).collect();
    if (ticks - 1) % every != 0 {
        want.push(ticks - 1); // the last tick (FINAL) always
    }
    assert_eq!(
        printed_ticks(&py),
        want,
        "every {every}-th tick and the last, in order"
    );

    let r = json(&env.path("remote").join("log.json"));
    let (logged, lost) = (
        r["ticks_logged"].as_u64().unwrap_or(0),
        r["ticks_lost"].as_u64().unwrap_or(0),
    );
    assert_eq!(logged + lost, ticks, "{r}");
    assert_eq!(logged, want.len() as u64, "{r}");
    assert_eq!(r["decimation"]["every"], every, "{r}");
    assert_eq!(
        r["decimation"]["ticks_not_sent"],
        ticks - want.len() as u64,
        "{r}"
    );
    assert_eq!(r["end"], "last-tick", "{r}");
    // The ticks not sent are written as gaps, one between each two sent.
    let gaps = std::fs::read_to_string(env.path("remote").join("gaps.csv")).expect("gaps.csv");
    let rows: Vec<&str> = gaps.lines().skip(1).collect();
    let between = want.windows(2).filter(|w| w[1] > w[0] + 1).count();
    assert_eq!(rows.len(), between, "{gaps}");
    assert_eq!(rows[0], format!("1,{},{}", every - 1, every - 1));
    assert_nothing_left(&env.prefix);
}
