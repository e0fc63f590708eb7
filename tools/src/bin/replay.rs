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

/// Replay a recorded run folder into the controller and compare its commands
#[derive(Debug, Parser)]
#[command(name = "replay", version)]
struct Cli {
    #[command(flatten)]
    args: ReplayArgs,
}

fn main() -> ExitCode {
    // `replay::run` installs the stop handler itself.
    shared::process::main::<Cli>("replay", &[], |c| replay::run(&c.args))
}
