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
