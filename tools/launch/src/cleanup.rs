//! Removing what dead runs left behind: iceoryx2 nodes whose process is gone
//! (killed launcher, crashed child) keep their shared memory and service
//! entries until someone removes them. The launcher does it before every run,
//! in the user's iceoryx2 namespace (`shared::namespace`), so no run needs
//! manual clean-up of `/dev/shm` or of the iceoryx2 root directory.

use iceoryx2::prelude::*;

/// What [`remove_dead_nodes`] did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Dead nodes that could not be removed (permissions, or being removed by
    /// another process).
    pub failed: usize,
    /// Nodes still alive (other runs).
    pub alive: usize,
}

/// Lists the nodes of the user's namespace (`shared::services::config`) and
/// removes the stale resources of the dead ones.
pub fn remove_dead_nodes() -> Result<Cleanup, String> {
    let config = shared::services::config().map_err(|e| e.to_string())?;
    let mut c = Cleanup::default();
    Node::<ipc::Service>::list(config, |state| {
        match state {
            NodeState::Dead(view) => match view.try_remove_stale_resources() {
                Ok(()) => c.removed += 1,
                Err(_) => c.failed += 1,
            },
            NodeState::Alive(_) => c.alive += 1,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(c)
}

/// Who publishes on the services of run `prefix` (the state, command and
/// telemetry services), as `"state: 1 publisher(s); …"`, or `None` when no
/// live process does. Only publishers count: a bridge or a monitor started
/// before the run subscribes and waits for it (`--wait-observers`). Called
/// after [`remove_dead_nodes`], so what a dead run left does not count.
///
/// Not [`shared::feed::live_run_prefixes`] asked of one prefix: that one
/// answers "which runs can an observer watch now" (runs found by their
/// `telemetry` service, live once their controller publishes `command`), so
/// a plant still waiting for its controller is not live there. This answers
/// "would a new run on `prefix` meet another run's process": any publisher
/// of the three services counts, a waiting plant's too, and the answer
/// names them for the refusal.
pub fn prefix_in_use(prefix: &str) -> Result<Option<String>, String> {
    use shared::msg::{JointCommand, PlantState, Telemetry};
    use shared::services::{self, open_existing, peers};
    let node = services::node("fnnpid-run-check").map_err(|e| e.to_string())?;
    let mut held = Vec::new();
    let mut note = |name: &str, publishers: Option<usize>| {
        if let Some(n) = publishers.filter(|&n| n > 0) {
            held.push(format!("{name}: {n} publisher(s)"));
        }
    };
    note(
        "state",
        open_existing::<PlantState>(&node, prefix)
            .ok()
            .map(|f| peers(&f).0),
    );
    note(
        "command",
        open_existing::<JointCommand>(&node, prefix)
            .ok()
            .map(|f| peers(&f).0),
    );
    note(
        "telemetry",
        open_existing::<Telemetry>(&node, prefix)
            .ok()
            .map(|f| peers(&f).0),
    );
    Ok((!held.is_empty()).then(|| held.join("; ")))
}

#[cfg(test)]
mod tests {
    use super::prefix_in_use;
    use shared::msg::{JointCommand, PlantState, Telemetry};
    use shared::services;

    /// A plant waiting for its controller holds its prefix for a new run,
    /// but is no live run for an observer yet; once a controller publishes,
    /// both rules see the run.
    #[test]
    fn a_waiting_plant_holds_its_prefix_but_is_not_yet_a_live_run() {
        let prefix = format!("inuse-{}", std::process::id());
        let node = services::node("inuse-test").expect("node");
        assert_eq!(prefix_in_use(&prefix), Ok(None), "nobody there");
        let state = services::open::<PlantState>(&node, &prefix, 16).expect("state");
        let command = services::open::<JointCommand>(&node, &prefix, 16).expect("command");
        let _telemetry = services::open::<Telemetry>(&node, &prefix, 16).expect("telemetry");
        let _plant = services::publisher(&state, &prefix).expect("plant");
        let live = || shared::feed::live_run_prefixes(&node).expect("list");
        assert_eq!(
            prefix_in_use(&prefix),
            Ok(Some("state: 1 publisher(s)".to_string()))
        );
        assert!(!live().contains(&prefix), "no controller: not live");
        let _controller = services::publisher(&command, &prefix).expect("controller");
        assert_eq!(
            prefix_in_use(&prefix),
            Ok(Some(
                "state: 1 publisher(s); command: 1 publisher(s)".to_string()
            ))
        );
        assert!(live().contains(&prefix), "its controller is there");
    }
}
