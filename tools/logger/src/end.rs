//! When and why the logger's run ends (see the crate module's "Ending").

pub use runfolder::EndReason;

/// How long the logger waits for more telemetry, once some arrived, before it
/// ends with [`EndReason::ControllerGone`]: the scenario's
/// `runtime.lockstep_timeout_ms` (after which a live controller would have
/// ended by itself) plus one second.
pub fn controller_silence_limit(lockstep_timeout_ms: u64) -> std::time::Duration {
    std::time::Duration::from_millis(lockstep_timeout_ms.saturating_add(1_000))
}

/// How the logger's run ends now, if it does: `last_tick` (the last tick's
/// telemetry was seen), `signal` (a stop was requested), `safe_stop_for` (how
/// long ago the controller's safe stop was seen), `controller_silent` (no
/// telemetry for [`controller_silence_limit`] after some arrived). `None`: go on.
pub fn end_reason(
    last_tick: bool,
    signal: bool,
    safe_stop_for: Option<std::time::Duration>,
    controller_silent: bool,
) -> Option<EndReason> {
    let grace = std::time::Duration::from_millis(shared::process::SAFE_STOP_GRACE_MS);
    if last_tick {
        Some(EndReason::LastTick)
    } else if signal {
        Some(EndReason::Signal)
    } else if safe_stop_for.is_some_and(|d| d >= grace) {
        Some(EndReason::SafeStop)
    } else if controller_silent {
        Some(EndReason::ControllerGone)
    } else {
        None
    }
}
