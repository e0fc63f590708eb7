//! [`ZenohFeed`]: the [`Feed`] of a bridged run on the far side of Zenoh, so
//! the monitor and the logger read a remote run as they read a local one.
//!
//! It connects to the endpoints named (listening on none), subscribes to the
//! three keys of the run and to its bridge's liveliness token, and decodes
//! each sample with the contract's `from_bytes` (a sample of another length
//! is counted in [`ZenohFeed::undecodable`] and dropped, never delivered).
//! It is [`FeedStatus::Waiting`] until a sample arrives, [`FeedStatus::Live`]
//! then, and [`FeedStatus::Ended`] once the bridge's token is withdrawn (the
//! run ended, the bridge stopped or its session died) and nothing more
//! arrived for [`ZenohFeed::END_GRACE`].
//!
//! Each subscription queues up to [`ZenohFeed::QUEUE`] samples; a reader that
//! falls further behind holds up Zenoh's reception (TCP back-pressure) and so
//! the bridge, whose iceoryx2 buffer then overflows: ticks are lost at the
//! bridge and show as gaps, never as a wait of the loop.

use std::time::{Duration, Instant};

use shared::feed::{Feed, FeedError, FeedStatus, Message};
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::{self, Service};
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Session, Wait};

use crate::{keys, session, BridgeError};

type Sub = Subscriber<FifoChannelHandler<Sample>>;

/// A run bridged to Zenoh, read from the far side.
pub struct ZenohFeed {
    prefix: String,
    connect: Vec<String>,
    subs: [Sub; 3],
    tokens: Sub,
    seen: bool,
    withdrawn: Option<Instant>,
    ended: bool,
    every: Option<u64>,
    undecodable: u64,
    // Dropped last.
    _session: Session,
}

impl ZenohFeed {
    /// Samples each subscription holds before Zenoh's reception waits.
    pub const QUEUE: usize = 16_384;
    /// How long after the token is withdrawn a quiet feed reports
    /// [`FeedStatus::Ended`] (samples sent before the withdrawal may still be
    /// on their way).
    pub const END_GRACE: Duration = Duration::from_millis(300);

    /// A feed of run `prefix` through the bridge(s) at `connect`.
    pub fn new(connect: &[String], prefix: &str) -> Result<Self, BridgeError> {
        services::validate_prefix(prefix).map_err(BridgeError::Input)?;
        if connect.is_empty() {
            return Err(BridgeError::Input(
                "a Zenoh feed needs an endpoint to connect to".into(),
            ));
        }
        let session = session::open(&[], connect)?;
        let sub = |key: String| {
            session
                .declare_subscriber(key.clone())
                .with(zenoh::handlers::FifoChannel::new(Self::QUEUE))
                .wait()
                .map_err(|e| BridgeError::zenoh(format!("subscriber on `{key}`"), e))
        };
        // Telemetry first and state last: a bridge that sees this feed's
        // `state` subscriber has seen the other two (declarations arrive in
        // order), which is what `fnnpid bridge` prints and the tests wait for.
        let telemetry = sub(keys::data(prefix, Service::Telemetry))?;
        let command = sub(keys::data(prefix, Service::Command))?;
        let state = sub(keys::data(prefix, Service::State))?;
        let subs = [state, command, telemetry];
        let key = keys::tokens(prefix);
        let tokens = session
            .liveliness()
            .declare_subscriber(key.clone())
            .history(true)
            .with(zenoh::handlers::FifoChannel::new(64))
            .wait()
            .map_err(|e| BridgeError::zenoh(format!("liveliness subscriber on `{key}`"), e))?;
        Ok(Self {
            prefix: prefix.to_string(),
            connect: connect.to_vec(),
            subs,
            tokens,
            seen: false,
            withdrawn: None,
            ended: false,
            every: None,
            undecodable: 0,
            _session: session,
        })
    }

    /// The bridge's `--every`, once its token was seen.
    pub fn every(&self) -> Option<u64> {
        self.every
    }

    /// Samples dropped because they were not one message of their key's type.
    pub fn undecodable(&self) -> u64 {
        self.undecodable
    }

    fn watch_tokens(&mut self) -> Result<(), FeedError> {
        while let Some(s) = self.tokens.try_recv().map_err(|e| self.err("token", e))? {
            match s.kind() {
                SampleKind::Put => {
                    self.withdrawn = None;
                    if let Some(n) = keys::every_of(s.key_expr().as_str()) {
                        self.every = Some(n);
                    }
                }
                SampleKind::Delete => self.withdrawn = Some(Instant::now()),
            }
        }
        Ok(())
    }

    fn err(&self, what: &str, e: impl std::fmt::Display) -> FeedError {
        FeedError::Receive {
            service: format!("{}/{}/{what}", keys::ROOT, self.prefix),
            detail: e.to_string(),
        }
    }
}

impl Feed for ZenohFeed {
    fn drain(&mut self, out: &mut dyn FnMut(Message)) -> Result<usize, FeedError> {
        if self.ended {
            return Ok(0);
        }
        self.watch_tokens()?;
        let cap = Self::QUEUE;
        let mut n = 0;
        for (i, s) in [Service::State, Service::Command, Service::Telemetry]
            .into_iter()
            .enumerate()
        {
            for _ in 0..cap {
                let Some(sample) = self.subs[i]
                    .try_recv()
                    .map_err(|e| self.err(s.suffix(), e))?
                else {
                    break;
                };
                let bytes = sample.payload().to_bytes();
                let m = match s {
                    Service::State => PlantState::from_bytes(&bytes).map(Message::State),
                    Service::Command => JointCommand::from_bytes(&bytes).map(Message::Command),
                    Service::Telemetry => Telemetry::from_bytes(&bytes).map(Message::Telemetry),
                };
                match m {
                    Ok(m) => {
                        self.seen = true;
                        out(m);
                        n += 1;
                    }
                    Err(_) => self.undecodable += 1,
                }
            }
        }
        if n == 0
            && self
                .withdrawn
                .is_some_and(|t| t.elapsed() >= Self::END_GRACE)
        {
            self.ended = true;
        }
        Ok(n)
    }

    fn status(&mut self) -> FeedStatus {
        match (self.ended, self.seen) {
            (true, _) => FeedStatus::Ended,
            (false, true) => FeedStatus::Live,
            (false, false) => FeedStatus::Waiting,
        }
    }

    fn describe(&self) -> String {
        format!(
            "Zenoh {}/{}/* via {}",
            keys::ROOT,
            self.prefix,
            self.connect.join(", ")
        )
    }
}
