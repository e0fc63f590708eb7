//! The bare iceoryx2 ping-pong: the floor under the loop's round trip.
//!
//! Two processes (`pingpong iox-ping` and `pingpong iox-pong`), no plant and no
//! controller: the ping side publishes a [`JointCommand`] and busy-polls for
//! the [`PlantState`] the pong side answers with, the same payloads (and sizes)
//! the lockstep loop exchanges. Both sides poll `receive()` without sleeping,
//! which is the fastest way iceoryx2 can move a sample between two processes.
//!
//! With [`Poll::Yield`] (and both peers pinned to one CPU), each side yields
//! the CPU between polls, as the lockstep loop does: the round trip is then
//! two hand-overs on one CPU, the floor under a lockstep pair that shares it.
//!
//! [`measure`] spawns both peers of either transport (this one or
//! [`super::uds`]) and reads the ping side's percentiles from its stdout.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use shared::msg::{JointCommand, PlantState};

use super::procs::{self, Guard};
use super::stats::{self, Percentiles};

/// Tick value that tells the pong side to stop.
pub const STOP: u64 = u64::MAX;

/// How long a peer waits for the other before giving up.
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);

/// The two service names of one ping-pong under `prefix`.
fn names(prefix: &str) -> (String, String) {
    (format!("{prefix}/ping"), format!("{prefix}/pong"))
}

type Ipc = ipc::Service;

/// Opens (or creates) `name` with iceoryx2's defaults for payload `T`.
fn service<T: std::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
    let service_name =
        ServiceName::new(name).map_err(|e| anyhow!("invalid service name `{name}`: {e:?}"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open `{name}`: {e:?}"))
}

/// One peer's ports: a publisher of `Tx` on `send_on` and a subscriber of
/// `Rx` on `receive_on`.
type Ports<Tx, Rx> = (
    iceoryx2::port::publisher::Publisher<Ipc, Tx, ()>,
    iceoryx2::port::subscriber::Subscriber<Ipc, Rx, ()>,
);

/// Opens one peer's [`Ports`].
fn ports<Tx, Rx>(node: &Node<Ipc>, send_on: &str, receive_on: &str) -> Result<Ports<Tx, Rx>>
where
    Tx: std::fmt::Debug + ZeroCopySend,
    Rx: std::fmt::Debug + ZeroCopySend,
{
    let tx = service::<Tx>(node, send_on)?
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("cannot publish on `{send_on}`: {e:?}"))?;
    let rx = service::<Rx>(node, receive_on)?
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("cannot subscribe to `{receive_on}`: {e:?}"))?;
    Ok((tx, rx))
}

/// What a peer does between two polls that found nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Poll {
    /// A spin-loop hint: the fastest hand-over when each peer has a CPU.
    Spin,
    /// `sched_yield`, as the lockstep loop polls (`shared::clock::poll_until`
    /// with `poll_spin_ns` 0): with both peers on one CPU, each poll that
    /// finds nothing hands the CPU to the other.
    Yield,
}

impl Poll {
    fn idle(self) {
        match self {
            Poll::Spin => std::hint::spin_loop(),
            // SAFETY: sched_yield has no preconditions.
            Poll::Yield => unsafe {
                libc::sched_yield();
            },
        }
    }
}

/// The pong peer: answers every command with a state of the same tick until
/// it receives [`STOP`] or hears nothing for [`PEER_TIMEOUT`].
pub fn iox_pong(prefix: &str, poll: Poll) -> Result<()> {
    set_log_level(LogLevel::Error);
    let (ping, pong) = names(prefix);
    let node = shared::services::node("bench-pong")?;
    let (tx, rx) = ports::<PlantState, JointCommand>(&node, &pong, &ping)?;
    let mut last = Instant::now();
    let mut state = PlantState::default();
    loop {
        match rx.receive().map_err(|e| anyhow!("receive failed: {e:?}"))? {
            Some(sample) => {
                let tick = sample.payload().tick;
                if tick == STOP {
                    return Ok(());
                }
                state.tick = tick;
                tx.send_copy(state)
                    .map_err(|e| anyhow!("send failed: {e:?}"))?;
                last = Instant::now();
            }
            None => {
                if last.elapsed() > PEER_TIMEOUT {
                    bail!("no ping for {} s", PEER_TIMEOUT.as_secs());
                }
                poll.idle();
            }
        }
    }
}

/// The ping peer: `warmup` then `samples` round trips; returns the histogram
/// of the measured ones (ns).
pub fn iox_ping(prefix: &str, samples: u64, warmup: u64, poll: Poll) -> Result<Histogram<u64>> {
    set_log_level(LogLevel::Error);
    let (ping, pong) = names(prefix);
    let node = shared::services::node("bench-ping")?;
    let (tx, rx) = ports::<JointCommand, PlantState>(&node, &ping, &pong)?;

    // Handshake: a sample published before the peer's subscriber exists is
    // lost (history 0), so resend the first one until it is answered.
    let start = Instant::now();
    let mut cmd = JointCommand::default();
    'handshake: loop {
        tx.send_copy(cmd)
            .map_err(|e| anyhow!("send failed: {e:?}"))?;
        let sent = Instant::now();
        while sent.elapsed() < Duration::from_millis(2) {
            if rx
                .receive()
                .map_err(|e| anyhow!("receive failed: {e:?}"))?
                .is_some()
            {
                break 'handshake;
            }
            poll.idle();
        }
        if start.elapsed() > PEER_TIMEOUT {
            bail!(
                "the pong peer did not answer within {} s",
                PEER_TIMEOUT.as_secs()
            );
        }
    }
    // Drain late answers to the handshake.
    std::thread::sleep(Duration::from_millis(5));
    while rx
        .receive()
        .map_err(|e| anyhow!("receive failed: {e:?}"))?
        .is_some()
    {}

    let mut h = stats::new_histogram();
    for i in 1..=(warmup + samples) {
        cmd.tick = i;
        let t0 = Instant::now();
        tx.send_copy(cmd)
            .map_err(|e| anyhow!("send failed: {e:?}"))?;
        loop {
            if let Some(s) = rx.receive().map_err(|e| anyhow!("receive failed: {e:?}"))? {
                if s.payload().tick == i {
                    break;
                }
            } else if t0.elapsed() > PEER_TIMEOUT {
                bail!(
                    "round trip {i} not answered within {} s",
                    PEER_TIMEOUT.as_secs()
                );
            } else {
                poll.idle();
            }
        }
        if i > warmup {
            stats::record(&mut h, t0.elapsed().as_nanos() as u64);
        }
    }
    cmd.tick = STOP;
    tx.send_copy(cmd)
        .map_err(|e| anyhow!("send failed: {e:?}"))?;
    Ok(h)
}

/// A ping-pong transport.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 publish-subscribe, busy-polled.
    Iceoryx2,
    /// Unix-domain stream socket, blocking reads.
    Uds,
    /// Unix-domain stream socket, non-blocking reads busy-polled.
    UdsSpin,
}

impl Transport {
    fn roles(self) -> (&'static str, &'static str) {
        match self {
            Transport::Iceoryx2 => ("iox-ping", "iox-pong"),
            Transport::Uds => ("uds-ping", "uds-pong"),
            Transport::UdsSpin => ("uds-ping", "uds-pong"),
        }
    }
}

/// Runs one ping-pong between two `pingpong` processes and returns the ping
/// side's round-trip percentiles. `peer` is given to both (e.g. `--cpu 1
/// --yield` for iceoryx2); it also names the run's log files.
pub fn measure(
    pingpong: &Path,
    transport: Transport,
    samples: u64,
    warmup: u64,
    logs: &Path,
    peer: &[String],
) -> Result<Percentiles> {
    anyhow::ensure!(
        peer.is_empty() || transport == Transport::Iceoryx2,
        "peer flags {peer:?} are for the iceoryx2 peers only"
    );
    let prefix = procs::unique_prefix("pp");
    let (ping_role, pong_role) = transport.roles();
    let sock = std::env::temp_dir().join(format!("{prefix}.sock"));
    let mut extra: Vec<String> = Vec::new();
    if matches!(transport, Transport::Uds | Transport::UdsSpin) {
        extra.push("--socket".into());
        extra.push(sock.display().to_string());
    }
    if transport == Transport::UdsSpin {
        extra.push("--spin".into());
    }
    extra.extend(peer.iter().cloned());
    let tag = format!(
        "{ping_role}{}{}",
        if transport == Transport::UdsSpin {
            "-spin"
        } else {
            ""
        },
        peer.iter()
            .map(|a| format!("-{}", a.trim_start_matches('-')))
            .collect::<String>()
    );
    let mut pong = Command::new(pingpong);
    pong.arg(pong_role).args(["--prefix", &prefix]).args(&extra);
    let mut pong = Guard::spawn(
        pong_role,
        &mut pong,
        Some(&logs.join(format!("{tag}-pong.log"))),
    )?;
    let out = logs.join(format!("{tag}.json"));
    let mut ping = Command::new(pingpong);
    ping.arg(ping_role)
        .args(["--prefix", &prefix])
        .args(["--samples", &samples.to_string()])
        .args(["--warmup", &warmup.to_string()])
        .arg("--out")
        .arg(&out)
        .args(&extra);
    let mut ping = Guard::spawn(
        ping_role,
        &mut ping,
        Some(&logs.join(format!("{tag}-ping.log"))),
    )?;
    let budget =
        PEER_TIMEOUT + Duration::from_micros(samples.saturating_mul(2000).min(600_000_000));
    let r = ping.wait_ok(budget, || {});
    let _ = pong.wait(Duration::from_secs(3), Duration::from_millis(10), || {});
    let _ = std::fs::remove_file(&sock);
    r.with_context(|| format!("{tag} ping-pong failed; see {}", logs.display()))?;
    let text =
        std::fs::read_to_string(&out).with_context(|| format!("cannot read {}", out.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a percentile summary", out.display()))
}
