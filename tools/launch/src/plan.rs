//! `fnnpid run`, step 1: check the input (scenario, prefix, `--plant`
//! program, binaries, run folder) before anything starts.

use std::path::{Path, PathBuf};

use shared::scenario::ControllerKind;
use shared::services;
use shared::{Mode, Scenario};

use runfolder::{RunFolder, SCENARIO_FILE};

/// `--spin-us`'s default (µs).
pub use device::wait::DEFAULT_SPIN_US;

/// Arguments of `fnnpid run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    pub scenario: PathBuf,
    /// How time is kept.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// Run folder to write (created; must be empty or an earlier run folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Control law, overriding the scenario's `controller.kind`
    /// (none, pid, fuzzy-pid, fnn-pid).
    #[arg(long, value_enum)]
    pub controller: Option<ControllerKind>,
    /// Service prefix of the run (default: `fnnpid-<pid>-<random>`).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Also print what the children write to stdout.
    #[arg(long)]
    pub verbose: bool,
    /// Do not render the plots and `report.md` into `<out>/report/` at the end.
    #[arg(long)]
    pub no_report: bool,
    /// The logger writes no `run.mcap` / `metadata.yaml` (the CSV and JSON
    /// files only): for an A/B of the recording's cost.
    #[arg(long)]
    pub no_mcap: bool,
    /// Plant or hardware I/O program to run instead of `plant_sim` (a path, or
    /// a name looked up on PATH). It gets `--scenario S --prefix P --mode M
    /// --wait-subscribers 2` (docs/HARDWARE.md).
    #[arg(long, value_name = "PROGRAM")]
    pub plant: Option<PathBuf>,
    /// An argument for the `--plant` program, put before the standard ones
    /// (repeat it: `--plant python3 --plant-arg python/plant.py`).
    #[arg(
        long = "plant-arg",
        value_name = "ARG",
        requires = "plant",
        allow_hyphen_values = true
    )]
    pub plant_args: Vec<String>,
    /// Observers of the run's state (`fnnpid bridge`, `fnnpid monitor`) the
    /// plant waits for, beyond the controller and the logger, before its first
    /// state: start them first and they miss no tick. The `state` service
    /// takes 4 subscribers, so at most 2.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=2))]
    pub wait_observers: u8,
    /// Lockstep: `one-cpu` (plant and controller on one CPU, yielding) or
    /// `split` (a CPU each, polling `--spin-us`, then blocking; logger
    /// unpinned). docs/ARCHITECTURE.md, "Lockstep placement".
    #[arg(long, value_parser = device::Placement::parse, default_value = "one-cpu")]
    pub lockstep_placement: device::Placement,
    /// Lockstep split: how long each half polls before it blocks (µs).
    #[arg(long, value_name = "US", default_value_t = device::wait::DEFAULT_SPIN_US)]
    pub spin_us: u64,
}

impl RunArgs {
    /// The `--lockstep-placement` and `--spin-us` of `plant_sim` and the
    /// controller (none for an external `--plant`, or off lockstep).
    pub fn lockstep_args(&self) -> Vec<String> {
        if self.mode != Mode::Lockstep || self.lockstep_placement == device::Placement::OneCpu {
            return Vec::new();
        }
        vec![
            "--lockstep-placement".to_string(),
            self.lockstep_placement.as_str().to_string(),
            "--spin-us".to_string(),
            self.spin_us.to_string(),
        ]
    }

    /// Under `--lockstep-placement split` on two or more CPUs: the plant's
    /// and the controller's CPU (the last two of `cpus`).
    pub fn split_cpus(&self, cpus: &[usize]) -> Option<[usize; 2]> {
        let split =
            self.mode == Mode::Lockstep && self.lockstep_placement == device::Placement::Split;
        match cpus {
            [.., a, b] if split => Some([*a, *b]),
            _ => None,
        }
    }
}

/// Files a run writes into its folder; an earlier run's are replaced.
pub use runfolder::RUN_FILES;

/// Bad input: reported with exit code 2, nothing started
/// ([`super::exit_on_usage`]).
pub use shared::process::Usage as BadInput;

/// The plant process of a run.
pub struct PlantProgram {
    /// `plant_sim` next to fnnpid, or the `--plant` program (resolved).
    pub exe: PathBuf,
    /// Given by `--plant`.
    pub external: bool,
    /// `--plant-arg`s, before the standard arguments.
    pub args: Vec<String>,
}

impl PlantProgram {
    /// Its role name in messages (`[plant] …`, `plant failed …`).
    pub fn name(&self) -> &'static str {
        if self.external {
            "plant"
        } else {
            "plant_sim"
        }
    }

    /// The `--mode` it gets.
    pub fn mode(&self, mode: Mode) -> Mode {
        if self.external {
            mode
        } else {
            mode.plant_sim_mode()
        }
    }
}

/// Everything checked before a process starts.
pub struct Plan {
    /// The scenario as run (the `--controller` override applied).
    pub scenario: Scenario,
    /// The run's name (the scenario's, or the file's stem).
    pub name: String,
    /// The scenario file in the run folder, which every child reads.
    pub scenario_file: PathBuf,
    /// The control law.
    pub kind: ControllerKind,
    /// The service prefix.
    pub prefix: String,
    /// The run folder (absolute).
    pub out: PathBuf,
    /// Where `logger`, `plant_sim` and `controller` are.
    pub bin_dir: PathBuf,
    /// The plant process.
    pub plant: PlantProgram,
    /// The run folder's lock, held for the whole run.
    pub lock: runfolder::FolderLock,
}

/// Checks the input of `fnnpid run` and prepares the run folder; nothing starts.
pub fn plan(args: &RunArgs) -> Result<Plan, BadInput> {
    let shown = args.scenario.display().to_string();
    let scenario = Scenario::load(&args.scenario).map_err(|e| BadInput(e.to_string()))?;
    let kind = args.controller.unwrap_or(scenario.controller.kind);
    // The override goes into the scenario as run, as `fnnpid sim` does.
    let mut spec = scenario.spec().clone();
    spec.controller.kind = kind;
    let scenario = Scenario::from_spec(spec, &shown).map_err(|e| BadInput(e.to_string()))?;
    controller::Controller::new(&scenario, kind)
        .map_err(|e| BadInput(format!("scenario `{shown}`: {e}")))?;
    shared::affinity::check_runtime_cpu(scenario.runtime.cpu)
        .map_err(|e| BadInput(format!("scenario `{shown}`: {e}")))?;
    let name = runfolder::scenario_name(&scenario, &args.scenario);
    let prefix = match &args.prefix {
        Some(p) => p.clone(),
        None => unique_prefix(),
    };
    services::validate_prefix(&prefix).map_err(BadInput)?;
    if args.plant.is_some() && !args.lockstep_args().is_empty() {
        return Err(BadInput(
            "--lockstep-placement split needs plant_sim (an external --plant does not ring the \
             controller's doorbell)"
                .to_string(),
        ));
    }
    let external = match &args.plant {
        Some(p) => Some(resolve_program(p).map_err(|why| {
            BadInput(format!(
                "--plant `{}`: {why}; give the path of an executable (docs/HARDWARE.md)",
                p.display()
            ))
        })?),
        None => None,
    };
    let needed: &[&str] = if external.is_some() {
        &["logger", "controller"]
    } else {
        &["logger", "plant_sim", "controller"]
    };
    let bin_dir = super::procs::bin_dir(needed).map_err(BadInput)?;
    let (out, folder, lock) = prepare_out(&args.out)?;
    folder
        .write_scenario(&scenario)
        .map_err(|e| BadInput(e.to_string()))?;
    let scenario_file = out.join(runfolder::SCENARIO_FILE);
    let plant = match external {
        Some(exe) => PlantProgram {
            exe,
            external: true,
            args: args.plant_args.clone(),
        },
        None => PlantProgram {
            exe: bin_dir.join("plant_sim"),
            external: false,
            args: Vec::new(),
        },
    };
    Ok(Plan {
        scenario,
        name,
        scenario_file,
        kind,
        prefix,
        out,
        bin_dir,
        plant,
        lock,
    })
}

/// The absolute path of the program `p` names: a path (with a `/`) to an
/// executable file, or a bare name found on `PATH`; else why not.
fn resolve_program(p: &Path) -> Result<PathBuf, String> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |c: &Path| {
        c.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    let bare = p.components().count() == 1 && !p.as_os_str().to_string_lossy().contains('/');
    if bare {
        let path = std::env::var_os("PATH").unwrap_or_default();
        return std::env::split_paths(&path)
            .map(|d| d.join(p))
            .find(|c| executable(c))
            .ok_or_else(|| "not found on PATH".to_string());
    }
    match p.metadata() {
        Err(e) => Err(format!("{e}")),
        Ok(m) if !m.is_file() => Err("not a file".to_string()),
        Ok(_) if !executable(p) => Err("not executable (chmod +x it)".to_string()),
        Ok(_) => std::fs::canonicalize(p).map_err(|e| e.to_string()),
    }
}

/// Creates the run folder, or checks that an existing one is empty or an
/// earlier run folder (whose run files are then removed), and locks it: a
/// folder another run is writing is refused before anything in it changes.
/// Returns its canonical path, the folder to write and the lock to hold.
pub fn prepare_out(out: &Path) -> Result<(PathBuf, RunFolder, runfolder::FolderLock), BadInput> {
    let shown = out.display();
    if out.exists() && !out.is_dir() {
        return Err(BadInput(format!(
            "run folder `{shown}` exists and is not a directory"
        )));
    }
    let folder = RunFolder::create(out).map_err(|e| BadInput(e.to_string()))?;
    let entries: Vec<_> = std::fs::read_dir(out)
        .map_err(|e| BadInput(format!("cannot read run folder `{shown}`: {e}")))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|e| e != runfolder::LOCK_FILE)
        .collect();
    if !entries.is_empty() && !entries.iter().any(|e| e == SCENARIO_FILE) {
        return Err(BadInput(format!(
            "run folder `{shown}` is not empty and not a run folder; give an empty or new directory"
        )));
    }
    let lock = folder.lock().map_err(|e| BadInput(e.to_string()))?;
    for f in RUN_FILES {
        let p = out.join(f);
        if p.is_file() {
            std::fs::remove_file(&p)
                .map_err(|e| BadInput(format!("cannot replace `{}`: {e}", p.display())))?;
        }
    }
    let out =
        std::fs::canonicalize(out).map_err(|e| BadInput(format!("run folder `{shown}`: {e}")))?;
    Ok((out, folder, lock))
}

/// `fnnpid-<pid>-<random>`: no two runs on a machine share it.
pub fn unique_prefix() -> String {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    format!("fnnpid-{}-{:08x}", std::process::id(), h.finish() as u32)
}
