//! The controller's iceoryx2 ports, all created before the loop.
//!
//! Creation order is part of the start-up handshake (docs/CONTRACT.md): the
//! `state` subscriber first, then the `telemetry` publisher, the `command`
//! publisher last. A plant that sees a `command` publisher therefore knows the
//! controller is subscribed to `state` and ready.

use anyhow::{Context, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::Node;
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::{self, Ipc, Service, LOOP_BUFFER};

/// Node, services and ports of the controller.
pub struct Ports {
    /// The run prefix.
    pub prefix: String,
    /// Latest plant states.
    pub state: Subscriber<Ipc, PlantState, ()>,
    /// Commands to the plant.
    pub command: Publisher<Ipc, JointCommand, ()>,
    /// Per-tick telemetry.
    pub telemetry: Publisher<Ipc, Telemetry, ()>,
    // Dropped last: the ports above borrow nothing from it, but the node must
    // outlive them for a clean shutdown.
    _node: Node<Ipc>,
}

impl Ports {
    /// Opens the services of run `prefix` and creates the ports in handshake order.
    pub fn open(prefix: &str, logger_buffer: usize) -> Result<Self> {
        let node = services::node("controller")?;
        let state_service = services::open_state(&node, prefix, logger_buffer)?;
        let command_service = services::open_command(&node, prefix, logger_buffer)?;
        let telemetry_service = services::open_telemetry(&node, prefix, logger_buffer)?;
        let state = services::subscriber(&state_service, prefix, Service::State, LOOP_BUFFER)?;
        let telemetry = services::publisher(&telemetry_service, prefix, Service::Telemetry)?;
        let command = services::publisher(&command_service, prefix, Service::Command)?;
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
    pub fn send_command(&self, c: JointCommand) -> Result<()> {
        self.command
            .send_copy(c)
            .map(|_| ())
            .map_err(|e| anyhow::anyhow!("{e:?}"))
            .with_context(|| format!("cannot publish on `{}/command`", self.prefix))
    }

    /// Publishes telemetry.
    pub fn send_telemetry(&self, t: Telemetry) -> Result<()> {
        self.telemetry
            .send_copy(t)
            .map(|_| ())
            .map_err(|e| anyhow::anyhow!("{e:?}"))
            .with_context(|| format!("cannot publish on `{}/telemetry`", self.prefix))
    }
}
