//! A subscriber joins or leaves mid-run: what it costs the publisher, and
//! that the loops' `update_connections()` ahead of the tick keeps that cost
//! out of the tick's own `send()`.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use shared::msg::Telemetry;
use shared::services::{self, Ipc, Service};
use test_support::{assert_nothing_left, TestEnv};

use crate::{now_ns, serial, SPY_BUFFER};

/// iceoryx2 updates a publisher's connections inside `send` when a
/// subscriber joins or leaves: measure what that costs one `send`.
#[test]
fn cost_of_a_subscriber_joining_or_leaving_is_measured() {
    let _serial = serial();
    let mut report = String::new();
    // The cost of a leave is iceoryx2 walking the leaving connection's list of
    // the publisher's samples, so it grows with the service's largest receive
    // buffer (which sizes the data segment), not with the leaver's own buffer.
    for service_max in [256, 2_048, SPY_BUFFER] {
        let env = TestEnv::new(&format!("joincost{service_max}"));
        let node = services::node("fault-pub").unwrap();
        let factory = services::open_telemetry(&node, &env.prefix, service_max).unwrap();
        let publisher: Publisher<Ipc, Telemetry, ()> =
            services::publisher(&factory, &env.prefix, Service::Telemetry).unwrap();
        let other = services::node("fault-sub").unwrap();
        let other_factory = services::open_telemetry(&other, &env.prefix, service_max).unwrap();
        let keep =
            services::subscriber(&other_factory, &env.prefix, Service::Telemetry, 2).unwrap();
        for joiner_buffer in [2, service_max] {
            let time_send = || {
                let t0 = now_ns();
                publisher.send_copy(Telemetry::default()).unwrap();
                now_ns() - t0
            };
            let mut steady = Vec::new();
            let mut join = Vec::new();
            let mut leave = Vec::new();
            // What the loops do (`runtime.connection_lead_ns`): update the
            // connections before the tick, then the tick's send.
            let mut update = Vec::new();
            let mut send_after_update = Vec::new();
            for _ in 0..30 {
                let sub = services::subscriber(
                    &other_factory,
                    &env.prefix,
                    Service::Telemetry,
                    joiner_buffer,
                )
                .unwrap();
                publisher.send_copy(Telemetry::default()).unwrap();
                drop(sub);
                let t0 = now_ns();
                publisher.update_connections().unwrap();
                update.push(now_ns() - t0);
                send_after_update.push(time_send());
                while keep.receive().ok().flatten().is_some() {}
            }
            for _ in 0..30 {
                for _ in 0..50 {
                    steady.push(time_send());
                    while keep.receive().ok().flatten().is_some() {}
                }
                let sub = services::subscriber(
                    &other_factory,
                    &env.prefix,
                    Service::Telemetry,
                    joiner_buffer,
                )
                .unwrap();
                join.push(time_send());
                drop(sub);
                leave.push(time_send());
            }
            let med = |v: &mut Vec<u64>| {
                v.sort_unstable();
                (v[v.len() / 2], v[v.len() - 1])
            };
            let (s50, smax) = med(&mut steady);
            let (j50, jmax) = med(&mut join);
            let (l50, lmax) = med(&mut leave);
            let (u50, umax) = med(&mut update);
            let (a50, amax) = med(&mut send_after_update);
            let line = format!(
                "service max buffer {service_max}, subscriber buffer {joiner_buffer}: send() steady p50 {s50} ns max {smax} ns; first send after a subscriber joins p50 {j50} ns max {jmax} ns; after one leaves p50 {l50} ns max {lmax} ns; with update_connections() first: update p50 {u50} ns max {umax} ns, then send p50 {a50} ns max {amax} ns"
            );
            eprintln!("{line}");
            report.push_str(&line);
            report.push('\n');
            assert_eq!(join.len(), 30);
            assert_eq!(leave.len(), 30);
            assert_eq!(send_after_update.len(), 30);
        }
        drop((keep, other_factory, other, publisher, factory, node));
        assert_nothing_left(&env.prefix);
    }
    std::fs::write(std::env::temp_dir().join("fnnpid-join-cost.txt"), report).ok();
}
