//! A subscriber joins or leaves mid-run: the loops' `update_connections()`
//! ahead of the tick keeps what that costs the publisher out of the tick's
//! own `send()`, and the subscriber that stays loses nothing; a plant sizes
//! its services for its mode, which is what makes a leave cheaper on a clock.

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::{self, Ipc};
use test_support::{assert_nothing_left, leftover_services, wait_until, TestEnv};

use crate::{case, serial, start, Spy, SPY_BUFFER};
use shared::process::now_ns;

/// Sends after a subscriber left, for each measured figure.
const ROUNDS: usize = 30;

/// The bound on the median `send()` after `update_connections()`: at least
/// this (ns), whatever the same run's steady send costs.
const SEND_FLOOR_NS: u64 = 100_000;

/// ... and at least this many times the same run's steady median send.
const SEND_STEADY_FACTOR: u64 = 50;

/// iceoryx2 updates a publisher's connections inside `send` when a
/// subscriber joins or leaves, and a leave walks the publisher's data
/// segment, which grows with the service's largest receive buffer: on the
/// lockstep services (16384) that cost sat inside the tick's `send()`. The
/// loops now call `update_connections()` ahead of each tick
/// (`runtime.connection_lead_ns`); this test does the same and asserts that
/// the tick's `send()` that follows stays cheap: its median over [`ROUNDS`]
/// leaves is below `max(100 µs, 50 × the same run's steady median send)`.
///
/// Why this cannot flake on a noisy 2-core VM: the figure is a median, so
/// half of the 30 sends (each 1-3 µs here) would have to be preempted for
/// over 100 µs each to cross it, and a machine slow as a whole raises the
/// bound with the steady sends (0.2-0.4 µs here) measured in the same run.
/// Why it would have failed before the fix: then every send after a leave
/// paid the walk, which is the figure `after one leaves` of the same run
/// (0.3-0.4 ms median on the 16384 buffer on this VM, 3-4 times the floor,
/// and more under load); only the smaller buffers' leaves (30-60 µs) are
/// below it, which is why the lockstep size is measured.
///
/// Behaviour and counts asserted besides: a subscriber that stays receives
/// every sample sent while others join and leave, and a subscriber that joins
/// receives the very next send.
///
/// `--nocapture` prints the figures; they are also written to
/// `$TMPDIR/fnnpid-join-cost.txt`.
#[test]
fn a_subscriber_leaving_is_paid_in_update_connections_not_in_the_ticks_send() {
    let _serial = serial();
    let mut report = String::new();
    for service_max in [256, 2_048, SPY_BUFFER] {
        let env = TestEnv::new(&format!("joincost{service_max}"));
        let node = services::node("fault-pub").unwrap();
        let factory = services::open::<Telemetry>(&node, &env.prefix, service_max).unwrap();
        let publisher: Publisher<Ipc, Telemetry, ()> =
            services::publisher(&factory, &env.prefix).unwrap();
        let other = services::node("fault-sub").unwrap();
        let other_factory = services::open::<Telemetry>(&other, &env.prefix, service_max).unwrap();
        let keep = services::subscriber(&other_factory, &env.prefix, 2).unwrap();
        let (mut sent, mut kept) = (0usize, 0usize);
        let mut send = || {
            let t0 = now_ns();
            publisher.send_copy(Telemetry::default()).unwrap();
            sent += 1;
            now_ns() - t0
        };
        // The subscriber that stays takes each sample as it comes.
        let mut take = || {
            while keep.receive().ok().flatten().is_some() {
                kept += 1;
            }
        };
        let joiner =
            |buffer: usize| services::subscriber(&other_factory, &env.prefix, buffer).unwrap();
        for joiner_buffer in [2, service_max] {
            let mut steady = Vec::new();
            let mut join = Vec::new();
            let mut leave = Vec::new();
            // What the loops do: update the connections before the tick, then
            // the tick's send.
            let mut update = Vec::new();
            let mut send_after_update = Vec::new();
            for _ in 0..ROUNDS {
                let sub = joiner(joiner_buffer);
                send();
                take();
                drop(sub);
                let t0 = now_ns();
                publisher.update_connections().unwrap();
                update.push(now_ns() - t0);
                send_after_update.push(send());
                take();
            }
            for _ in 0..ROUNDS {
                for _ in 0..50 {
                    steady.push(send());
                    take();
                }
                let sub = joiner(joiner_buffer);
                join.push(send());
                assert!(
                    sub.receive().unwrap().is_some(),
                    "a subscriber that joined receives the next send"
                );
                drop(sub);
                leave.push(send());
                take();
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
            let bound = SEND_FLOOR_NS.max(SEND_STEADY_FACTOR * s50);
            assert!(
                a50 < bound,
                "the cost of a leave is back in the tick's send(): after update_connections() \
                 the send takes p50 {a50} ns, over the bound {bound} ns (a send that pays the \
                 leave: p50 {l50} ns)\n{line}"
            );
        }
        take();
        assert_eq!(
            kept, sent,
            "the subscriber that stayed received every sample (service max buffer {service_max})"
        );
        drop((keep, other_factory, other, publisher, factory, node));
        assert_nothing_left(&env.prefix);
    }
    std::fs::write(std::env::temp_dir().join("fnnpid-join-cost.txt"), &report).ok();
}

/// Why a leave costs a run on a clock less than a lockstep run (the figures
/// of the test above, `service max buffer 2048` against `16384`): a leave
/// walks a data segment that grows with the service's largest receive
/// buffer, and the services are sized per mode, `runtime.logger_buffer_for`:
/// `realtime_logger_buffer` on a clock, the larger `logger_buffer` in
/// lockstep. That cost ratio is a comparison of two noisy timings and is
/// not asserted (it once was, and a loaded machine can flip it); the sizing
/// that causes it is a count, asserted here on the services a plant creates
/// before anyone else opens them.
#[test]
fn a_plant_sizes_its_services_for_its_mode_smaller_on_a_clock() {
    let mut sizes = Vec::new();
    for (mode, lockstep) in [("realtime", false), ("lockstep", true)] {
        let c = case(&format!("size{mode}"), |_| {});
        let want = shared::Scenario::load(&c.scenario)
            .expect("the test's scenario")
            .runtime
            .logger_buffer_for(lockstep);
        // The plant creates `state` and `command`, then waits for its
        // controller (which never comes) until the test stops it.
        let plant = start("plant_sim", &c.env, &c.scenario, mode, &[]);
        let names = ["state", "command"].map(|s| format!("{}/{s}", c.env.prefix));
        let created = wait_until(Duration::from_secs(30), || {
            let there = leftover_services(&c.env.prefix);
            names.iter().all(|n| there.contains(n))
        });
        assert!(created, "{mode}: the plant did not create {names:?}");
        let states = Spy::<PlantState>::new(&c.env.prefix);
        let commands = Spy::<JointCommand>::new(&c.env.prefix);
        assert_eq!(
            (states.max_buffer(), commands.max_buffer()),
            (want, want),
            "{mode}: the plant's services are sized by runtime.logger_buffer_for"
        );
        drop((states, commands));
        plant.terminate(Duration::from_secs(20));
        assert_nothing_left(&c.env.prefix);
        sizes.push(want);
    }
    assert!(
        sizes[0] < sizes[1],
        "a run on a clock has smaller services than a lockstep one: {sizes:?}"
    );
}
