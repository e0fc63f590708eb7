//! Opening the run's services from the tools side (logger, launcher).
//!
//! Every process must open a service with the same quality of service, or the
//! opener's requirements may not be met (or a second controller may slip in),
//! so the settings follow `shared::services`. (Interim: mirrors the names and
//! settings until `shared::services` offers open helpers.)

use anyhow::{anyhow, Result};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use shared::msg::{JointCommand, PlantState, Telemetry};
use shared::services::Service;
use shared::Scenario;

/// The iceoryx2 service type of every run: inter-process.
pub type Ipc = ipc::Service;

/// Receive buffer of a logging subscriber (samples per service), also the
/// services' `subscriber_max_buffer_size`.
pub fn logger_buffer(_scenario: &Scenario) -> usize {
    16_384
}

/// A subscriber of payload `T`.
pub type Sub<T> = Subscriber<Ipc, T, ()>;

/// Creates a node named `name` for the run with `prefix`.
pub fn node(_prefix: &str, name: &str) -> Result<Node<Ipc>> {
    let name = NodeName::new(name).map_err(|e| anyhow!("invalid node name `{name}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .create::<Ipc>()
        .map_err(|e| anyhow!("cannot create an iceoryx2 node: {e:?}"))
}

fn service_name(s: Service, prefix: &str) -> Result<ServiceName> {
    let name = s.name(prefix);
    ServiceName::new(&name).map_err(|e| anyhow!("invalid service name `{name}`: {e:?}"))
}

macro_rules! opener {
    ($fn:ident, $svc:expr, $ty:ty, $what:literal) => {
        #[doc = concat!("Opens (or creates) the ", $what, " service of the run.")]
        pub fn $fn(
            node: &Node<Ipc>,
            prefix: &str,
            scenario: &Scenario,
        ) -> Result<PortFactory<Ipc, $ty, ()>> {
            node.service_builder(&service_name($svc, prefix)?)
                .publish_subscribe::<$ty>()
                .enable_safe_overflow(true)
                .subscriber_max_buffer_size(logger_buffer(scenario))
                .history_size(0)
                .max_publishers(1)
                .max_subscribers(8)
                .open_or_create()
                .map_err(|e| anyhow!(concat!("cannot open the ", $what, " service: {:?}"), e))
        }
    };
}

opener!(state_service, Service::State, PlantState, "state");
opener!(command_service, Service::Command, JointCommand, "command");
opener!(telemetry_service, Service::Telemetry, Telemetry, "telemetry");
