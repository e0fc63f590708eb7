//! `fnnpid bridge --ros2 [--domain N]`: the run as rmw_zenoh publishes
//! topics, so `ros2 topic list/echo/hz` with `RMW_IMPLEMENTATION=rmw_zenoh_cpp`
//! and a Zenoh router sees it (docs/ROS2.md).
//!
//! * [`names`]: rmw_zenoh's key expressions, liveliness tokens, QoS text,
//!   GIDs and attachments (its `docs/design.md`);
//! * [`publish`]: the bridge's node and its five publishers.
//!
//! Loopback only: every endpoint must be a loopback address (rmw_zenoh's
//! design puts a router on each host, its sessions connecting to it at
//! `tcp/localhost:7447`), with multicast scouting and gossip off.

pub mod names;
pub mod publish;

use std::process::ExitCode;

use crate::republish::{serve, BridgeArgs};
use crate::{session, BridgeError};
pub use publish::{Ros2Bridge, NODE_NAME, TOPICS};

/// Where a ROS 2 bridge listens by default: loopback, a port the system
/// picks (rmw_zenoh's sessions listen on `tcp/localhost:0`).
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:0";
/// What a ROS 2 bridge connects to by default: the local Zenoh router.
pub const DEFAULT_ROUTER: &str = "tcp/127.0.0.1:7447";

/// Refuses an endpoint that is not on a loopback address.
pub fn loopback_only(endpoints: &[String]) -> Result<(), BridgeError> {
    for e in endpoints {
        let ep = session::endpoint(e)?;
        let addr = ep.address();
        let host = addr.as_str().rsplit_once(':').map_or("", |(h, _)| h);
        let host = host.trim_start_matches('[').trim_end_matches(']');
        let ok = host == "localhost"
            || host
                .parse::<std::net::IpAddr>()
                .is_ok_and(|ip| ip.is_loopback());
        if !ok {
            return Err(BridgeError::Endpoint {
                endpoint: e.clone(),
                why: "--ros2 talks to loopback addresses only (127.0.0.0/8, [::1], localhost)"
                    .into(),
            });
        }
    }
    Ok(())
}

/// `fnnpid bridge --ros2`: publishes the run until it ends (exit 0) or a
/// stop signal (exit 128 + signal).
pub fn run(args: &BridgeArgs) -> Result<ExitCode, BridgeError> {
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    let listen = args.listen_or(DEFAULT_LISTEN);
    let connect = args.connect_or(DEFAULT_ROUTER);
    loopback_only(&listen)?;
    loopback_only(&connect)?;
    let mut bridge = Ros2Bridge::open(&args.prefix, args.domain, &listen, &connect, args.every)?;
    shared::outln!(
        "bridge: ros2 domain {} node /{NODE_NAME} of run {} listening on [{}] connecting to [{}] every {}",
        args.domain,
        args.prefix,
        listen.join(", "),
        connect.join(", "),
        args.every,
    );
    shared::outln!("bridge: ros2 node token {}", bridge.node_token());
    for (topic, key, token) in bridge.describe() {
        shared::outln!("bridge: ros2 {topic} key {key}");
        shared::outln!("bridge: ros2 {topic} token {token}");
    }
    shared::outln!("bridge: waiting for the run");
    serve(&mut bridge, &TOPICS.map(String::from))?;
    let (c, p) = bridge.close()?;
    let line: Vec<String> = TOPICS
        .iter()
        .zip(p)
        .map(|(t, n)| format!("{n} {t}"))
        .collect();
    shared::outln!("bridge: ros2 published {}", line.join(", "));
    shared::outln!(
        "bridge: read {} states, {} commands, {} telemetry; {}; {}",
        c.received[0],
        c.received[1],
        c.received[2],
        c.describe_read(shared::services::Service::State),
        c.describe_read(shared::services::Service::Telemetry)
    );
    Ok(match shared::signal::stop_signal() {
        Some(sig) => ExitCode::from(shared::signal::exit_code(sig)),
        None => ExitCode::SUCCESS,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_endpoints_are_taken() {
        for ok in [
            "tcp/127.0.0.1:7447",
            "tcp/127.0.0.2:0",
            "tcp/[::1]:7447",
            "tcp/localhost:7447",
        ] {
            assert!(loopback_only(&[ok.to_string()]).is_ok(), "{ok}");
        }
        for bad in ["tcp/10.0.0.1:7447", "tcp/[::]:7447", "tcp/0.0.0.0:7447"] {
            let e = loopback_only(&[bad.to_string()])
                .expect_err(bad)
                .to_string();
            assert!(e.contains(bad) && e.contains("loopback"), "{e}");
        }
    }
}
