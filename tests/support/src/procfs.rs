//! Processes as `/proc` shows them: a process's state and parent (from
//! `/proc/<pid>/stat`), the processes whose command line names a run, the
//! children of a process.

/// The fields of `/proc/<pid>/stat` after the command name, from field 3
/// (the state) on; `None` when there is no such process. The command name
/// (field 2) is in parentheses and may itself hold spaces and parentheses,
/// so the fields start after the last `)`.
fn stat_fields(pid: u32) -> Option<Vec<String>> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let (_, rest) = stat.rsplit_once(')')?;
    Some(rest.split_whitespace().map(str::to_string).collect())
}

/// The state letter of process `pid` (`R`, `S`, `T` stopped, `Z` zombie, …),
/// from `/proc/<pid>/stat`; `None` when there is no such process.
pub fn pid_state(pid: u32) -> Option<char> {
    stat_fields(pid)?.first()?.chars().next()
}

/// The parent of process `pid` (field 4 of `/proc/<pid>/stat`).
fn parent_pid(pid: u32) -> Option<u32> {
    stat_fields(pid)?.get(1)?.parse().ok()
}

/// Is process `pid` alive (and not a zombie)?
pub fn pid_alive(pid: u32) -> bool {
    !matches!(pid_state(pid), Some('Z') | Some('X') | None)
}

/// Every pid in `/proc` but this process's own.
fn other_pids() -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| pid != std::process::id())
        .collect()
}

/// Pids of live processes whose command line contains `needle`.
pub fn pids_with_arg(needle: &str) -> Vec<u32> {
    other_pids()
        .into_iter()
        .filter(|&pid| {
            std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|cmd| {
                String::from_utf8_lossy(&cmd)
                    .replace('\0', " ")
                    .contains(needle)
            })
        })
        .filter(|&pid| pid_alive(pid))
        .collect()
}

/// Pids of the live children of `parent`.
pub fn child_pids(parent: u32) -> Vec<u32> {
    other_pids()
        .into_iter()
        .filter(|&pid| parent_pid(pid) == Some(parent) && pid_alive(pid))
        .collect()
}

/// The CPUs process `pid` may run on (`Cpus_allowed_list` of
/// `/proc/<pid>/status`, e.g. `0-1,3`); `None` when there is no such process.
pub fn cpus_allowed(pid: u32) -> Option<Vec<usize>> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))?
        .trim();
    let mut cpus = Vec::new();
    for part in list.split(',').filter(|p| !p.is_empty()) {
        let (lo, hi) = part.split_once('-').unwrap_or((part, part));
        cpus.extend(lo.parse::<usize>().ok()?..=hi.parse::<usize>().ok()?);
    }
    Some(cpus)
}

/// The file name of the program process `pid` runs (the first word of its
/// command line, without its folder).
pub fn program_of(pid: u32) -> Option<String> {
    let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
    let first = cmd.split(|&b| b == 0).next()?;
    let path = String::from_utf8_lossy(first).into_owned();
    Some(path.rsplit('/').next().unwrap_or(&path).to_string())
}
