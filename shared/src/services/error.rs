//! Why a node, a service or a port could not be set up ([`ServiceError`]),
//! and, for a service that refuses this process, what it was created with
//! and what its peers must change to meet ([`version_fix`]).

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::AttributeKey;

use super::{Ipc, VERSION_ATTRIBUTE};
use crate::msg::CONTRACT_VERSION;
use crate::namespace::NamespaceError;

/// Why a node, a service or a port could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The prefix breaks [`validate_prefix`].
    #[error("{0}")]
    Prefix(String),
    /// The user's iceoryx2 root or config is refused.
    #[error(transparent)]
    Namespace(#[from] NamespaceError),
    /// The iceoryx2 node could not be created.
    #[error("cannot create the iceoryx2 node `{name}`: {detail}")]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The service exists with another payload type or layout.
    #[error(
        "service `{service}` exists with another payload type: a peer of another contract \
         version or layout (this build: `{ours}`, contract v{CONTRACT_VERSION}; the service has: {theirs}); {fix}"
    )]
    Incompatible {
        /// Service name.
        service: String,
        /// Our type name.
        ours: &'static str,
        /// What the service was created with, as far as it can be read.
        theirs: String,
        /// What the peers must change to meet ([`version_fix`]).
        fix: String,
    },
    /// The service exists with a smaller largest receive buffer than this
    /// process needs: its peers were started for another mode or scenario.
    #[error(
        "service `{service}` exists with a largest subscriber buffer of {theirs} samples, this \
         process needs {ours} (`runtime.logger_buffer` in lockstep, \
         `runtime.realtime_logger_buffer` in realtime and triggered mode): start every process \
         of a run with the same scenario and `--mode`"
    )]
    BufferMismatch {
        /// Service name.
        service: String,
        /// What this process asked for.
        ours: usize,
        /// What the service has (0 when it cannot be read).
        theirs: usize,
    },
    /// The service could not be opened or created.
    #[error("cannot open service `{service}`: {detail}")]
    Open {
        /// Service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The single publisher of the service already exists.
    #[error("a {role} is already running under prefix `{prefix}` (service `{service}` has its one publisher)")]
    AlreadyRunning {
        /// `plant` or `controller`.
        role: &'static str,
        /// The run prefix.
        prefix: String,
        /// Service name.
        service: String,
    },
    /// A port could not be created.
    #[error("cannot create a {kind} on `{service}`: {detail}")]
    Port {
        /// `publisher` or `subscriber`.
        kind: &'static str,
        /// Service name.
        service: String,
        /// iceoryx2's error.
        detail: String,
    },
}

/// The largest subscriber buffer of an existing service (0 if unreadable).
pub(super) fn existing_max_buffer(node: &Node<Ipc>, name: &ServiceName) -> usize {
    match <Ipc as iceoryx2::service::Service>::details(
        name,
        node.config(),
        MessagingPattern::PublishSubscribe,
    ) {
        Ok(Some(details)) => details
            .static_details
            .publish_subscribe()
            .subscriber_max_buffer_size(),
        _ => 0,
    }
}

/// What an existing service was created with (payload type name, size,
/// contract version attribute), for the error message, and the contract
/// version its attribute names (when it names a number).
pub(super) fn describe_existing(node: &Node<Ipc>, name: &ServiceName) -> (String, Option<u32>) {
    match <Ipc as iceoryx2::service::Service>::details(
        name,
        node.config(),
        MessagingPattern::PublishSubscribe,
    ) {
        Ok(Some(details)) => {
            let cfg = &details.static_details;
            let payload = cfg.publish_subscribe().message_type_details().payload;
            let attribute = AttributeKey::new(VERSION_ATTRIBUTE.as_bytes())
                .ok()
                .and_then(|k| cfg.attributes().key_value(&k, 0).map(|v| v.to_string()));
            let version = attribute.as_deref().and_then(|v| v.parse().ok());
            let text = format!(
                "`{}` ({} bytes, alignment {}), contract version attribute {}",
                payload.type_name(),
                payload.size(),
                payload.alignment(),
                attribute.as_deref().unwrap_or("none")
            );
            (text, version)
        }
        Ok(None) => ("(it has gone)".to_string(), None),
        Err(e) => (format!("(cannot read: {e:?})"), None),
    }
}

/// What two peers of contract versions `CONTRACT_VERSION` (this build) and
/// `theirs` (the service's attribute, when it has one) must do to meet: the
/// older one is updated, and an update from v1 is told what v2 changed
/// ([`crate::msg::CHANGES_SINCE_V1`]).
pub fn version_fix(theirs: Option<u32>) -> String {
    match theirs {
        Some(v) if v < CONTRACT_VERSION => {
            let changes = if v == 1 {
                format!(" (v2: {})", crate::msg::CHANGES_SINCE_V1)
            } else {
                String::new()
            };
            format!(
                "every process of a run must speak one contract version: update the contract-v{v} \
                 peer to contract v{CONTRACT_VERSION}{changes}, docs/CONTRACT.md"
            )
        }
        Some(v) if v > CONTRACT_VERSION => format!(
            "every process of a run must speak one contract version: this build is older \
             (v{CONTRACT_VERSION}); rebuild it from the sources of the contract-v{v} peer"
        ),
        _ => "every process of a run must speak one contract version and layout: build \
              every peer from the same sources (docs/CONTRACT.md)"
            .to_string(),
    }
}
