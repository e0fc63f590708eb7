//! The two sides of the contract as ports: [`PlantPorts`] for whatever plays
//! the plant (`plant_sim`, a hardware I/O process, the replay) and
//! [`ControllerPorts`] for the controller, each created before the loop in the
//! order the start-up handshake needs (docs/CONTRACT.md):
//!
//! * the plant creates its `command` subscriber, then its `state` publisher,
//!   and waits ([`PlantPorts::wait_for_controller`]) until a controller's
//!   `command` publisher exists and `state` has enough subscribers;
//! * the controller creates its `state` subscriber first, then `telemetry`,
//!   and its `command` publisher last: a plant that sees a `command` publisher
//!   knows the controller is subscribed to `state` and ready.
//!
//! Both sides let iceoryx2 update their connections between ticks
//! (`update_connections`), so a subscriber joining or leaving (a logger
//! restarting) is not paid for inside a tick's `send()`. Sending and receiving
//! allocate nothing but on the error path.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::Node;

use crate::clock::now_ns;
use crate::msg::{JointCommand, PlantState, Telemetry};
use crate::services::{self, Factory, Ipc, Service, ServiceError, LOOP_BUFFER};
use crate::signal::stop_signal;

/// What can go wrong with the ports once they exist.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    /// Opening a service or creating a port failed.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// A `send()` failed.
    #[error("cannot publish on `{service}`: {detail}")]
    Send {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// A `receive()` failed.
    #[error("cannot receive on `{service}`: {detail}")]
    Receive {
        /// The full service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The start-up handshake timed out with no controller (no `command`
    /// publisher).
    #[error(
        "no controller on `{prefix}/command` within {timeout_ms} ms (runtime.startup_timeout_ms); \
         seen no command publisher, {subscribers} state subscriber(s) in the {}: \
         every process of a run must use the same (docs/CONTRACT.md, \"The iceoryx2 namespace\")",
        crate::namespace::namespace().map(|n| n.describe()).unwrap_or_default()
    )]
    NoController {
        /// The run prefix.
        prefix: String,
        /// How long the plant waited (ms).
        timeout_ms: u64,
        /// `state` subscribers seen at the end.
        subscribers: usize,
    },
    /// The controller is there, but `state` did not reach the subscribers
    /// the plant was told to wait for (`--wait-subscribers`: the controller
    /// and, under `fnnpid run`, the logger and the observers of
    /// `--wait-observers`; a plant started by hand may wait for no logger).
    #[error(
        "the controller is on `{prefix}/command`, but `{prefix}/state` has {subscribers} of the \
         {wanted} subscribers waited for after {timeout_ms} ms (runtime.startup_timeout_ms): {}; \
         start the missing ones, or wait for fewer",
        waited_for(*wanted)
    )]
    TooFewSubscribers {
        /// The run prefix.
        prefix: String,
        /// How long the plant waited (ms).
        timeout_ms: u64,
        /// `state` subscribers seen at the end.
        subscribers: usize,
        /// `state` subscribers waited for.
        wanted: usize,
    },
}

/// Who the `wanted` subscribers of [`PortError::TooFewSubscribers`] are.
/// The plant knows only their number (`--wait-subscribers`), not whether a
/// logger is among them: `fnnpid run` counts the logger and its
/// `--wait-observers`, a plant started by hand whatever it was given.
fn waited_for(wanted: usize) -> String {
    match wanted.saturating_sub(1) {
        0 => "the controller".to_string(),
        others => format!(
            "the controller plus {others} other(s): the logger and the observers of fnnpid run \
             --wait-observers, or what the plant's --wait-subscribers counts beyond the controller"
        ),
    }
}

/// How the start-up handshake ended, short of a timeout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handshake {
    /// The controller is there: publish state 0.
    Ready,
    /// A signal asked the process to stop (its number).
    Stopped(i32),
    /// The caller's check said to give up (its peer died, for example).
    Abandoned,
}

/// Publishes a copy of `value` on `port` (of `service` under `prefix`).
/// Allocates nothing but on the error path.
fn send<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    port: &Publisher<Ipc, T, ()>,
    prefix: &str,
    service: Service,
    value: T,
) -> Result<(), PortError> {
    port.send_copy(value)
        .map(|_| ())
        .map_err(|e| PortError::Send {
            service: service.name(prefix),
            detail: format!("{e:?}"),
        })
}

fn receive_error(prefix: &str, service: Service, e: impl std::fmt::Debug) -> PortError {
    PortError::Receive {
        service: service.name(prefix),
        detail: format!("{e:?}"),
    }
}

/// The plant's side of the contract: `command` in, `state` out.
pub struct PlantPorts {
    prefix: String,
    command_service: Factory<JointCommand>,
    state_service: Factory<PlantState>,
    command: Subscriber<Ipc, JointCommand, ()>,
    state: Publisher<Ipc, PlantState, ()>,
    // Dropped last: the node must outlive its ports.
    _node: Node<Ipc>,
}

impl PlantPorts {
    /// Opens the services of run `prefix` with node `node_name` and creates the
    /// ports in handshake order: the `command` subscriber, then the `state`
    /// publisher (one per prefix: a second plant is refused with
    /// [`ServiceError::AlreadyRunning`]).
    pub fn open(node_name: &str, prefix: &str, logger_buffer: usize) -> Result<Self, ServiceError> {
        let node = services::node(node_name)?;
        let state_service = services::open::<PlantState>(&node, prefix, logger_buffer)?;
        let command_service = services::open::<JointCommand>(&node, prefix, logger_buffer)?;
        let command = services::subscriber(&command_service, prefix, LOOP_BUFFER)?;
        let state = services::publisher(&state_service, prefix)?;
        Ok(Self {
            prefix: prefix.to_string(),
            command_service,
            state_service,
            command,
            state,
            _node: node,
        })
    }

    /// The run prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// `command` publishers and `state` subscribers now.
    pub fn peers(&self) -> (usize, usize) {
        let (publishers, _) = services::peers(&self.command_service);
        let (_, subscribers) = services::peers(&self.state_service);
        (publishers, subscribers)
    }

    /// The start-up handshake: waits until a controller's `command` publisher
    /// exists (it is created after its `state` subscriber) and the `state`
    /// service has at least `subscribers` subscribers; looks every millisecond.
    /// It ends early on a stop signal, or when `go_on` returns false (the
    /// caller's own check, such as a child process still running).
    pub fn wait_for_controller(
        &self,
        subscribers: usize,
        timeout_ms: u64,
        mut go_on: impl FnMut() -> bool,
    ) -> Result<Handshake, PortError> {
        let deadline = now_ns() + timeout_ms * 1_000_000;
        loop {
            let (pubs, subs) = self.peers();
            if pubs >= 1 && subs >= subscribers {
                return Ok(Handshake::Ready);
            }
            if let Some(sig) = stop_signal() {
                return Ok(Handshake::Stopped(sig));
            }
            if !go_on() {
                return Ok(Handshake::Abandoned);
            }
            if now_ns() >= deadline {
                let prefix = self.prefix.clone();
                return Err(if pubs >= 1 {
                    PortError::TooFewSubscribers {
                        prefix,
                        timeout_ms,
                        subscribers: subs,
                        wanted: subscribers,
                    }
                } else {
                    PortError::NoController {
                        prefix,
                        timeout_ms,
                        subscribers: subs,
                    }
                });
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }

    /// [`Self::wait_for_controller`] for a plant with no check of its own to
    /// give up on (so it never ends [`Handshake::Abandoned`]): `None` once the
    /// controller is there, else the stop signal that ended the wait.
    pub fn wait_for_controller_or_stop(
        &self,
        subscribers: usize,
        timeout_ms: u64,
    ) -> Result<Option<i32>, PortError> {
        Ok(
            match self.wait_for_controller(subscribers, timeout_ms, || true)? {
                Handshake::Stopped(sig) => Some(sig),
                Handshake::Ready | Handshake::Abandoned => None,
            },
        )
    }

    /// Lets iceoryx2 map or release the connections of subscribers that joined
    /// or left (a logger restarting) now, between ticks, not inside the next
    /// state's `send()`. Best effort: a failure shows again in `send()`.
    pub fn update_connections(&self) {
        let _ = self.state.update_connections();
        let _ = self.command.update_connections();
    }

    /// Publishes a state.
    pub fn publish(&self, s: PlantState) -> Result<(), PortError> {
        send(&self.state, &self.prefix, Service::State, s)
    }

    /// The oldest command not yet taken, if any.
    pub fn next_command(&self) -> Result<Option<JointCommand>, PortError> {
        Ok(self
            .command
            .receive()
            .map_err(|e| receive_error(&self.prefix, Service::Command, e))?
            .map(|s| *s.payload()))
    }
}

/// The controller's side of the contract: `state` in, `command` and
/// `telemetry` out.
pub struct ControllerPorts {
    /// The run prefix.
    pub prefix: String,
    /// Latest plant states.
    pub state: Subscriber<Ipc, PlantState, ()>,
    /// Commands to the plant.
    pub command: Publisher<Ipc, JointCommand, ()>,
    /// Per-tick telemetry.
    pub telemetry: Publisher<Ipc, Telemetry, ()>,
    // Dropped last: the node must outlive its ports.
    _node: Node<Ipc>,
}

impl ControllerPorts {
    /// Opens the services of run `prefix` and creates the ports in handshake
    /// order: `state` subscriber, `telemetry` publisher, `command` publisher.
    pub fn open(prefix: &str, logger_buffer: usize) -> Result<Self, ServiceError> {
        let node = services::node("controller")?;
        let state_service = services::open::<PlantState>(&node, prefix, logger_buffer)?;
        let command_service = services::open::<JointCommand>(&node, prefix, logger_buffer)?;
        let telemetry_service = services::open::<Telemetry>(&node, prefix, logger_buffer)?;
        let state = services::subscriber(&state_service, prefix, LOOP_BUFFER)?;
        let telemetry = services::publisher(&telemetry_service, prefix)?;
        let command = services::publisher(&command_service, prefix)?;
        Ok(Self {
            prefix: prefix.to_string(),
            state,
            command,
            telemetry,
            _node: node,
        })
    }

    /// Lets iceoryx2 map or release the connections of subscribers that joined
    /// or left since the last call (a logger restarting), so that cost is not
    /// paid inside the next `send()`. Cheap when nothing changed (one counter
    /// compared per port). Best effort: a failure here shows again in `send()`.
    pub fn update_connections(&self) {
        let _ = self.command.update_connections();
        let _ = self.telemetry.update_connections();
        let _ = self.state.update_connections();
    }

    /// Publishes a command.
    pub fn send_command(&self, c: JointCommand) -> Result<(), PortError> {
        send(&self.command, &self.prefix, Service::Command, c)
    }

    /// Publishes telemetry.
    pub fn send_telemetry(&self, t: Telemetry) -> Result<(), PortError> {
        send(&self.telemetry, &self.prefix, Service::Telemetry, t)
    }
}
