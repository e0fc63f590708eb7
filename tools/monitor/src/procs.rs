//! What the messages do not say about a run — its mode, its control law, its
//! scenario and the real-time settings its loops were granted — read from the
//! processes of the run on this machine: those with `--prefix P` on their
//! command line (`/proc/<pid>/cmdline`, as `fnnpid run` starts them), their
//! scenario file, and the scheduling, CPUs and locked memory of their main
//! thread, where both loops run (`/proc/<pid>/stat`, `/proc/<pid>/status`).
//! Only read; whatever cannot be read is `None` and shown as "unknown".

use std::path::{Path, PathBuf};

use shared::Scenario;

/// What a process with `--prefix P` does in its run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// `controller`.
    Controller,
    /// Whatever plays the plant: `plant_sim`, `hwio_template`, a Python plant.
    Plant,
    /// `logger`.
    Logger,
    /// `fnnpid run`.
    Launcher,
}

/// One process of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Proc {
    /// Its pid.
    pub pid: i32,
    /// Its role.
    pub role: Role,
    /// Its arguments (argv, the program first).
    pub args: Vec<String>,
}

impl Proc {
    /// The value after `--name` (or of `--name=value`).
    pub fn arg(&self, name: &str) -> Option<&str> {
        arg_value(&self.args, name)
    }
}

fn arg_value<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    let flag = format!("--{name}");
    let eq = format!("--{name}=");
    args.iter().enumerate().find_map(|(i, a)| {
        if *a == flag {
            args.get(i + 1).map(String::as_str)
        } else {
            a.strip_prefix(eq.as_str())
        }
    })
}

/// Programs that run another one with its arguments after their own
/// (`timeout 60 fnnpid run …`, `taskset -c 1 plant.py …`): the process they
/// start is the one with the role, so they have none.
const WRAPPERS: &[&str] = &[
    "timeout", "taskset", "chrt", "nice", "ionice", "numactl", "env", "stdbuf", "nohup", "setsid",
    "sudo", "runuser", "su", "strace", "ltrace", "perf", "time", "gdb", "valgrind",
];

/// The role of a process started with `args` in the run `prefix`, if it is one.
pub fn role_of(args: &[String], prefix: &str) -> Option<Role> {
    if arg_value(args, "prefix") != Some(prefix) {
        return None;
    }
    let program = args.first().map(|p| {
        Path::new(p)
            .file_name()
            .map_or_else(String::new, |f| f.to_string_lossy().into_owned())
    })?;
    if WRAPPERS.contains(&program.as_str()) {
        return None;
    }
    match program.as_str() {
        "controller" => Some(Role::Controller),
        "logger" => Some(Role::Logger),
        "fnnpid" => (args.get(1).map(String::as_str) == Some("run")).then_some(Role::Launcher),
        // Any other program given the standard plant arguments plays the plant.
        _ => (arg_value(args, "scenario").is_some() && arg_value(args, "mode").is_some())
            .then_some(Role::Plant),
    }
}

/// The argument lists of the processes this user can read, with their pids.
pub fn all_processes() -> Vec<(i32, Vec<String>)> {
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let me = std::process::id() as i32;
    dir.flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|&pid| pid != me)
        .filter_map(|pid| {
            let raw = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
            let args: Vec<String> = raw
                .split(|&b| b == 0)
                .filter(|a| !a.is_empty())
                .map(|a| String::from_utf8_lossy(a).into_owned())
                .collect();
            (!args.is_empty()).then_some((pid, args))
        })
        .collect()
}

/// The processes of run `prefix` among `all`.
pub fn processes_of(all: &[(i32, Vec<String>)], prefix: &str) -> Vec<Proc> {
    all.iter()
        .filter_map(|(pid, args)| {
            role_of(args, prefix).map(|role| Proc {
                pid: *pid,
                role,
                args: args.clone(),
            })
        })
        .collect()
}

/// The scheduling a thread was granted, read back from `/proc`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Granted {
    /// `SCHED_FIFO`, `SCHED_OTHER`, …
    pub policy: String,
    /// Real-time priority (0 outside SCHED_FIFO / SCHED_RR).
    pub priority: u32,
    /// CPUs it may run on (`Cpus_allowed_list`).
    pub cpus: String,
    /// Locked memory (kB, `VmLck`; > 0 after `mlockall`).
    pub locked_kb: u64,
}

impl Granted {
    /// Reads the main thread of `pid`.
    pub fn of(pid: i32) -> Option<Self> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
        Self::parse(&stat, &status)
    }

    /// From the text of `/proc/<pid>/stat` and `/proc/<pid>/status`.
    pub fn parse(stat: &str, status: &str) -> Option<Self> {
        // Fields after the command name in parentheses start at field 3;
        // rt_priority is field 40, policy field 41 (proc(5)).
        let after = &stat[stat.rfind(')')? + 1..];
        let fields: Vec<&str> = after.split_whitespace().collect();
        let priority = fields.get(37)?.parse().ok()?;
        let policy = match fields.get(38)?.parse::<u32>().ok()? {
            0 => "SCHED_OTHER",
            1 => "SCHED_FIFO",
            2 => "SCHED_RR",
            3 => "SCHED_BATCH",
            5 => "SCHED_IDLE",
            6 => "SCHED_DEADLINE",
            _ => "unknown policy",
        };
        let field = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .map(str::trim)
        };
        Some(Self {
            policy: policy.to_string(),
            priority,
            cpus: field("Cpus_allowed_list:").unwrap_or("?").to_string(),
            locked_kb: field("VmLck:")
                .and_then(|v| v.trim_end_matches("kB").trim().parse().ok())
                .unwrap_or(0),
        })
    }

    /// One line: `SCHED_FIFO 80, CPUs 0-1, 12.3 MiB locked`.
    pub fn describe(&self) -> String {
        let prio = if self.priority > 0 {
            format!(" {}", self.priority)
        } else {
            String::new()
        };
        let lock = if self.locked_kb > 0 {
            format!("{:.1} MiB locked", self.locked_kb as f64 / 1024.0)
        } else {
            "memory not locked".to_string()
        };
        format!("{}{prio}, CPUs {}, {lock}", self.policy, self.cpus)
    }
}

/// What is known of a run beyond its messages.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunInfo {
    /// `lockstep`, `realtime` or `triggered` (`--mode` of its processes).
    pub mode: Option<String>,
    /// The control law (`--controller`, else the scenario's `controller.kind`).
    pub law: Option<String>,
    /// The scenario file the controller read.
    pub scenario_file: Option<PathBuf>,
    /// The run folder (`--out`).
    pub out: Option<PathBuf>,
    /// Ticks of the run (the scenario's).
    pub ticks: Option<u64>,
    /// Control period (s, the scenario's).
    pub period_s: Option<f64>,
    /// The surface's unit normal (the scenario's).
    pub normal: Option<[f64; 2]>,
    /// What the controller's loop thread was granted.
    pub controller_rt: Option<Granted>,
    /// What the plant's loop thread was granted.
    pub plant_rt: Option<Granted>,
    /// The pids of the run's processes found.
    pub pids: Vec<(Role, i32)>,
}

impl RunInfo {
    /// Gathers what the processes of `prefix` tell (reads `/proc` and the
    /// scenario file).
    pub fn gather(prefix: &str) -> Self {
        Self::from_procs(&processes_of(&all_processes(), prefix), true)
    }

    /// From the processes of one run; `read_proc` also reads their granted
    /// settings (off in tests of made-up processes).
    pub fn from_procs(procs: &[Proc], read_proc: bool) -> Self {
        let find = |r: Role| procs.iter().find(|p| p.role == r);
        let (ctrl, plant, launcher) = (
            find(Role::Controller),
            find(Role::Plant),
            find(Role::Launcher),
        );
        let by_pref = |name: &str| {
            [ctrl, plant, launcher, find(Role::Logger)]
                .into_iter()
                .flatten()
                .find_map(|p| p.arg(name).map(str::to_string))
        };
        let scenario_file = by_pref("scenario").map(PathBuf::from);
        let scenario = scenario_file
            .as_deref()
            .and_then(|f| Scenario::load(f).ok());
        let law = ctrl
            .and_then(|c| c.arg("controller"))
            .or(launcher.and_then(|l| l.arg("controller")))
            .map(str::to_string)
            .or(scenario
                .as_ref()
                .map(|s| s.controller.kind.name().to_string()));
        Self {
            mode: by_pref("mode"),
            law,
            out: by_pref("out").map(PathBuf::from),
            ticks: scenario.as_ref().map(|s| s.ticks()),
            period_s: scenario.as_ref().map(|s| s.timing.period_s),
            normal: scenario.as_ref().map(|s| s.surface.unit_normal()),
            scenario_file,
            controller_rt: ctrl.filter(|_| read_proc).and_then(|p| Granted::of(p.pid)),
            plant_rt: plant.filter(|_| read_proc).and_then(|p| Granted::of(p.pid)),
            pids: procs.iter().map(|p| (p.role, p.pid)).collect(),
        }
    }
}

impl RunInfo {
    /// This, with what `older` knew filled in where this knows nothing (a
    /// process of the run that has exited since).
    pub fn or(self, older: &RunInfo) -> RunInfo {
        let o = older.clone();
        RunInfo {
            mode: self.mode.or(o.mode),
            law: self.law.or(o.law),
            scenario_file: self.scenario_file.or(o.scenario_file),
            out: self.out.or(o.out),
            ticks: self.ticks.or(o.ticks),
            period_s: self.period_s.or(o.period_s),
            normal: self.normal.or(o.normal),
            controller_rt: self.controller_rt.or(o.controller_rt),
            plant_rt: self.plant_rt.or(o.plant_rt),
            pids: if self.pids.is_empty() {
                o.pids
            } else {
                self.pids
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn roles_come_from_the_program_and_the_prefix() {
        let p = "run-7";
        let c = args("/x/controller --scenario s.toml --prefix run-7 --mode realtime --out d --controller pid");
        assert_eq!(role_of(&c, p), Some(Role::Controller));
        assert_eq!(role_of(&c, "run-8"), None);
        let plant = args("python3 python/plant.py --scenario s --prefix=run-7 --mode realtime");
        assert_eq!(role_of(&plant, p), Some(Role::Plant));
        assert_eq!(
            role_of(&args("fnnpid run --prefix run-7 --scenario s"), p),
            Some(Role::Launcher)
        );
        // The monitor itself, a shell or tmux naming the prefix are no part of the run.
        assert_eq!(role_of(&args("fnnpid monitor --prefix run-7"), p), None);
        assert_eq!(
            role_of(&args("tmux new-session -d fnnpid --prefix run-7"), p),
            None
        );
        assert_eq!(
            role_of(&args("logger --scenario s --prefix run-7 --out d"), p),
            Some(Role::Logger)
        );
        // A wrapper is not the process it starts (it was taken for the plant,
        // whose settings the monitor then showed: SCHED_OTHER, nothing locked).
        for w in [
            "timeout 120 fnnpid run --scenario s --mode realtime --prefix run-7",
            "taskset -c 1 python3 plant.py --scenario s --mode realtime --prefix run-7",
            "/usr/bin/chrt -f 80 /x/plant_sim --scenario s --mode realtime --prefix run-7",
        ] {
            assert_eq!(role_of(&args(w), p), None, "{w}");
        }
    }

    #[test]
    fn mode_and_law_come_from_the_controller_first() {
        let all = vec![
            (10, args("fnnpid run --scenario nowhere.toml --prefix q --mode lockstep --controller fuzzy-pid")),
            (11, args("controller --scenario nowhere.toml --prefix q --mode realtime --out runs/x --controller pid")),
        ];
        let procs = processes_of(&all, "q");
        assert_eq!(procs.len(), 2);
        let info = RunInfo::from_procs(&procs, false);
        assert_eq!(info.mode.as_deref(), Some("realtime"));
        assert_eq!(info.law.as_deref(), Some("pid"));
        assert_eq!(info.out, Some(PathBuf::from("runs/x")));
        assert_eq!(info.ticks, None, "the scenario file does not exist");
        assert_eq!(RunInfo::from_procs(&[], false), RunInfo::default());
    }

    #[test]
    fn granted_settings_are_parsed_from_proc() {
        let stat = "4242 (control ler) S 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 80 1 0 0";
        let status = "Name:\tcontroller\nVmLck:\t   12800 kB\nCpus_allowed_list:\t1\n";
        let g = Granted::parse(stat, status).expect("parsed");
        assert_eq!(
            g,
            Granted {
                policy: "SCHED_FIFO".to_string(),
                priority: 80,
                cpus: "1".to_string(),
                locked_kb: 12800
            }
        );
        assert_eq!(g.describe(), "SCHED_FIFO 80, CPUs 1, 12.5 MiB locked");
        assert_eq!(Granted::parse("garbage", ""), None);
        let me = Granted::of(std::process::id() as i32).expect("own process");
        assert!(!me.policy.is_empty());
    }
}
