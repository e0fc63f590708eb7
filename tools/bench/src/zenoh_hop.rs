//! The bridge on the bench (stage "Zenoh bridge"): how long a message takes
//! from the controller's publish to a Zenoh subscriber in another process on
//! loopback, beside the iceoryx2 hop measured in the same run, and whether a
//! bridge attached moves the loop's own figures (an interleaved A/B).
//!
//! * **Hop**: one realtime run (`plant_sim` + `controller`) with a
//!   `fnnpid bridge` attached (`tcp/127.0.0.1:<free port>`). This process
//!   subscribes to the run's `command` twice: over iceoryx2 (polled every
//!   [`POLL`]) and over Zenoh through the bridge (a callback, stamped on
//!   arrival). Each latency is `CLOCK_MONOTONIC` at receipt minus the
//!   command's `stamp_ns` (its publish time, same clock, same machine). The
//!   Zenoh figure includes the bridge's own poll (`bridge::republish::POLL`).
//! * **A/B**: `rounds` pairs of realtime runs at the lateness stage's
//!   settings, without and with a bridge (and a Zenoh subscriber of all three
//!   keys, so the bridge sends), the order reversed every other round; the
//!   controller's release lateness and misses of each side, merged.

use std::path::Path;
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};
use shared::feed::{Feed, IpcFeed, Message};
use shared::msg::JointCommand;
use shared::services::Service;
use zenoh::Wait;

use super::jitter::LoopSide;
use super::looprun::{self, Base, Bins, LoopRun, LoopSettings};
use super::procs::{self, Guard};
use super::stats::{self, Percentiles};

/// Poll period of this process's iceoryx2 subscription in the hop run.
pub const POLL: Duration = Duration::from_micros(20);

/// One side of the A/B: the loop's figures over its rounds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AbSide {
    /// Controller release lateness (ns), merged over the rounds.
    pub lateness_ns: Percentiles,
    /// Ticks run.
    pub ticks: u64,
    /// Deadline misses.
    pub misses: u64,
}

/// The stage's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BridgeReport {
    /// What was run: the loop's rate, priority and CPU, the seconds of the
    /// hop run (and of each side of the A/B, summed over its rounds).
    pub settings: LoopSettings,
    /// Controller publish → this process over iceoryx2 (polled), ns.
    pub iceoryx2_hop_ns: Percentiles,
    /// Controller publish → this process over Zenoh through the bridge, ns.
    pub zenoh_hop_ns: Percentiles,
    /// Commands the controller published in the hop run (its ticks).
    pub published: u64,
    /// Loop without a bridge.
    pub without_bridge: AbSide,
    /// Loop with a bridge attached and a Zenoh subscriber.
    pub with_bridge: AbSide,
}

/// Latency of one received command (ns), `now - stamp_ns`, into `h`.
fn record_hop(h: &mut Histogram<u64>, c: &JointCommand) {
    let now = shared::clock::now_ns();
    stats::record(h, now.saturating_sub(c.stamp_ns));
}

/// A free port of 127.0.0.1 (bound, then released).
fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").context("bind 127.0.0.1:0")?;
    Ok(l.local_addr()?.port())
}

/// `fnnpid bridge` of `prefix` on `endpoint`, its output into `log`, once it listens.
fn start_bridge(bins: &Bins, prefix: &str, endpoint: &str, log: &Path) -> Result<Guard> {
    let mut cmd = Command::new(bins.get("fnnpid")?);
    cmd.args(["bridge", "--prefix", prefix, "--listen", endpoint]);
    let mut g = Guard::spawn("fnnpid bridge", &mut cmd, Some(log))?;
    if !looprun::wait_for_line(
        &mut g,
        log,
        &["waiting for the run"],
        Duration::from_secs(30),
    ) {
        anyhow::bail!("the bridge did not start; see {}", log.display());
    }
    Ok(g)
}

/// A Zenoh subscriber of `keys` calling `on` with each sample's payload.
fn zenoh_subscribers(
    endpoint: &str,
    keys: &[String],
    on: impl Fn(&[u8]) + Send + Sync + Clone + 'static,
) -> Result<(zenoh::Session, Vec<zenoh::pubsub::Subscriber<()>>)> {
    let session = bridge::session::open(&[], &[endpoint.to_string()])?;
    let mut subs = Vec::new();
    for k in keys {
        let on = on.clone();
        let s = session
            .declare_subscriber(k.clone())
            .callback(move |sample| on(&sample.payload().to_bytes()))
            .wait()
            .map_err(|e| anyhow::anyhow!("subscriber on {k}: {e}"))?;
        subs.push(s);
    }
    Ok((session, subs))
}

/// One realtime run of this stage (`plant_sim` + `controller`) for
/// `seconds` under `prefix`, its scenario and files in `dir`.
fn realtime_run(
    base: &Base<'_>,
    s: &LoopSettings,
    seconds: f64,
    dir: &Path,
    prefix: &str,
    tick: &mut dyn FnMut(),
) -> Result<LoopRun> {
    std::fs::create_dir_all(dir)?;
    let v = s.variant(seconds, s.cpu, 0, true);
    let scen = dir.join("scenario.toml");
    base.write(&v, &scen)?;
    let timeout = looprun::run_timeout(seconds);
    let args = base.controller_args();
    looprun::plant_and_controller(
        base.bins, &scen, "realtime", &args, dir, timeout, tick, prefix,
    )
}

/// One realtime loop under `prefix`, with a bridge (and a subscriber of all
/// its keys) attached if `bridged`.
fn ab_run(
    base: &Base<'_>,
    s: &LoopSettings,
    seconds: f64,
    bridged: bool,
    dir: &Path,
    tick: &mut dyn FnMut(),
) -> Result<LoopRun> {
    std::fs::create_dir_all(dir)?;
    let prefix = procs::unique_prefix(if bridged { "ab-bridge" } else { "ab-alone" });
    let attached = if bridged {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
        let g = start_bridge(base.bins, &prefix, &endpoint, &dir.join("bridge.log"))?;
        let keys: Vec<String> = Service::ALL
            .iter()
            .map(|&x| bridge::keys::data(&prefix, x))
            .collect();
        let sink = zenoh_subscribers(&endpoint, &keys, |_| {})?;
        Some((g, sink))
    } else {
        None
    };
    let run = realtime_run(base, s, seconds, dir, &prefix, tick)?;
    drop(attached);
    Ok(run)
}

/// Runs the stage.
pub fn run(
    base: &Base<'_>,
    s: LoopSettings,
    out: &Path,
    mut tick: impl FnMut(),
) -> Result<BridgeReport> {
    std::fs::create_dir_all(out)?;
    // 1. The hop.
    let dir = out.join("hop");
    std::fs::create_dir_all(&dir)?;
    let prefix = procs::unique_prefix("hop");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let bridge_guard = start_bridge(base.bins, &prefix, &endpoint, &dir.join("bridge.log"))?;
    let zenoh_hist = Arc::new(Mutex::new(stats::new_histogram()));
    let zh = Arc::clone(&zenoh_hist);
    let sink = zenoh_subscribers(
        &endpoint,
        &[bridge::keys::data(&prefix, Service::Command)],
        move |bytes| {
            if let (Ok(c), Ok(mut h)) = (JointCommand::from_bytes(bytes), zh.lock()) {
                record_hop(&mut h, &c);
            }
        },
    )?;
    // The iceoryx2 side polls in its own thread while the loop runs here.
    let stop = std::sync::atomic::AtomicBool::new(false);
    let run = std::thread::scope(|scope| {
        let poller = scope.spawn(|| -> Result<Histogram<u64>> {
            // An iceoryx2 port stays on the thread that made it.
            let mut feed = IpcFeed::new("bench-hop", &prefix, &[Service::Command], 256)?;
            let mut ipc_hist = stats::new_histogram();
            // A sleep as short as asked for (the default slack is 50 µs).
            // SAFETY: prctl on the calling thread, a plain integer argument.
            unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1u64) };
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                feed.drain(&mut |m| {
                    if let Message::Command(c) = m {
                        record_hop(&mut ipc_hist, &c);
                    }
                })?;
                std::thread::sleep(POLL);
            }
            Ok(ipc_hist)
        });
        let r = realtime_run(base, &s, s.seconds, &dir, &prefix, &mut tick);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let polled = poller
            .join()
            .map_err(|_| anyhow::anyhow!("the iceoryx2 poller panicked"))?;
        Ok::<_, anyhow::Error>((r?, polled?))
    })?;
    let (run, ipc_hist) = run;
    // Let the bridge finish (it exits when the controller is gone).
    let mut bridge_guard = bridge_guard;
    let _ = bridge_guard.wait(Duration::from_secs(10), Duration::from_millis(20), || {});
    drop(sink);
    let published = run.files.timing.ticks;
    let zenoh_hop_ns = Percentiles::of(
        &*zenoh_hist
            .lock()
            .map_err(|_| anyhow::anyhow!("the Zenoh histogram's lock is poisoned"))?,
    );
    let iceoryx2_hop_ns = Percentiles::of(&ipc_hist);
    if zenoh_hop_ns.count == 0 || iceoryx2_hop_ns.count == 0 {
        anyhow::bail!(
            "the hop run received {} commands over Zenoh and {} over iceoryx2; see {}",
            zenoh_hop_ns.count,
            iceoryx2_hop_ns.count,
            dir.display()
        );
    }

    // 2. The A/B, interleaved.
    let per_run = s.seconds / f64::from(s.rounds.max(1));
    let (mut without, mut with) = (LoopSide::default(), LoopSide::default());
    for r in 0..s.rounds.max(1) {
        let order = if r % 2 == 0 {
            [false, true]
        } else {
            [true, false]
        };
        for bridged in order {
            let name = format!("ab-{}-{r}", if bridged { "bridge" } else { "alone" });
            let run = ab_run(base, &s, per_run, bridged, &out.join(name), &mut tick)?;
            if bridged {
                with.runs.push(run)
            } else {
                without.runs.push(run)
            }
        }
    }
    let side = |l: &LoopSide| -> Result<AbSide> {
        Ok(AbSide {
            lateness_ns: l.lateness()?.0,
            ticks: l.ticks(),
            misses: l.misses(),
        })
    };
    Ok(BridgeReport {
        iceoryx2_hop_ns,
        zenoh_hop_ns,
        published,
        without_bridge: side(&without)?,
        with_bridge: side(&with)?,
        settings: s,
    })
}

/// The stage's part of `bench.md`.
pub fn markdown(b: &BridgeReport) -> String {
    let us = |ns: f64| format!("{:.1}", ns / 1000.0);
    let hop = |name: &str, p: &Percentiles| {
        format!(
            "| {name} | {} | {} | {} | {} |\n",
            p.count,
            us(p.p50),
            us(p.p99),
            us(p.max)
        )
    };
    let side = |name: &str, a: &AbSide| {
        let p = &a.lateness_ns;
        format!(
            "| {name} | {} | {} | {} | {} | {} | {} |\n",
            a.ticks,
            us(p.p50),
            us(p.p99),
            us(p.p999),
            us(p.max),
            a.misses
        )
    };
    let mut s = String::new();
    s.push_str("## Zenoh bridge\n\n");
    s.push_str(&format!(
        "Controller publish to a subscriber in another process, realtime at {} µs ({} commands published):\n\n",
        b.settings.interval_us, b.published
    ));
    s.push_str("| hop | received | p50 (µs) | p99 (µs) | max (µs) |\n|---|---:|---:|---:|---:|\n");
    s.push_str(&hop("iceoryx2 (polled every 20 µs)", &b.iceoryx2_hop_ns));
    s.push_str(&hop(
        "Zenoh via `fnnpid bridge`, loopback TCP",
        &b.zenoh_hop_ns,
    ));
    s.push_str(&format!(
        "\nThe loop without and with a bridge attached ({} interleaved rounds):\n\n",
        b.settings.rounds
    ));
    s.push_str("| loop | ticks | lateness p50 (µs) | p99 | p99.9 | max | misses |\n|---|---:|---:|---:|---:|---:|---:|\n");
    s.push_str(&side("without a bridge", &b.without_bridge));
    s.push_str(&side(
        "with a bridge and a Zenoh subscriber",
        &b.with_bridge,
    ));
    s.push('\n');
    s
}
