//! The soak's arguments checked and its folder and scenario made, before
//! anything starts.

use std::path::PathBuf;
use std::time::Duration;

use shared::Scenario;

use super::SoakArgs;
use crate::procs::bin_dir;

/// The scenario the soak runs: `scenarios/paper.toml` at 1 kHz.
const BASE_SCENARIO: &str = include_str!("../../../../scenarios/paper.toml");

/// Bad arguments: exit code 2, nothing started ([`crate::exit_on_usage`]).
use shared::process::Usage as BadInput;

/// Checks the arguments, builds the soak's scenario and makes its folder
/// (emptied of an earlier soak's files, with `soak.toml` written): the
/// scenario, its file and the folder of the binaries.
pub(super) fn prepare(args: &SoakArgs) -> Result<(Scenario, PathBuf, PathBuf), BadInput> {
    if args.duration < Duration::from_secs(5) {
        return Err(BadInput(format!(
            "--duration {:?} is too short: at least 5 s (resources are sampled at 2 s and 1 s before the end)",
            args.duration
        )));
    }
    if !args.logger_restart_every.is_zero() && args.logger_restart_every < Duration::from_secs(1) {
        return Err(BadInput(
            "--logger-restart-every must be 0 (never) or at least 1 s".into(),
        ));
    }
    let bins = bin_dir(&["logger", "plant_sim", "controller"]).map_err(BadInput)?;
    let mut spec: shared::scenario::ScenarioSpec =
        toml::from_str(BASE_SCENARIO).map_err(|e| BadInput(format!("built-in scenario: {e}")))?;
    spec.name = "soak".into();
    spec.timing.period_s = 1e-3;
    spec.timing.duration_s = args.duration.as_secs_f64().round();
    // A soak measures; a transient overload must not end it.
    spec.runtime.max_consecutive_misses = Some(0);
    let scenario =
        Scenario::from_spec(spec, "soak").map_err(|e| BadInput(format!("soak scenario: {e}")))?;
    let out = &args.out;
    if out.exists() && !out.is_dir() {
        return Err(BadInput(format!(
            "`{}` exists and is not a directory",
            out.display()
        )));
    }
    std::fs::create_dir_all(out)
        .map_err(|e| BadInput(format!("cannot create `{}`: {e}", out.display())))?;
    let entries: Vec<String> = std::fs::read_dir(out)
        .map_err(|e| BadInput(format!("cannot read `{}`: {e}", out.display())))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if !entries.is_empty() && !entries.iter().any(|e| e == "soak.toml") {
        return Err(BadInput(format!(
            "`{}` is not empty and not a soak folder",
            out.display()
        )));
    }
    for e in &entries {
        let p = out.join(e);
        let _ = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
    }
    let file = out.join("soak.toml");
    std::fs::write(&file, scenario.to_toml())
        .map_err(|e| BadInput(format!("cannot write `{}`: {e}", file.display())))?;
    Ok((scenario, file, bins))
}
