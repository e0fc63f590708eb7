//! The errors of the loop and of a whole session.

use shared::ports::PortError;
use shared::services::ServiceError;

/// A device's own error ([`crate::Device`]'s methods): anything `?` turns
/// into one (`std::io::Error`, `anyhow::Error`, a driver's error type).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Why a device loop ended without completing.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    /// Publishing the state or taking a command failed.
    #[error(transparent)]
    Port(#[from] PortError),
    /// [`crate::Device::read`] failed.
    #[error("read failed: {0}")]
    Read(#[source] BoxError),
    /// [`crate::Device::write`] failed.
    #[error("write failed: {0}")]
    Write(#[source] BoxError),
    /// [`crate::Device::deactivate`] failed.
    #[error("deactivate failed: {0}")]
    Deactivate(#[source] BoxError),
    /// Lockstep: no valid command answered the tick in time.
    #[error(
        "lockstep: no command for tick {tick} within {timeout_ms} ms: the controller stopped or is stuck"
    )]
    NoCommand {
        /// The tick waiting for its command.
        tick: u64,
        /// `runtime.lockstep_timeout_ms`.
        timeout_ms: u64,
    },
    /// Lockstep: the controller's command was flagged `SAFE_STOP`.
    #[error("the controller commanded a safe stop at tick {tick}")]
    SafeStop {
        /// The tick the command answered.
        tick: u64,
    },
    /// The lockstep doorbell failed ([`crate::wait`]).
    #[error(transparent)]
    Wait(#[from] crate::wait::WaitError),
    /// The turnaround's histogram could not be created.
    #[error("cannot create the turnaround histogram: {0}")]
    Histogram(#[from] hdrhistogram::CreationError),
}

/// Why a session ([`crate::serve`]) could not run its loop.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Opening the services or creating the ports failed.
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// The start-up handshake failed (no controller in time).
    #[error(transparent)]
    Handshake(#[from] PortError),
    /// A lifecycle hook failed.
    #[error("{hook} failed: {source}")]
    Hook {
        /// `configure` or `activate`.
        hook: &'static str,
        /// The device's error.
        #[source]
        source: BoxError,
    },
    /// The loop's record could not be created.
    #[error(transparent)]
    Loop(#[from] LoopError),
}
