//! The `replay` binary: `tools::replay` on its own command line (the same as
//! `fnnpid replay`). Plays a recorded run folder's states into the real
//! `controller` in lockstep and reports where its commands differ.
//!
//! ```text
//! replay --run runs/lockstep --out runs/replay [--scenario edited.toml] [--controller pid]
//! ```
//!
//! Exit codes: 0 no difference, 1 differences found or the replay failed, 2 bad input.

use std::process::ExitCode;

use clap::Parser;
use tools::replay::{self, ReplayArgs};

/// Command line of `replay`.
#[derive(Debug, Parser)]
#[command(
    name = "replay",
    version,
    about = "Replay a recorded run folder into the controller and compare its commands"
)]
struct Cli {
    #[command(flatten)]
    args: ReplayArgs,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match replay::run(&cli.args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("replay: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
