//! Service names, the per-run prefix, and the settings of every service — in
//! one place, so that every process (plant, controller, logger, a hardware I/O
//! process) opens each service with the same quality of service.
//!
//! A run is identified by a *prefix* (for example `fnnpid-1234-a1b2`): every
//! service name is `<prefix>/<suffix>`, so two runs, or two tests, never meet.
//!
//! | service     | payload        | publishers | subscribers | history | safe overflow |
//! |-------------|----------------|-----------:|------------:|--------:|:-------------:|
//! | `state`     | `PlantState`   | 1          | 4           | 1       | yes           |
//! | `command`   | `JointCommand` | 1          | 4           | 0       | yes           |
//! | `telemetry` | `Telemetry`    | 1          | 4           | 0       | yes           |
//!
//! `subscriber_max_buffer_size` of every service is the scenario's
//! `runtime.logger_buffer` in lockstep, so the logger can hold a whole lockstep
//! run, and `runtime.realtime_logger_buffer` in realtime and triggered mode
//! ([`crate::scenario::RuntimeSpec::logger_buffer_for`]), small because a
//! subscriber leaving costs the publisher a walk over its data segment; the
//! loop's own subscribers use [`LOOP_BUFFER`]. With safe overflow a full buffer
//! drops its oldest sample: a publisher never blocks on a slow subscriber.
//!
//! At most one publisher per service: a second plant (state) or a second
//! controller (command, telemetry) under the same prefix is refused with
//! [`ServiceError::AlreadyRunning`].
//!
//! Every node is created with the user's iceoryx2 config ([`config`], from
//! [`crate::namespace`]): its own root directory and `/dev/shm` prefix.

use std::fmt::Debug;

use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use crate::msg::{JointCommand, PlantState, Telemetry, CONTRACT_VERSION};
pub use crate::namespace::config;

mod error;

use error::{describe_existing, existing_max_buffer};
pub use error::{version_fix, ServiceError};

/// The iceoryx2 service flavour every process uses (inter-process, one thread
/// per port).
pub type Ipc = ipc::Service;

/// A publish-subscribe service of this contract.
pub type Factory<T> = PubSubFactory<Ipc, T, ()>;

/// A payload of the contract, tied to the one service that carries it, so a
/// port can never be opened on one service with another's payload.
pub trait Payload: Debug + ZeroCopySend + 'static {
    /// The service whose payload this is.
    const SERVICE: Service;
}

impl Payload for PlantState {
    const SERVICE: Service = Service::State;
}

impl Payload for JointCommand {
    const SERVICE: Service = Service::Command;
}

impl Payload for Telemetry {
    const SERVICE: Service = Service::Telemetry;
}

/// Receive buffer of the loop's own subscriptions (the controller's `state`,
/// the plant's `command`): the loop reads the newest sample and drops older ones.
pub const LOOP_BUFFER: usize = 2;

/// Attribute key carrying the contract version on every service.
pub const VERSION_ATTRIBUTE: &str = "fnnpid.contract_version";

/// The services of one run, by role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    /// `PlantState`, published by the plant (or a hardware I/O process).
    State,
    /// `JointCommand`, published by the controller.
    Command,
    /// `Telemetry`, published by the controller.
    Telemetry,
}

/// Quality-of-service settings of one service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Maximum number of publishers (1: one producer per run).
    pub max_publishers: usize,
    /// Maximum number of subscribers.
    pub max_subscribers: usize,
    /// Maximum number of nodes that open the service.
    pub max_nodes: usize,
    /// Samples kept for late subscribers.
    pub history: usize,
    /// Largest receive buffer a subscriber may ask for.
    pub subscriber_max_buffer: usize,
    /// A full receive buffer drops its oldest sample (the publisher never blocks).
    pub safe_overflow: bool,
}

impl Service {
    /// Every service, in a fixed order.
    pub const ALL: [Service; 3] = [Service::State, Service::Command, Service::Telemetry];

    /// The last part of the service name.
    pub fn suffix(self) -> &'static str {
        match self {
            Service::State => "state",
            Service::Command => "command",
            Service::Telemetry => "telemetry",
        }
    }

    /// The full service name under `prefix`: `<prefix>/<suffix>`.
    pub fn name(self, prefix: &str) -> String {
        format!("{prefix}/{}", self.suffix())
    }

    /// Who publishes it, for messages.
    pub fn publisher_role(self) -> &'static str {
        match self {
            Service::State => "plant",
            Service::Command | Service::Telemetry => "controller",
        }
    }

    /// Its settings; `logger_buffer` is the scenario's `runtime.logger_buffer`.
    pub fn qos(self, logger_buffer: usize) -> Qos {
        Qos {
            max_publishers: 1,
            max_subscribers: 4,
            max_nodes: 8,
            history: match self {
                Service::State => 1,
                Service::Command | Service::Telemetry => 0,
            },
            subscriber_max_buffer: logger_buffer.max(LOOP_BUFFER),
            safe_overflow: true,
        }
    }
}

/// Rules for a prefix: 1 to 64 characters of `[A-Za-z0-9_-]`.
pub fn validate_prefix(prefix: &str) -> Result<(), String> {
    let ok_len = (1..=64).contains(&prefix.len());
    let ok_chars = prefix
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok_len && ok_chars {
        Ok(())
    } else {
        Err(format!(
            "invalid prefix `{prefix}`: must be 1 to 64 characters of A-Z, a-z, 0-9, `_` or `-`"
        ))
    }
}

/// Creates the node of one process (`name`, e.g. `controller`) with the
/// user's iceoryx2 config ([`config`]). Signal handling is left to the process
/// (iceoryx2's own handler is disabled).
pub fn node(name: &str) -> Result<Node<Ipc>, ServiceError> {
    let err = |detail: String| ServiceError::Node {
        name: name.to_string(),
        detail,
    };
    let ns = crate::namespace::namespace()?;
    let node_name = NodeName::new(name).map_err(|e| err(format!("{e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&ns.config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| err(format!("{e:?} ({})", ns.describe())))
}

/// Opens (or creates) the service of `T` of the run `prefix` with its [`Qos`].
pub fn open<T: Payload>(
    node: &Node<Ipc>,
    prefix: &str,
    logger_buffer: usize,
) -> Result<Factory<T>, ServiceError> {
    build::<T>(node, prefix, Some(logger_buffer))
}

/// Opens the service of `T` for a process that only listens (a logger without a mode, a
/// monitor, a test's spy): an existing service is taken as it is, whatever its
/// largest receive buffer; a missing one is created with `buffer`. Subscribe
/// with [`max_buffer`] to get the largest buffer the service allows.
pub fn open_observer<T: Payload>(
    node: &Node<Ipc>,
    prefix: &str,
    buffer: usize,
) -> Result<Factory<T>, ServiceError> {
    open_existing::<T>(node, prefix).or_else(|_| match open::<T>(node, prefix, buffer) {
        // Created by a peer with a smaller buffer between the two calls:
        // take it as it is.
        Err(ServiceError::BufferMismatch { .. }) => open_existing::<T>(node, prefix),
        r => r,
    })
}

/// Opens the existing service of `T` as it is (any largest receive buffer) and never
/// creates it: for an observer that must leave nothing behind when the run is
/// not there (the monitor, [`crate::feed::IpcFeed`]).
pub fn open_existing<T: Payload>(
    node: &Node<Ipc>,
    prefix: &str,
) -> Result<Factory<T>, ServiceError> {
    build::<T>(node, prefix, None)
}

/// Opens the service of `T`; with `create_buffer` creates it when missing (with that
/// largest receive buffer, which an existing service must then reach), without
/// it only opens an existing one, of any buffer size.
fn build<T: Payload>(
    node: &Node<Ipc>,
    prefix: &str,
    create_buffer: Option<usize>,
) -> Result<Factory<T>, ServiceError> {
    validate_prefix(prefix).map_err(ServiceError::Prefix)?;
    let service = T::SERVICE;
    let full = service.name(prefix);
    let open_err = |detail: String| ServiceError::Open {
        service: full.clone(),
        detail,
    };
    let name = ServiceName::new(&full).map_err(|e| open_err(format!("{e:?}")))?;
    let qos = service.qos(create_buffer.unwrap_or(LOOP_BUFFER));
    let version = CONTRACT_VERSION.to_string();
    let verifier = AttributeKey::new(VERSION_ATTRIBUTE.as_bytes())
        .and_then(|k| AttributeValue::new(version.as_bytes()).map(|v| (k, v)))
        .map_err(|e| open_err(format!("{e:?}")))
        .and_then(|(k, v)| {
            AttributeVerifier::new()
                .require(&k, &v)
                .map_err(|e| open_err(format!("{e:?}")))
        })?;
    let builder = configured::<T>(node, &name, &qos);
    let open_error = |e: PublishSubscribeOpenError| match e {
        PublishSubscribeOpenError::IncompatibleTypes
        | PublishSubscribeOpenError::IncompatibleAttributes => {
            let (theirs, version) = describe_existing(node, &name);
            ServiceError::Incompatible {
                service: full.clone(),
                // SAFETY: `type_name` is an `unsafe fn` only because an
                // implementation could lie about the layout; ours is derived.
                ours: unsafe { <T as ZeroCopySend>::type_name() },
                theirs,
                fix: version_fix(version),
            }
        }
        PublishSubscribeOpenError::DoesNotSupportRequestedMinBufferSize => {
            ServiceError::BufferMismatch {
                service: full.clone(),
                ours: qos.subscriber_max_buffer,
                theirs: existing_max_buffer(node, &name),
            }
        }
        other => open_err(format!("{other:?}")),
    };
    match create_buffer {
        None => builder.open_with_attributes(&verifier).map_err(open_error),
        Some(_) => builder
            .subscriber_max_buffer_size(qos.subscriber_max_buffer)
            .open_or_create_with_attributes(&verifier)
            .map_err(|e| match e {
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(o) => open_error(o),
                other => open_err(format!("{other:?}")),
            }),
    }
}

/// A builder of service `name` for payload `T` with the limits of `qos`
/// (publishers, subscribers, nodes, history, safe overflow): the one place a
/// service's quality of service is applied. The subscribers' buffer (set
/// when creating) and the version attribute are the caller's; [`build`]
/// adds both.
pub fn configured<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
    qos: &Qos,
) -> iceoryx2::service::builder::publish_subscribe::Builder<T, (), Ipc> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .history_size(qos.history)
        .enable_safe_overflow(qos.safe_overflow)
}

/// The largest receive buffer a subscriber of this service may ask for.
pub fn max_buffer<T: Debug + ZeroCopySend + 'static>(factory: &Factory<T>) -> usize {
    factory.static_config().subscriber_max_buffer_size()
}

/// Creates the one publisher of the service of `T`; a second one is refused
/// with [`ServiceError::AlreadyRunning`].
pub fn publisher<T: Payload>(
    factory: &Factory<T>,
    prefix: &str,
) -> Result<Publisher<Ipc, T, ()>, ServiceError> {
    let service = T::SERVICE;
    factory.publisher_builder().create().map_err(|e| match e {
        PublisherCreateError::ExceedsMaxSupportedPublishers => ServiceError::AlreadyRunning {
            role: service.publisher_role(),
            prefix: prefix.to_string(),
            service: service.name(prefix),
        },
        other => ServiceError::Port {
            kind: "publisher",
            service: service.name(prefix),
            detail: format!("{other:?}"),
        },
    })
}

/// Creates a subscriber of the service of `T` with a receive buffer of
/// `buffer` samples.
pub fn subscriber<T: Payload>(
    factory: &Factory<T>,
    prefix: &str,
    buffer: usize,
) -> Result<Subscriber<Ipc, T, ()>, ServiceError> {
    let service = T::SERVICE;
    factory
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(|e| ServiceError::Port {
            kind: "subscriber",
            service: service.name(prefix),
            detail: format!("{e:?}"),
        })
}

/// Number of publishers and subscribers now connected to a service.
pub fn peers<T: Debug + ZeroCopySend + 'static>(factory: &Factory<T>) -> (usize, usize) {
    let d = factory.dynamic_config();
    (d.number_of_publishers(), d.number_of_subscribers())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_under_the_prefix() {
        assert_eq!(Service::State.name("run-1"), "run-1/state");
        assert_eq!(Service::Command.name("run-1"), "run-1/command");
        assert_eq!(Service::Telemetry.name("run-1"), "run-1/telemetry");
    }

    #[test]
    fn an_older_peer_is_told_to_update_and_what_changed() {
        let v1 = version_fix(Some(1));
        assert!(
            v1.contains("update the contract-v1 peer to contract v2")
                && v1.contains(crate::msg::CHANGES_SINCE_V1),
            "{v1}"
        );
        assert!(
            v1.contains("APPLIED_REPORTED") && v1.contains("200 bytes"),
            "{v1}"
        );
        let v3 = version_fix(Some(CONTRACT_VERSION + 1));
        assert!(v3.contains("this build is older (v2)"), "{v3}");
        assert!(version_fix(None).contains("same sources"));
    }

    #[test]
    fn prefix_rules() {
        assert!(validate_prefix("fnnpid-12_ab").is_ok());
        assert!(validate_prefix("").is_err());
        assert!(validate_prefix("a/b").is_err());
        assert!(validate_prefix(&"x".repeat(65)).is_err());
    }

    #[test]
    fn one_publisher_per_service_and_state_keeps_history() {
        for s in Service::ALL {
            let q = s.qos(16_384);
            assert_eq!(q.max_publishers, 1);
            assert!(q.safe_overflow);
            assert_eq!(q.subscriber_max_buffer, 16_384);
        }
        assert_eq!(Service::State.qos(2).history, 1);
    }
}
