//! One side of the loop played by a test: the plant for a `controller` under
//! test, or the controller for a `plant_sim` under test. [`LoopPeer`] opens
//! the node and the `state` and `command` services of the run, and creates
//! that side's two ports in its handshake order (the subscriber first, the
//! publisher last), as `shared::ports` does for the real processes.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::Node;
use shared::msg::{JointCommand, PlantState};
use shared::services::{self, Factory, Ipc, Payload, LOOP_BUFFER};

/// The node and the `state` and `command` services of run `prefix`, held by
/// a test that plays one side of the loop.
pub struct LoopPeer {
    /// The run prefix.
    pub prefix: String,
    /// The `state` service.
    pub states: Factory<PlantState>,
    /// The `command` service.
    pub commands: Factory<JointCommand>,
    /// Dropped last (fields drop in order): the node outlives its services.
    pub node: Node<Ipc>,
}

impl LoopPeer {
    /// Node `node_name` and the `state` and `command` services of run
    /// `prefix` (created with receive buffers up to `buffer` where new).
    pub fn open(node_name: &str, prefix: &str, buffer: usize) -> Self {
        let node = services::node(node_name).expect("the test's node");
        Self {
            prefix: prefix.to_string(),
            states: services::open(&node, prefix, buffer).expect("the state service"),
            commands: services::open(&node, prefix, buffer).expect("the command service"),
            node,
        }
    }

    /// Another service of the run (`telemetry`), through the same node.
    pub fn service<T: Payload>(&self, buffer: usize) -> Factory<T> {
        services::open(&self.node, &self.prefix, buffer).expect("the service")
    }

    /// A subscriber of `service` with a receive buffer of `buffer`.
    pub fn subscriber<T: Payload>(
        &self,
        service: &Factory<T>,
        buffer: usize,
    ) -> Subscriber<Ipc, T, ()> {
        services::subscriber(service, &self.prefix, buffer).expect("the test's subscriber")
    }

    /// The publisher of `service` (the only one the run may have).
    pub fn publisher<T: Payload>(&self, service: &Factory<T>) -> Publisher<Ipc, T, ()> {
        services::publisher(service, &self.prefix).expect("the test's publisher")
    }

    /// The plant's ports, in its order: the `command` subscriber (the loop's
    /// buffer, [`LOOP_BUFFER`]), then the `state` publisher.
    pub fn plant_side(
        &self,
    ) -> (
        Subscriber<Ipc, JointCommand, ()>,
        Publisher<Ipc, PlantState, ()>,
    ) {
        let commands = self.subscriber(&self.commands, LOOP_BUFFER);
        (commands, self.publisher(&self.states))
    }

    /// The controller's ports, in its order: the `state` subscriber (receive
    /// buffer `buffer`), then the `command` publisher, whose creation is the
    /// handshake's last step.
    pub fn controller_side(
        &self,
        buffer: usize,
    ) -> (
        Subscriber<Ipc, PlantState, ()>,
        Publisher<Ipc, JointCommand, ()>,
    ) {
        let states = self.subscriber(&self.states, buffer);
        (states, self.publisher(&self.commands))
    }
}
