//! Read-only and loopback-only: what a Zenoh peer publishes on the run's keys
//! never reaches the run, and the bridge binds only the endpoint named and
//! opens no UDP socket (no multicast scouting).

use std::time::{Duration, Instant};

use shared::msg::{command_flags, JointCommand, PlantState, Telemetry};
use shared::services::{self, Service};
use test_support::{assert_nothing_left, json, observed_run, wait_until, TestEnv};
use zenoh::Wait;

use crate::{bridge, endpoint, free_port, loopback_hex, socket_inodes, sockets};

#[test]
fn nothing_from_the_network_enters_the_run_and_the_bridge_binds_only_its_loopback_endpoint() {
    let (env, scenario, ticks) = TestEnv::with_short_scenario("bridgeiso", 1.5);
    let port = free_port();
    let bridge = bridge(&env, port, 1);

    // Sockets: one TCP listener, on 127.0.0.1:<port>; no UDP socket at all
    // (so no multicast scouting), on IPv4 or IPv6.
    let pid = bridge.pid();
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
                    services::open_existing::<PlantState>(&node, &env.prefix),
                    services::open_existing::<JointCommand>(&node, &env.prefix),
                    services::open_existing::<Telemetry>(&node, &env.prefix),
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

        observed_run(&scenario, &env.path("run"), &env.prefix);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let sent = injector.join().expect("injector");
        assert!(sent > 100, "the peer published {sent} samples");
        let looked = watcher.join().expect("watcher");
        assert!(looked > 0, "the services were never seen");
    });

    // The run took none of it: the local logger saw every tick, no safe stop,
    // no repeated telemetry, and exactly the commands the bridge read from
    // the controller (two observers of the same service agree).
    drop(peer);
    let lines = bridge.finish(Duration::from_secs(60));
    let last = lines
        .iter()
        .find(|l| l.starts_with("bridge: forwarded"))
        .cloned()
        .unwrap_or_default();
    // It waited for the bridge: every state and telemetry sample was read.
    let ticks_read = lines.last().cloned().unwrap_or_default();
    assert!(
        ticks_read.starts_with("bridge: read state ticks 0..=")
            && ticks_read.contains("telemetry ticks 0..=")
            && ticks_read
                .matches("0 before the bridge joined, 0 not read in between")
                .count()
                == 2,
        "{ticks_read}"
    );
    let read: Vec<u64> = last
        .rsplit_once("(of ")
        .map(|(_, r)| {
            r.split(|c: char| !c.is_ascii_digit())
                .filter_map(|n| n.parse().ok())
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(read.len(), 3, "the bridge's last line: {last}");
    let log = json(&env.path("run").join("log.json"));
    assert_eq!(log["ticks_logged"], ticks, "{log}");
    assert_eq!(log["end"], "last-tick", "{log}");
    assert!(log["safe_stop_tick"].is_null(), "{log}");
    assert_eq!(log["out_of_order"], 0, "{log}");
    assert_eq!(log["state_lost"], 0, "{log}");
    assert_eq!(log["command_samples"], read[1], "{log}\nbridge: {last}");
    assert!(read[1] <= ticks, "{last}");
    assert_nothing_left(&env.prefix);
}
