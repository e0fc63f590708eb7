//! `pingpong`: the bare peers `fnnpid bench` measures the loop against.
//!
//! Two processes, one ping and one pong, exchanging the loop's own payloads (a
//! `JointCommand` out, a `PlantState` back) over iceoryx2 or a Unix-domain
//! socket. The ping side writes its round-trip percentiles (ns) as JSON.
//!
//! ```text
//! terminal 1: pingpong iox-pong --prefix demo
//! terminal 2: pingpong iox-ping --prefix demo --samples 100000
//! terminal 1: pingpong uds-pong --socket /tmp/pp.sock
//! terminal 2: pingpong uds-ping --socket /tmp/pp.sock --samples 100000
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use bench::{ipc, stats::Percentiles, uds};
use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(about = "Bare iceoryx2 and Unix-socket ping-pong peers for `fnnpid bench`")]
struct Cli {
    #[command(subcommand)]
    role: Role,
}

#[derive(Debug, clap::Args)]
struct PingArgs {
    /// Measured round trips.
    #[arg(long, default_value_t = 100_000)]
    samples: u64,
    /// Round trips run first and not measured.
    #[arg(long, default_value_t = 1_000)]
    warmup: u64,
    /// Write the percentiles (JSON) here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// iceoryx2 ping side (busy-polls for the answer).
    IoxPing {
        #[command(flatten)]
        iox: IoxArgs,
        #[command(flatten)]
        ping: PingArgs,
    },
    /// iceoryx2 pong side.
    IoxPong {
        #[command(flatten)]
        iox: IoxArgs,
    },
    /// Unix-socket ping side.
    UdsPing {
        #[command(flatten)]
        uds: UdsArgs,
        #[command(flatten)]
        ping: PingArgs,
    },
    /// Unix-socket pong side.
    UdsPong {
        #[command(flatten)]
        uds: UdsArgs,
    },
}

/// The flags of both iceoryx2 peers.
#[derive(Debug, clap::Args)]
struct IoxArgs {
    /// Service-name prefix shared with the other peer.
    #[arg(long)]
    prefix: String,
    /// Pin this peer to CPU N (both on one CPU: where `fnnpid run` puts the
    /// lockstep pair on a machine of two or three CPUs).
    #[arg(long)]
    cpu: Option<usize>,
    /// Yield the CPU between polls instead of spinning, as the lockstep loop
    /// polls: two peers on one CPU then hand over at each yield.
    #[arg(long = "yield")]
    yield_between: bool,
}

impl IoxArgs {
    /// Pins this peer when asked; returns how it polls.
    fn apply(&self) -> Result<ipc::Poll> {
        if let Some(c) = self.cpu {
            shared::affinity::pin_to(&[c])
                .map_err(|e| anyhow::anyhow!("cannot pin to CPU {c}: {e}"))?;
        }
        Ok(if self.yield_between {
            ipc::Poll::Yield
        } else {
            ipc::Poll::Spin
        })
    }
}

/// The flags of both Unix-socket peers.
#[derive(Debug, clap::Args)]
struct UdsArgs {
    /// Socket path the pong peer listens on.
    #[arg(long)]
    socket: PathBuf,
    /// Non-blocking socket, busy-polled.
    #[arg(long)]
    spin: bool,
    /// Ignored (accepted so both transports take the same flags).
    #[arg(long)]
    prefix: Option<String>,
}

fn write(h: &hdrhistogram::Histogram<u64>, out: Option<&PathBuf>) -> Result<()> {
    let text = serde_json::to_string_pretty(&Percentiles::of(h))?;
    match out {
        Some(p) => std::fs::write(p, text).with_context(|| format!("cannot write {}", p.display())),
        None => {
            shared::outln!("{text}");
            Ok(())
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.role {
        Role::IoxPing { iox, ping } => {
            let poll = iox.apply()?;
            let h = ipc::iox_ping(&iox.prefix, ping.samples, ping.warmup, poll)?;
            write(&h, ping.out.as_ref())
        }
        Role::IoxPong { iox } => {
            let poll = iox.apply()?;
            ipc::iox_pong(&iox.prefix, poll)
        }
        Role::UdsPing { uds: sock, ping } => {
            let h = uds::uds_ping(&sock.socket, sock.spin, ping.samples, ping.warmup)?;
            write(&h, ping.out.as_ref())
        }
        Role::UdsPong { uds: sock } => uds::uds_pong(&sock.socket, sock.spin),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            shared::errln!("pingpong: {e:#}");
            ExitCode::FAILURE
        }
    }
}
