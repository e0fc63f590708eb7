//! `fnnpid run`: start plant, controller and logger as children, watch, stop, reap.

pub mod child;
pub mod cleanup;
pub mod stop;

/// Arguments of `fnnpid run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: std::path::PathBuf,
}

/// Runs the three processes; returns the process exit code.
pub fn run(_args: &RunArgs) -> anyhow::Result<std::process::ExitCode> {
    anyhow::bail!("`fnnpid run` is not built yet")
}
