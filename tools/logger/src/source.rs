//! Where the `logger` process takes a run's samples from: the run's iceoryx2
//! services on this machine ([`Ipc`]), or a bridged run on Zenoh
//! ([`bridge::ZenohFeed`], `--zenoh ENDPOINT`). Both are a
//! [`shared::feed::Feed`]; [`Source::pass`] hands what either delivered to the
//! [`Logger`], so the accounting is the same code for both.

use anyhow::Result;
use logger::{Logger, LoggerError};
use shared::feed::{Feed, FeedError, FeedStatus, Message, RunSubs, Sub};
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::{self, Ipc as IpcService};

/// Samples taken from one stream per pass, so no stream starves the others.
const BATCH: usize = 4096;

/// A run's samples, one pass at a time.
pub enum Source {
    /// The run's own iceoryx2 services.
    Ipc(Ipc),
    /// A bridged run read through Zenoh.
    Remote(bridge::ZenohFeed),
}

impl Source {
    fn feed(&mut self) -> &mut dyn Feed {
        match self {
            Self::Ipc(f) => f,
            Self::Remote(f) => f,
        }
    }

    /// Hands every sample that arrived (up to a batch per stream) to `log`;
    /// returns how many in all, and how many of them were telemetry.
    pub fn pass(&mut self, log: &mut Logger) -> Result<(usize, usize)> {
        let mut failed: Option<LoggerError> = None;
        let mut tele = 0;
        let n = self.feed().drain(&mut |m| {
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

    /// The source knows that nothing more will come: a bridged run whose
    /// bridge withdrew its token (the run ended, or its bridge did). The
    /// logger's own iceoryx2 subscriptions never end by themselves.
    pub fn ended(&mut self) -> bool {
        self.feed().status() == FeedStatus::Ended
    }

    /// How long the end-of-run drain waits for nothing more to come: 0 for
    /// the logger's own iceoryx2 subscriptions (what was published is already
    /// in shared memory); through a bridge the three streams travel apart, so
    /// the last tick's telemetry can overtake states and commands sent before
    /// it, and the drain waits the safe-stop grace.
    pub fn settle_time(&self) -> std::time::Duration {
        match self {
            Self::Ipc(_) => std::time::Duration::ZERO,
            Self::Remote(_) => {
                std::time::Duration::from_millis(shared::process::SAFE_STOP_GRACE_MS)
            }
        }
    }

    /// Every how many ticks the run's samples were sent (1: all).
    pub fn every(&self) -> u64 {
        match self {
            Self::Ipc(_) => 1,
            Self::Remote(f) => f.every().unwrap_or(1),
        }
    }
}

/// The logger's own iceoryx2 subscriptions of a run. Unlike an observer's
/// [`shared::feed::IpcFeed`] they are taken at once (creating the services if need
/// be, so a logger started first sees tick 0, and counting towards the
/// plant's `--wait-subscribers`), hold the services' largest buffer, and
/// outlive the run: the logger ends on what the samples say (last tick, safe
/// stop, silence).
pub struct Ipc {
    prefix: String,
    buffer: usize,
    state: Sub<PlantState>,
    command: Sub<JointCommand>,
    telemetry: Sub<Telemetry>,
    // Dropped last: the node must outlive its ports.
    _node: iceoryx2::node::Node<IpcService>,
}

impl Ipc {
    /// Opens the run's services under `prefix` (existing ones as they are,
    /// missing ones created with buffers of `asked` samples) and subscribes to
    /// the three with the largest buffer all of them allow.
    pub fn open(prefix: &str, asked: usize) -> Result<Self> {
        let node = services::node("logger")?;
        let state_service = services::open_observer::<PlantState>(&node, prefix, asked)?;
        let command_service = services::open_observer::<JointCommand>(&node, prefix, asked)?;
        let telemetry_service = services::open_observer::<Telemetry>(&node, prefix, asked)?;
        let buffer = services::max_buffer(&state_service)
            .min(services::max_buffer(&command_service))
            .min(services::max_buffer(&telemetry_service));
        Ok(Self {
            prefix: prefix.to_string(),
            buffer,
            state: services::subscriber(&state_service, prefix, buffer)?,
            command: services::subscriber(&command_service, prefix, buffer)?,
            telemetry: services::subscriber(&telemetry_service, prefix, buffer)?,
            _node: node,
        })
    }

    /// The receive buffer of each subscription (samples).
    pub fn buffer(&self) -> usize {
        self.buffer
    }
}

impl Feed for Ipc {
    fn drain(&mut self, out: &mut dyn FnMut(Message)) -> Result<usize, FeedError> {
        let subs = RunSubs {
            state: Some(&self.state),
            command: Some(&self.command),
            telemetry: Some(&self.telemetry),
        };
        subs.take(&self.prefix, BATCH, out)
    }

    fn status(&mut self) -> FeedStatus {
        FeedStatus::Live
    }

    fn describe(&self) -> String {
        format!("iceoryx2 prefix {}", self.prefix)
    }
}
