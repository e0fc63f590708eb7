//! A subscriber joins or leaves mid-run: what it costs the publisher, and
//! that the loops' `update_connections()` ahead of the tick keeps that cost
//! out of the tick's own `send()`.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use shared::msg::Telemetry;
use shared::services::{self, Ipc, Service};
use test_support::{assert_nothing_left, TestEnv};

use crate::{serial, SPY_BUFFER};
use shared::process::now_ns;

/// iceoryx2 updates a publisher's connections inside `send` when a
/// subscriber joins or leaves. The loops call `update_connections()` ahead of
/// each tick so that the tick's own `send()` does not pay for it: measure what
/// a join and a leave cost one `send`, and assert, within the same run (so a
/// slow or noisy machine slows both sides alike), that
///
/// * after `update_connections()` the tick's `send()` costs at most half of
///   the `send()` that pays the leave itself (or stays within a few steady
///   sends): if the work moved back into `send`, the two would be equal;
/// * a leave costs less on the realtime services' buffer (2048) than on the
///   lockstep one (16384), the reason the realtime services are sized apart.
///
/// `--nocapture` prints the table; it is also written to
/// `$TMPDIR/fnnpid-join-cost.txt`.
#[test]
fn a_subscriber_leaving_is_paid_in_update_connections_not_in_the_ticks_send() {
    let _serial = serial();
    let mut report = String::new();
    // p50 of `update_connections()` after a leave, per service max buffer.
    let mut update_p50 = Vec::new();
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
            assert!(
                2 * a50 <= l50 || a50 <= 4 * s50 + 2_000,
                "the cost of a leave is back in the tick's send(): after update_connections() \
                 the send takes p50 {a50} ns, the send that pays the leave {l50} ns, a steady \
                 send {s50} ns\n{line}"
            );
            update_p50.push((service_max, joiner_buffer, u50));
        }
        drop((keep, other_factory, other, publisher, factory, node));
        assert_nothing_left(&env.prefix);
    }
    std::fs::write(std::env::temp_dir().join("fnnpid-join-cost.txt"), &report).ok();
    let p50s = |max: usize| {
        update_p50
            .iter()
            .filter(move |(m, _, _)| *m == max)
            .map(|(_, _, u)| *u)
    };
    // The slower realtime case against the faster lockstep one.
    let realtime = p50s(2_048).max().expect("2048 measured");
    let lockstep = p50s(SPY_BUFFER).min().expect("lockstep buffer measured");
    assert!(
        2 * realtime < lockstep,
        "a leave should cost much less on the realtime buffer (2048: p50 {realtime} ns, \
         the larger of its two joiner buffers) than on the lockstep one ({SPY_BUFFER}: p50 \
         {lockstep} ns, the smaller)\n{report}"
    );
}
