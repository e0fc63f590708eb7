//! A source of one run's contract messages as they arrive, independent of the
//! transport: [`Feed`] is what an observer (the monitor, a bridge, the
//! logger) reads; [`IpcFeed`] is its iceoryx2 implementation, beside it.
//!
//! An observer never publishes and never creates a service: [`IpcFeed`] opens
//! the run's services only once they exist and the controller has finished the
//! start-up handshake (its `command` publisher is there), so its subscribers
//! never count towards the plant's `--wait-subscribers`, and it leaves no
//! service behind when the run is not there. When the controller's publishers
//! are gone it takes what is still buffered, then drops its ports and services
//! ([`FeedStatus::Ended`]), so a finished run's services go away with the run.
//!
//! Its subscriptions are small (default [`IpcFeed::DEFAULT_BUFFER`] samples,
//! capped at the service's largest): a subscriber that falls behind loses its
//! oldest samples (safe overflow), it never slows a publisher. A subscriber
//! joining or leaving is paid for by the loop between ticks (`ports.rs`,
//! `update_connections`), as for a logger restarting.

use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::msg::{JointCommand, PlantState, Telemetry};
use crate::services::{self, Factory, Ipc, Service, ServiceError};

mod runs;
mod subs;

use runs::exists;
pub use runs::{live_run_prefixes, run_prefixes};
use subs::subscribe;
pub use subs::RunSubs;

/// One contract message of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// A plant state (`<prefix>/state`).
    State(PlantState),
    /// A controller command (`<prefix>/command`).
    Command(JointCommand),
    /// A controller telemetry sample (`<prefix>/telemetry`).
    Telemetry(Telemetry),
}

/// Where a run is, as far as a feed can tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeedStatus {
    /// No run seen yet under this name (nothing there, or still starting).
    Waiting,
    /// The run is publishing.
    Live,
    /// The run's publishers have gone after being seen; nothing more will come.
    Ended,
}

/// Why a feed could not deliver.
#[derive(Debug, thiserror::Error)]
pub enum FeedError {
    /// A service could not be opened or a port created (another contract
    /// version, no subscriber slot left, another user's run …).
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// Receiving failed.
    #[error("cannot receive on `{service}`: {detail}")]
    Receive {
        /// The service (or transport channel) name.
        service: String,
        /// The transport's error.
        detail: String,
    },
    /// Every subscriber slot of a service is taken (the run's own, the
    /// logger's and other observers'): this feed joins once one is free.
    #[error(
        "`{service}` has no subscriber slot left (all {max} are taken by the run and other \
         observers); this monitor joins when one is closed"
    )]
    NoSlot {
        /// The service name.
        service: String,
        /// Its subscriber slots.
        max: usize,
    },
    /// Anything else the transport reports.
    #[error("{0}")]
    Transport(String),
}

/// A source of one run's messages. Object-safe: `Box<dyn Feed>`.
pub trait Feed {
    /// Hands every message received since the last call to `out`, oldest first
    /// (per service), and returns how many. Never blocks.
    fn drain(&mut self, out: &mut dyn FnMut(Message)) -> Result<usize, FeedError>;
    /// Where the run is now.
    fn status(&mut self) -> FeedStatus;
    /// What this feed reads, for people: e.g. `iceoryx2 prefix fnnpid-12-ab`.
    fn describe(&self) -> String;
}

/// An iceoryx2 subscriber of a contract payload, as [`services::subscriber`]
/// makes it.
pub type Sub<T> = Subscriber<Ipc, T, ()>;

/// The services and subscriptions of a live run.
struct Ports {
    // Only counted (publishers), never subscribed unless asked for.
    command_service: Factory<JointCommand>,
    telemetry_service: Factory<Telemetry>,
    state: Option<(Factory<PlantState>, Sub<PlantState>)>,
    command: Option<Sub<JointCommand>>,
    telemetry: Option<Sub<Telemetry>>,
}

impl Ports {
    /// The controller's publishers (`command`, `telemetry`) still there.
    fn controller_present(&self) -> bool {
        services::peers(&self.command_service).0 + services::peers(&self.telemetry_service).0 > 0
    }
}

/// The iceoryx2 observer of `<prefix>/{state,command,telemetry}`.
pub struct IpcFeed {
    prefix: String,
    wanted: Vec<Service>,
    buffer: usize,
    ports: Option<Ports>,
    ended: bool,
    last_try: Option<Instant>,
    // Dropped last: the node must outlive its ports.
    node: Node<Ipc>,
}

impl IpcFeed {
    /// Default receive buffer of each subscription (samples): 256 ms of a
    /// 1 kHz run, so a reader polling at 20 Hz loses nothing.
    pub const DEFAULT_BUFFER: usize = 256;
    /// How often a feed still waiting looks for its run.
    pub const RETRY: Duration = Duration::from_millis(200);

    /// A feed of run `prefix` subscribing to `wanted` (each at most once) with
    /// a receive buffer of `buffer` samples. Creates only the iceoryx2 node
    /// (`node_name`); the services are opened once the run is there.
    pub fn new(
        node_name: &str,
        prefix: &str,
        wanted: &[Service],
        buffer: usize,
    ) -> Result<Self, FeedError> {
        services::validate_prefix(prefix).map_err(ServiceError::Prefix)?;
        let mut w = Vec::new();
        for s in wanted {
            if !w.contains(s) {
                w.push(*s);
            }
        }
        Ok(Self {
            prefix: prefix.to_string(),
            wanted: w,
            buffer: buffer.max(1),
            ports: None,
            ended: false,
            last_try: None,
            node: services::node(node_name)?,
        })
    }

    /// The run prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The node, for listing runs ([`run_prefixes`]) without a second one.
    pub fn node(&self) -> &Node<Ipc> {
        &self.node
    }

    /// Opens the run's services and subscribes, if the controller is there.
    fn connect(&mut self) -> Result<(), FeedError> {
        let (node, prefix) = (&self.node, self.prefix.as_str());
        if !exists(node, &Service::Command.name(prefix)) {
            return Ok(());
        }
        let command_service = services::open_existing::<JointCommand>(node, prefix)?;
        if services::peers(&command_service).0 == 0 {
            // The handshake is not done: subscribing now would count as one of
            // the plant's awaited subscribers. Hold nothing, look again later.
            return Ok(());
        }
        let telemetry_service = services::open_existing::<Telemetry>(node, prefix)?;
        let mut ports = Ports {
            command_service,
            telemetry_service,
            state: None,
            command: None,
            telemetry: None,
        };
        for s in self.wanted.clone() {
            match s {
                Service::State => {
                    let f = services::open_existing::<PlantState>(node, prefix)?;
                    let sub = subscribe(&f, prefix, self.buffer)?;
                    ports.state = Some((f, sub));
                }
                Service::Command => {
                    let sub = subscribe(&ports.command_service, prefix, self.buffer)?;
                    ports.command = Some(sub);
                }
                Service::Telemetry => {
                    let sub = subscribe(&ports.telemetry_service, prefix, self.buffer)?;
                    ports.telemetry = Some(sub);
                }
            }
        }
        self.ports = Some(ports);
        Ok(())
    }

    /// Takes what the subscriptions hold, at most a few buffers' worth each.
    fn take(&self, ports: &Ports, out: &mut dyn FnMut(Message)) -> Result<usize, FeedError> {
        let subs = RunSubs {
            state: ports.state.as_ref().map(|(_, s)| s),
            command: ports.command.as_ref(),
            telemetry: ports.telemetry.as_ref(),
        };
        subs.take(&self.prefix, self.buffer.saturating_mul(4), out)
    }
}

impl Feed for IpcFeed {
    fn drain(&mut self, out: &mut dyn FnMut(Message)) -> Result<usize, FeedError> {
        if self.ended {
            return Ok(0);
        }
        if self.ports.is_none() {
            if self.last_try.is_some_and(|t| t.elapsed() < Self::RETRY) {
                return Ok(0);
            }
            self.last_try = Some(Instant::now());
            self.connect()?;
        }
        let Some(ports) = self.ports.take() else {
            return Ok(0);
        };
        let mut n = self.take(&ports, out)?;
        if ports.controller_present() {
            self.ports = Some(ports);
        } else {
            // Gone: what it published before going is still buffered.
            n += self.take(&ports, out)?;
            drop(ports);
            self.ended = true;
        }
        Ok(n)
    }

    fn status(&mut self) -> FeedStatus {
        match (&self.ports, self.ended) {
            (_, true) => FeedStatus::Ended,
            (Some(_), false) => FeedStatus::Live,
            (None, false) => FeedStatus::Waiting,
        }
    }

    fn describe(&self) -> String {
        format!("iceoryx2 prefix {}", self.prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_feed_is_object_safe_and_a_missing_run_leaves_nothing() {
        let prefix = format!("feedtest-{}", std::process::id());
        let mut f: Box<dyn Feed> = Box::new(
            IpcFeed::new(
                "feedtest",
                &prefix,
                &[Service::State, Service::Telemetry],
                8,
            )
            .expect("node"),
        );
        assert_eq!(f.status(), FeedStatus::Waiting);
        let mut seen = 0;
        assert_eq!(f.drain(&mut |_| seen += 1).expect("drain"), 0);
        assert_eq!(seen, 0);
        assert_eq!(f.status(), FeedStatus::Waiting);
        assert!(f.describe().contains(&prefix));
        let node = services::node("feedtest-list").expect("node");
        assert!(
            !exists(&node, &Service::Command.name(&prefix)),
            "the feed created a service"
        );
        assert!(!run_prefixes(&node).expect("list").contains(&prefix));
    }

    #[test]
    fn a_live_run_is_seen_drained_and_let_go_when_its_controller_goes() {
        let prefix = format!("feedlive-{}", std::process::id());
        let node = services::node("feedtest-run").expect("node");
        let state = services::open::<PlantState>(&node, &prefix, 64).expect("state");
        let command = services::open::<JointCommand>(&node, &prefix, 64).expect("command");
        let telemetry = services::open::<Telemetry>(&node, &prefix, 64).expect("telemetry");
        let mut feed = IpcFeed::new(
            "feedtest",
            &prefix,
            &[Service::State, Service::Telemetry],
            8,
        )
        .expect("node");
        // A plant without a controller: the feed waits and subscribes to nothing.
        let plant = services::publisher(&state, &prefix).expect("pub");
        assert_eq!(feed.drain(&mut |_| {}).expect("drain"), 0);
        assert_eq!(feed.status(), FeedStatus::Waiting);
        assert_eq!(services::peers(&state), (1, 0));
        assert!(run_prefixes(feed.node()).expect("list").contains(&prefix));
        assert!(!live_run_prefixes(feed.node())
            .expect("list")
            .contains(&prefix));

        let tele = services::publisher(&telemetry, &prefix).expect("pub");
        let cmd = services::publisher(&command, &prefix).expect("pub");
        std::thread::sleep(IpcFeed::RETRY);
        assert_eq!(feed.drain(&mut |_| {}).expect("drain"), 0);
        assert_eq!(feed.status(), FeedStatus::Live);
        assert!(live_run_prefixes(feed.node())
            .expect("list")
            .contains(&prefix));
        // It subscribed to state and telemetry, not to command, and publishes nothing.
        assert_eq!(services::peers(&state), (1, 1));
        assert_eq!(services::peers(&command), (1, 0));
        assert_eq!(services::peers(&telemetry), (1, 1));
        for tick in 0..3 {
            plant
                .send_copy(PlantState {
                    tick,
                    ..PlantState::default()
                })
                .expect("send");
            tele.send_copy(Telemetry {
                tick,
                ..Telemetry::default()
            })
            .expect("send");
            cmd.send_copy(JointCommand {
                tick,
                ..JointCommand::default()
            })
            .expect("send");
        }
        let mut got = Vec::new();
        assert_eq!(feed.drain(&mut |m| got.push(m)).expect("drain"), 6);
        let ticks: Vec<(bool, u64)> = got
            .iter()
            .map(|m| match m {
                Message::State(s) => (true, s.tick),
                Message::Telemetry(t) => (false, t.tick),
                Message::Command(_) => panic!("not subscribed to command"),
            })
            .collect();
        assert_eq!(
            ticks,
            [
                (true, 0),
                (true, 1),
                (true, 2),
                (false, 0),
                (false, 1),
                (false, 2)
            ]
        );

        // The controller goes after one last sample: it is delivered, then the
        // feed lets the services go.
        tele.send_copy(Telemetry {
            tick: 3,
            ..Telemetry::default()
        })
        .expect("send");
        drop((cmd, tele));
        let mut last = Vec::new();
        feed.drain(&mut |m| last.push(m)).expect("drain");
        assert_eq!(
            last,
            [Message::Telemetry(Telemetry {
                tick: 3,
                ..Telemetry::default()
            })]
        );
        assert_eq!(feed.status(), FeedStatus::Ended);
        assert_eq!(services::peers(&state), (1, 0));
        assert_eq!(feed.drain(&mut |_| {}).expect("drain"), 0);
    }

    #[test]
    fn a_bad_prefix_is_refused() {
        let e = IpcFeed::new("feedtest", "a/b", &[Service::State], 8).err();
        assert!(matches!(
            e,
            Some(FeedError::Service(ServiceError::Prefix(_)))
        ));
    }
}
