//! What every process of the bench does the same way, by name: the contract's
//! clock ([`crate::clock`]), the stop request ([`crate::signal`]), the run's
//! inputs checked first ([`RunArgs`]), the plant's real-time settings
//! ([`realtime_settings`], [`lock_memory`]), how a plant's loop ended
//! ([`Outcome`]) and, with the `cli` feature, the `main` of every process
//! binary ([`main`]): exit code 0 done, 1 a run-time failure, 2 bad arguments
//! or input ([`Usage`]), 128 + N stopped by signal N.

pub use crate::clock::now_ns;
pub use crate::signal::{install_stop_signals, stop_signal};
pub use os::rt::{cpu_latency_request, lock_memory, sched_fifo};

/// How long a recorder of the run (the logger) keeps draining after it saw
/// a command flagged `SAFE_STOP` before it writes its files and exits (ms):
/// the controller publishes nothing after it. The launcher waits this long
/// plus its own margin for the logger.
pub const SAFE_STOP_GRACE_MS: u64 = 500;

/// Bad arguments or input (exit code 2), as opposed to a run-time failure (1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Usage(pub String);

/// The two arguments every process of a run takes: `--scenario FILE` and
/// `--prefix PREFIX` (each binary flattens them into its command line).
#[cfg(feature = "cli")]
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML); every process of a run reads the same one.
    #[arg(long)]
    pub scenario: std::path::PathBuf,
    /// Run prefix: every service name starts with it (1-64 of A-Z a-z 0-9 _ -).
    #[arg(long)]
    pub prefix: String,
}

#[cfg(feature = "cli")]
impl RunArgs {
    /// The inputs every process of a run checks before it opens anything: the
    /// run prefix (its rules: [`crate::services::validate_prefix`]) and the
    /// scenario file ([`crate::Scenario::load`]). Either wrong is a [`Usage`]
    /// error.
    pub fn load(&self) -> Result<crate::Scenario, Usage> {
        crate::services::validate_prefix(&self.prefix).map_err(Usage)?;
        crate::Scenario::load(&self.scenario).map_err(|e| Usage(e.to_string()))
    }
}

/// How the loop of a plant's side (`plant_sim`, a hardware I/O process) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// All ticks done (or the controller sent its final command).
    Completed,
    /// Stopped by this signal (SIGINT/SIGTERM).
    Interrupted(i32),
}

impl Outcome {
    /// The process's exit code: 0 completed, 128 + N stopped by signal N.
    pub fn exit_code(self) -> std::process::ExitCode {
        match self {
            Outcome::Completed => std::process::ExitCode::SUCCESS,
            Outcome::Interrupted(sig) => {
                std::process::ExitCode::from(crate::signal::exit_code(sig))
            }
        }
    }
}

/// The `main` of a process binary: parses `A` (after `--help` exit 0, on bad
/// arguments clap's message and exit 2), installs the stop handler for
/// `signals`, keeps iceoryx2's notices to errors (unless `IOX2_LOG_LEVEL`
/// says otherwise) and runs `run`. An error is printed as `<name>: error: …`
/// and exits 2 for a [`Usage`] error, else 1.
#[cfg(feature = "cli")]
pub fn main<A: clap::Parser>(
    name: &str,
    signals: &[libc::c_int],
    run: impl FnOnce(&A) -> anyhow::Result<std::process::ExitCode>,
) -> std::process::ExitCode {
    use std::process::ExitCode;
    let args = match A::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    crate::signal::install(signals);
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            crate::errln!("{name}: error: {e:#}");
            if e.downcast_ref::<Usage>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// What a plant or device loop was granted by [`realtime_settings`].
#[derive(Debug, Default)]
pub struct RealtimeGrant {
    /// What was refused, each with how to grant it (`degraded: …` lines).
    pub degraded: Vec<String>,
    /// The CPU-latency request, held until this is dropped (`None` when off
    /// or refused).
    pub cpu_latency: Option<crate::pm_qos::CpuLatencyRequest>,
}

/// SCHED_FIFO at `runtime.priority`, `mlockall` (when `runtime.lock_memory`)
/// and the CPU-latency request (`runtime.cpu_latency_us`) for the calling
/// thread of a plant or device loop on a clock. What was refused is listed,
/// each with how to grant it; the loop runs on without it ("degraded"). Keep
/// the returned grant alive for as long as the loop runs: dropping it ends
/// the CPU-latency request.
pub fn realtime_settings(rt: &crate::scenario::RuntimeSpec) -> RealtimeGrant {
    let mut degraded = Vec::new();
    sched_fifo(rt.priority, &mut degraded);
    if rt.lock_memory {
        lock_memory(false, &mut degraded);
    }
    let cpu_latency = cpu_latency_request(rt.cpu_latency_for(false), &mut degraded);
    RealtimeGrant {
        degraded,
        cpu_latency,
    }
}
