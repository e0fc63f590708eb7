//! Read-only and loopback-only: what a Zenoh peer publishes on the run's keys
//! never reaches the run, and the bridge binds only the endpoint named and
//! opens no UDP socket (no multicast scouting).

use std::collections::HashSet;
use std::time::{Duration, Instant};

use shared::msg::{command_flags, JointCommand, PlantState, Telemetry};
use shared::services::{self, Service};
use test_support::{assert_nothing_left, json, wait_until, TestEnv};
use zenoh::Wait;

use crate::{bridge, endpoint, free_port, realtime_run, scenario};

/// Socket inodes of process `pid`.
fn socket_inodes(pid: u32) -> HashSet<u64> {
    let mut out = HashSet::new();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return out;
    };
    for fd in fds.flatten() {
        let Ok(link) = std::fs::read_link(fd.path()) else {
            continue;
        };
        let l = link.to_string_lossy();
        if let Some(n) = l.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
            if let Ok(n) = n.parse() {
                out.insert(n);
            }
        }
    }
    out
}

/// Rows `(local address, remote address, state)` of `/proc/net/<table>`
/// whose socket is one of `inodes` (addresses as the kernel writes them).
fn sockets(table: &str, inodes: &HashSet<u64>) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split_whitespace().collect();
            let inode: u64 = c.get(9)?.parse().ok()?;
            inodes
                .contains(&inode)
                .then(|| (c[1].to_string(), c[2].to_string(), c[3].to_string()))
        })
        .collect()
}

/// `127.0.0.1:<port>` as `/proc/net/tcp` writes it (little-endian host).
fn loopback_hex(port: u16) -> String {
    format!("0100007F:{port:04X}")
}

#[test]
fn nothing_from_the_network_enters_the_run_and_the_bridge_binds_only_its_loopback_endpoint() {
    let env = TestEnv::new("bridgeiso");
    let (scenario, ticks) = scenario(&env, 1.5);
    let port = free_port();
    let bridge = bridge(&env, port, 1);

    // Sockets: one TCP listener, on 127.0.0.1:<port>; no UDP socket at all
    // (so no multicast scouting), on IPv4 or IPv6.
    let pid = bridge.child.pid();
    let inodes = socket_inodes(pid);
    let tcp: Vec<_> = sockets("tcp", &inodes)
        .into_iter()
        .chain(sockets("tcp6", &inodes))
        .collect();
    let listening: Vec<_> = tcp.iter().filter(|s| s.2 == "0A").collect();
    assert_eq!(
        listening.len(),
        1,
        "listening sockets of the bridge: {tcp:?}"
    );
    assert_eq!(listening[0].0, loopback_hex(port), "{tcp:?}");
    let udp: Vec<_> = sockets("udp", &inodes)
        .into_iter()
        .chain(sockets("udp6", &inodes))
        .collect();
    assert!(udp.is_empty(), "the bridge has UDP sockets: {udp:?}");

    // A peer connects and publishes, on the run's own keys, what the plant
    // and the logger would take for a safe stop and a jump of the state.
    let peer = bridge::session::open(&[], &[endpoint(port)]).expect("peer session");
    assert!(
        wait_until(Duration::from_secs(20), || peer
            .info()
            .peers_zid()
            .wait()
            .count()
            > 0),
        "the peer did not connect"
    );
    let put = |service: Service, bytes: &[u8]| {
        peer.put(bridge::keys::data(&env.prefix, service), bytes.to_vec())
            .wait()
            .expect("put");
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        let injector = scope.spawn(|| {
            let mut n = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let c = JointCommand {
                    tick: n,
                    stamp_ns: shared::clock::now_ns(),
                    tau: [1e6, -1e6],
                    flags: command_flags::SAFE_STOP | command_flags::FINAL,
                    ..JointCommand::default()
                };
                put(Service::Command, c.as_bytes());
                let s = PlantState {
                    tick: n,
                    q: [9.0, 9.0],
                    ..PlantState::default()
                };
                put(Service::State, s.as_bytes());
                put(Service::Telemetry, Telemetry::default().as_bytes());
                n += 1;
                std::thread::sleep(Duration::from_millis(2));
            }
            n
        });

        // While it does, each service keeps its one publisher: the run's own.
        let watcher = scope.spawn(|| {
            let node = services::node("bridgeisotest").expect("node");
            let start = Instant::now();
            let mut looked = 0;
            while !stop.load(std::sync::atomic::Ordering::Relaxed)
                && start.elapsed() < Duration::from_secs(120)
            {
                if let (Ok(st), Ok(cm), Ok(te)) = (
                    services::open_existing::<PlantState>(&node, &env.prefix, Service::State),
                    services::open_existing::<JointCommand>(&node, &env.prefix, Service::Command),
                    services::open_existing::<Telemetry>(&node, &env.prefix, Service::Telemetry),
                ) {
                    for (name, pubs) in [
                        ("state", services::peers(&st).0),
                        ("command", services::peers(&cm).0),
                        ("telemetry", services::peers(&te).0),
                    ] {
                        assert!(pubs <= 1, "`{name}` has {pubs} publishers");
                    }
                    looked += 1;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            looked
        });

        realtime_run(&env, &scenario, &env.path("run"));
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let sent = injector.join().expect("injector");
        assert!(sent > 100, "the peer published {sent} samples");
        let looked = watcher.join().expect("watcher");
        assert!(looked > 0, "the services were never seen");
    });

    // The run took none of it: the local logger saw exactly the controller's
    // commands, no safe stop, every tick.
    let log = json(&env.path("run").join("log.json"));
    assert_eq!(log["ticks_logged"], ticks, "{log}");
    assert_eq!(log["end"], "last-tick", "{log}");
    assert!(log["safe_stop_tick"].is_null(), "{log}");
    assert_eq!(log["command_samples"], ticks, "{log}");
    assert_eq!(log["state_lost"], 0, "{log}");
    let summary = json(&env.path("run").join("summary.json"));
    assert_eq!(summary["outcome"], "completed", "{summary}");
    drop(peer);
    let (b, b_err) = bridge.child.wait_status(Duration::from_secs(60));
    assert!(b.success(), "the bridge failed ({b}):\n{b_err}");
    assert_nothing_left(&env.prefix);
}
