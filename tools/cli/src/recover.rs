//! `fnnpid recover RUN_DIR`: the salvage `fnnpid run` does after a logger
//! that died (docs/RECORDINGS.md, "A logger that died"), for a run started
//! by hand. Exit 0 when recovered or nothing to do, 2 when the recording
//! cannot be read, 1 when it cannot be written.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use shared::{errln, outln};
use tools::launch::{recovered_line, salvage, Salvaged};

#[derive(Debug, Args)]
#[command(after_help = "Example:\n  fnnpid recover runs/by-hand\n\n\
A run.mcap without its summary and footer (its logger killed) is rewritten with every\n\
complete chunk (a prefix of the messages) and an `fnnpid.recovered` metadata record;\n\
metadata.yaml is written beside it. A complete run.mcap is left untouched.")]
pub struct RecoverArgs {
    /// Run folder holding run.mcap.
    #[arg(value_name = "RUN_DIR")]
    dir: PathBuf,
}

/// Runs `fnnpid recover`.
pub fn run(a: &RecoverArgs) -> Result<ExitCode> {
    let mcap = runfolder::MCAP_FILE;
    match salvage(&a.dir) {
        Ok(Salvaged::Recovered(s)) => {
            outln!("{}: {}", a.dir.join(mcap).display(), recovered_line(&s));
        }
        Ok(Salvaged::Complete(wrote)) => {
            outln!(
                "{}: complete, nothing to recover",
                a.dir.join(mcap).display()
            );
            if wrote {
                outln!(
                    "wrote {}",
                    a.dir.join(runfolder::ROSBAG_METADATA_FILE).display()
                );
            }
        }
        Ok(Salvaged::NoRecording) => {
            errln!("fnnpid recover: error: `{}` has no {mcap}", a.dir.display());
            return Ok(ExitCode::from(2));
        }
        Err(e) => {
            errln!("fnnpid recover: error: {e}");
            return Ok(ExitCode::from(if e.is_input() { 2 } else { 1 }));
        }
    }
    Ok(ExitCode::SUCCESS)
}
