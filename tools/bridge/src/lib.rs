//! `fnnpid bridge`: one run's `state`, `command` and `telemetry` on Zenoh,
//! and the far side's [`ZenohFeed`] of them.
//!
//! * [`session`]: the only Zenoh configuration of the project: the endpoints
//!   named and nothing else (no multicast scouting, no gossip, no listening on
//!   all interfaces);
//! * [`keys`]: the key expressions `fnnpid/<prefix>/{state,command,telemetry}`,
//!   the end-of-run liveliness token and what `--every N` forwards;
//! * [`republish`]: the bridge itself, an iceoryx2 observer
//!   ([`shared::feed::IpcFeed`]) that puts each message's exact bytes
//!   ([`shared::msg::Telemetry::as_bytes`]) on its key. Read-only: it has no
//!   iceoryx2 publisher, and subscribes to nothing on Zenoh;
//! * [`ros2`]: `--ros2`, the run as a ROS 2 node publishes it through
//!   rmw_zenoh (its key expressions, liveliness tokens and attachments);
//! * [`remote`]: [`ZenohFeed`], the [`shared::feed::Feed`] of a bridged run on
//!   the far side, which the monitor and the logger consume like the local one.
//!
//! Zenoh runs on the tokio runtime it brings; this crate uses only its
//! blocking API (`zenoh::Wait`), so no second runtime and no `async` here.
//! `docs/CONTRACT.md` ("The run on Zenoh") is the normative description.

pub mod keys;
pub mod remote;
pub mod republish;
pub mod ros2;
pub mod session;

pub use remote::ZenohFeed;
pub use republish::{run, BridgeArgs, Bridged, Serve};

/// Why the bridge or a Zenoh feed could not work.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// An endpoint that is not `tcp/<address>:<port>`.
    #[error(
        "endpoint `{endpoint}`: {why} (allowed: `tcp/<address>:<port>`, e.g. `tcp/127.0.0.1:7447`)"
    )]
    Endpoint {
        /// The endpoint as given.
        endpoint: String,
        /// What is wrong with it.
        why: String,
    },
    /// A bad run prefix or `--every`.
    #[error("{0}")]
    Input(String),
    /// Zenoh refused (session, publisher, subscriber, token).
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: String,
        /// Zenoh's error.
        detail: String,
    },
    /// The iceoryx2 side.
    #[error(transparent)]
    Feed(#[from] shared::feed::FeedError),
}

impl BridgeError {
    pub(crate) fn zenoh(what: impl Into<String>, e: impl std::fmt::Display) -> Self {
        Self::Zenoh {
            what: what.into(),
            detail: e.to_string(),
        }
    }
}
