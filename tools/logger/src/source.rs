//! Where the `logger` process takes a run's samples from: the run's iceoryx2
//! services on this machine ([`Ipc`]), or a bridged run on Zenoh
//! ([`Remote`], `--zenoh ENDPOINT`). Either hands what arrived to the
//! [`Logger`] one pass at a time.

use anyhow::{anyhow, Result};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use logger::{Logger, LoggerError};
use shared::feed::{Feed, FeedStatus, Message};
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::Ipc as IpcService;

/// Samples taken from one stream per pass, so no stream starves the others.
const BATCH: usize = 4096;

/// A run's samples, one pass at a time.
pub trait Source {
    /// Hands every sample that arrived (up to a batch per stream) to `log`;
    /// returns how many in all, and how many of them were telemetry.
    fn pass(&mut self, log: &mut Logger) -> Result<(usize, usize)>;
    /// The source knows that nothing more will come.
    fn ended(&mut self) -> bool;
    /// Every how many ticks the run's samples were sent (1: all).
    fn every(&self) -> u64 {
        1
    }
}

/// The run's own iceoryx2 subscriptions.
pub struct Ipc {
    /// On `state`.
    pub state: Subscriber<IpcService, PlantState, ()>,
    /// On `command`.
    pub command: Subscriber<IpcService, JointCommand, ()>,
    /// On `telemetry`.
    pub telemetry: Subscriber<IpcService, Telemetry, ()>,
    /// The node of the ports (dropped after them).
    pub _node: iceoryx2::node::Node<IpcService>,
}

fn take<T: std::fmt::Debug + ZeroCopySend + 'static>(
    sub: &Subscriber<IpcService, T, ()>,
    what: &str,
    log: &mut Logger,
    on: fn(&mut Logger, &T) -> Result<(), LoggerError>,
) -> Result<usize> {
    let mut n = 0;
    while n < BATCH {
        match sub.receive().map_err(|e| anyhow!("{what}: {e:?}"))? {
            Some(s) => on(log, &s)?,
            None => break,
        }
        n += 1;
    }
    Ok(n)
}

impl Source for Ipc {
    fn pass(&mut self, log: &mut Logger) -> Result<(usize, usize)> {
        let n = take(&self.state, "state", log, Logger::on_state)?
            + take(&self.command, "command", log, Logger::on_command)?;
        let tele = take(&self.telemetry, "telemetry", log, Logger::on_telemetry)?;
        Ok((n + tele, tele))
    }

    // The logger's own subscriptions outlive the run: it ends on what the
    // samples say (last tick, safe stop, silence).
    fn ended(&mut self) -> bool {
        false
    }
}

/// A bridged run read through Zenoh.
pub struct Remote(pub bridge::ZenohFeed);

impl Source for Remote {
    fn pass(&mut self, log: &mut Logger) -> Result<(usize, usize)> {
        let mut failed: Option<LoggerError> = None;
        let mut tele = 0;
        let n = self.0.drain(&mut |m| {
            if failed.is_some() {
                return;
            }
            let r = match m {
                Message::State(s) => log.on_state(&s),
                Message::Command(c) => log.on_command(&c),
                Message::Telemetry(t) => {
                    tele += 1;
                    log.on_telemetry(&t)
                }
            };
            failed = r.err();
        })?;
        match failed {
            Some(e) => Err(e.into()),
            None => Ok((n, tele)),
        }
    }

    // The bridge's token is gone: the run ended, or its bridge did.
    fn ended(&mut self) -> bool {
        self.0.status() == FeedStatus::Ended
    }

    fn every(&self) -> u64 {
        self.0.every().unwrap_or(1)
    }
}
