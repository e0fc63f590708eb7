//! The runs an observer can find: every run prefix with a `telemetry`
//! service of this contract ([`run_prefixes`]), and those whose controller is
//! there now ([`live_run_prefixes`]).

use iceoryx2::prelude::*;

use super::FeedError;
use crate::msg::{JointCommand, Telemetry};
use crate::services::{self, Ipc, Service};

/// Does the service `name` exist (under `node`'s configuration)?
pub(super) fn exists(node: &Node<Ipc>, name: &str) -> bool {
    let Ok(name) = ServiceName::new(name) else {
        return false;
    };
    <Ipc as iceoryx2::service::Service>::does_exist(
        &name,
        node.config(),
        MessagingPattern::PublishSubscribe,
    )
    .unwrap_or(false)
}

/// The prefixes of every run whose `telemetry` service of this contract exists
/// under `node`'s iceoryx2 configuration (live or not: open it to know), sorted.
pub fn run_prefixes(node: &Node<Ipc>) -> Result<Vec<String>, FeedError> {
    let suffix = format!("/{}", Service::Telemetry.suffix());
    // SAFETY: `type_name` is an `unsafe fn` only because an implementation
    // could lie about the layout; ours is derived.
    let ours = unsafe { <Telemetry as ZeroCopySend>::type_name() };
    let mut found = Vec::new();
    <Ipc as iceoryx2::service::Service>::list(node.config(), |d| {
        let cfg = &d.static_details;
        let name = cfg.name().as_str();
        let is_ours = matches!(
            cfg.messaging_pattern(),
            iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(p)
                if *p.message_type_details().payload.type_name() == ours
        );
        if let (true, Some(prefix)) = (is_ours, name.strip_suffix(suffix.as_str())) {
            if services::validate_prefix(prefix).is_ok() {
                found.push(prefix.to_string());
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| FeedError::Transport(format!("cannot list the iceoryx2 services: {e:?}")))?;
    found.sort();
    found.dedup();
    Ok(found)
}

/// The prefixes of [`run_prefixes`] whose controller is there now (a
/// `command` publisher). Opens each run's `command` service for a moment,
/// without a port: the run does not notice.
///
/// Not the launcher's check of a `--prefix` (`tools::launch::cleanup::prefix_in_use`)
/// run over every prefix: this answers "which runs can an observer watch
/// now", so a run counts from its controller on, and a plant still waiting
/// for one does not. That check answers "would a new run on this prefix
/// meet another run's process": a publisher of `state`, `command` or
/// `telemetry` counts, a waiting plant's too, on a prefix it is given.
pub fn live_run_prefixes(node: &Node<Ipc>) -> Result<Vec<String>, FeedError> {
    let mut live = run_prefixes(node)?;
    live.retain(|p| {
        exists(node, &Service::Command.name(p))
            && services::open_existing::<JointCommand>(node, p)
                .is_ok_and(|f| services::peers(&f).0 > 0)
    });
    Ok(live)
}
