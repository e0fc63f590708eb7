//! `fnnpid bridge --ros2` end to end on loopback: a 3 s realtime run at
//! 1 kHz, the bridge in ROS 2 mode, and `python/ros2_listen.py`, a
//! subscriber written from rmw_zenoh's docs/design.md alone (Zenoh for the
//! transport, rosbags for the type hashes and the CDR). The listener plays
//! the router: it listens on a free loopback port and the bridge connects to
//! it. It must get every JointState in order (the sequence numbers of the
//! attachments continuous, the count that of the states the bridge read),
//! each sample with a well-formed attachment, and the node's and the
//! publishers' liveliness tokens, declared then withdrawn.
//!
//! Needs the workspace binaries and Python with `eclipse-zenoh` and
//! `rosbags` (`python/requirements.txt`); under CI (`CI` set, not `0` or
//! `false`) a missing package fails the test.

use std::collections::HashSet;
use std::process::Command;
use std::time::Duration;

use test_support::{assert_nothing_left, bin, free_port, repo_file, TestEnv, Watched};

/// A domain other than the default, so `--domain` is what puts it there.
const DOMAIN: u32 = 7;

/// Python with `zenoh` and `rosbags`, or why not.
fn python_ready() -> Result<(), String> {
    let py = test_support::python();
    match Command::new(&py)
        .args(["-c", "import zenoh, rosbags.typesys"])
        .output()
    {
        Ok(o) if o.status.success() => Ok(()),
        Ok(o) => Err(format!(
            "{py} lacks a package ({}): pip install -r python/requirements.txt",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("cannot run {py}: {e}")),
    }
}

/// The rest of the first line starting with `start`.
fn field<'a>(lines: &'a [String], start: &str) -> &'a str {
    lines
        .iter()
        .find_map(|l| l.strip_prefix(start))
        .unwrap_or_else(|| panic!("no bridge line `{start}…` in:\n{}", lines.join("\n")))
        .trim()
}

/// `(local, remote)` addresses of the TCP sockets, and the count of UDP
/// sockets, of process `pid` (`/proc/<pid>/fd` and `/proc/net/*`).
fn sockets_of(pid: u32) -> (Vec<(String, String)>, usize) {
    let mut inodes = HashSet::new();
    for fd in std::fs::read_dir(format!("/proc/{pid}/fd"))
        .expect("fds")
        .flatten()
    {
        let link = std::fs::read_link(fd.path()).unwrap_or_default();
        let l = link.to_string_lossy().into_owned();
        if let Some(n) = l.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
            inodes.insert(n.to_string());
        }
    }
    let rows = |table: &str| -> Vec<Vec<String>> {
        let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
        text.lines()
            .skip(1)
            .map(|l| l.split_whitespace().map(str::to_string).collect::<Vec<_>>())
            .filter(|c| c.get(9).is_some_and(|i| inodes.contains(i)))
            .collect()
    };
    let tcp = ["tcp", "tcp6"]
        .iter()
        .flat_map(|t| rows(t))
        .map(|c| (c[1].clone(), c[2].clone()))
        .collect();
    let udp = rows("udp").len() + rows("udp6").len();
    (tcp, udp)
}

/// Is a `/proc/net/tcp{,6}` address (`0100007F:1D27`) on loopback?
fn loopback(addr: &str) -> bool {
    let host = addr.split(':').next().unwrap_or("");
    match host.len() {
        8 => host.ends_with("7F"),
        32 => host == "00000000000000000000000001000000" || host.ends_with("0100007F"),
        _ => false,
    }
}

#[test]
fn a_ros2_subscriber_gets_every_joint_state_in_order_with_attachments_and_tokens() {
    if let Err(why) = python_ready() {
        // Fails under CI (`CI` set, not `0`/`false`), skips elsewhere.
        test_support::missing_prerequisite(&why);
        return;
    }
    let (env, scenario, ticks) = TestEnv::with_short_scenario("ros2bridge", 3.0);
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut cmd = Command::new(test_support::python());
    cmd.arg(repo_file("python/ros2_listen.py"))
        .args(["--listen", &endpoint, "--domain", &DOMAIN.to_string()])
        .args(["--timeout", "150"]);
    let listener = Watched::spawn("ros2_listen.py", &mut cmd);
    listener.wait_for("ros2_listen: listening", Duration::from_secs(60));

    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["bridge", "--prefix", &env.prefix, "--ros2"])
        .args(["--domain", &DOMAIN.to_string(), "--connect", &endpoint]);
    let bridge = Watched::spawn("fnnpid bridge --ros2", &mut cmd);
    bridge.wait_for("waiting for the run", Duration::from_secs(30));
    // The listener subscribes to /fnnpid/state last.
    bridge.wait_for("a subscriber of /fnnpid/state", Duration::from_secs(30));

    // Loopback only: every TCP socket of the bridge on 127.0.0.1 or ::1 at
    // both ends, no UDP socket (no scouting).
    let (tcp, udp) = sockets_of(bridge.pid());
    assert!(!tcp.is_empty(), "the bridge has no TCP socket");
    for (local, remote) in &tcp {
        assert!(
            loopback(local),
            "bridge socket {local} -> {remote}: {tcp:?}"
        );
        let listening = remote.starts_with("00000000:") || remote.starts_with("0000000000000000");
        assert!(
            listening || loopback(remote),
            "{local} -> {remote}: {tcp:?}"
        );
    }
    assert_eq!(udp, 0, "the bridge has UDP sockets");

    test_support::observed_run(&scenario, &env.path("run"), &env.prefix);

    let (code, err, b) = bridge.finish_status(Duration::from_secs(60));
    assert_eq!(code, Some(0), "the bridge failed: {err}\n{}", b.join("\n"));
    let (code, err, py) = listener.finish_status(Duration::from_secs(120));
    let last = py.last().cloned().unwrap_or_default();
    let report: serde_json::Value = serde_json::from_str(&last)
        .unwrap_or_else(|e| panic!("listener's last line is not JSON ({e}): {last}\n{err}"));
    assert_eq!(
        report["errors"],
        serde_json::json!([]),
        "the listener found errors (exit {code:?}): {report}"
    );
    assert_eq!(code, Some(0), "{err}");

    // What the bridge read and published: `published J /joint_states, …` and
    // `state ticks F..=L: F before the bridge joined, G not read in between`.
    let published: Vec<u64> = field(&b, "bridge: ros2 published ")
        .split(", ")
        .map(|p| p.split(' ').next().and_then(|n| n.parse().ok()).expect(p))
        .collect();
    let read = field(&b, "bridge: read ");
    let states = read.split("state ticks ").nth(1).expect(read);
    let (span, rest) = states.split_once(": ").expect(read);
    let (first, last_tick) = span.split_once("..=").expect(span);
    let (first, last_tick): (u64, u64) =
        (first.parse().expect(first), last_tick.parse().expect(span));
    let between: u64 = rest
        .split(" before the bridge joined, ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect(rest);
    let lost = first + between;
    let states_of_run = last_tick + 1;
    assert!(
        states_of_run >= ticks,
        "the bridge read up to state {last_tick} of a {ticks}-tick run"
    );

    // Every JointState the bridge did not lose, in order, at 1 kHz.
    let js = &report["topics"]["/joint_states"];
    let count = js["count"].as_u64().expect("count");
    assert_eq!(
        count,
        states_of_run - lost,
        "JointStates received: {report}"
    );
    assert_eq!(count, published[0], "the bridge published {published:?}");
    assert_eq!(js["seq_first"], 1, "{js}");
    assert_eq!(js["seq_last"].as_u64(), Some(count), "{js}");
    let period = report["joint_states"]["period_ms"]
        .as_f64()
        .expect("period");
    assert!((period - 1.0).abs() < 0.01, "mean stamp period {period} ms");
    for (i, topic) in ["/contact_wrench", "/fnnpid/state"].iter().enumerate() {
        assert_eq!(
            report["topics"][topic]["count"].as_u64(),
            Some(published[i + 1])
        );
    }
    assert_eq!(report["state_ticks"]["first"].as_u64(), Some(first));
    let tele = report["topics"]["/fnnpid/telemetry"]["count"].as_u64();
    assert_eq!(tele, Some(published[4]), "{report}");
    assert!(
        published[4] >= ticks,
        "telemetry published {published:?} of {ticks} ticks"
    );

    // The keys and tokens the listener built from the document and rosbags'
    // hashes are the ones the bridge printed.
    let node = field(&b, "bridge: ros2 node token ");
    assert_eq!(report["tokens"]["node"], node, "{report}");
    assert!(
        node.starts_with(&format!("@ros2_lv/{DOMAIN}/")) && node.ends_with("/NN/%/%/fnnpid_bridge")
    );
    for topic in [
        "/joint_states",
        "/contact_wrench",
        "/fnnpid/state",
        "/fnnpid/command",
        "/fnnpid/telemetry",
    ] {
        let key = field(&b, &format!("bridge: ros2 {topic} key "));
        assert_eq!(report["keys"][topic], key, "{report}");
        let token = field(&b, &format!("bridge: ros2 {topic} token "));
        assert_eq!(report["tokens"]["publishers"][topic], token, "{report}");
    }
    assert_eq!(report["tokens"]["withdrawn"], true);
    eprintln!(
        "ros2 bridge: {count} JointStates of {states_of_run} states ({lost} lost at the bridge), \
         mean period {period:.4} ms; published {published:?}"
    );
    assert_nothing_left(&env.prefix);
}
