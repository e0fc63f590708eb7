//! `fnnpid bridge` end to end, on loopback only: a realtime run of a short
//! paper-derived scenario with a bridge attached, and on the far side a
//! Python subscriber that is the example of `docs/CONTRACT.md` itself, the
//! remote logger (`logger --zenoh`), and a Zenoh publisher trying to get into
//! the run. Each test has its own prefix and its own free port.
//!
//! Needs the workspace binaries (`cargo test --workspace --release` builds
//! them) and Python with `eclipse-zenoh` (`python/requirements.txt`; missing
//! under `CI=true` is a failure).

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use test_support::{bin, free_port, missing_prerequisite, repo_file, TestEnv, Watched};

mod isolation;
mod remote;

/// `fnnpid bridge` of `env`'s run on `tcp/127.0.0.1:<port>`, once it listens.
fn bridge(env: &TestEnv, port: u16, every: u64) -> Watched {
    let mut cmd = Command::new(bin("fnnpid"));
    cmd.args(["bridge", "--prefix", &env.prefix])
        .args(["--listen", &endpoint(port)])
        .args(["--every", &every.to_string()]);
    let b = Watched::spawn("fnnpid bridge", &mut cmd);
    b.wait_for("waiting for the run", Duration::from_secs(30));
    b
}

fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The Python remote subscriber of `docs/CONTRACT.md` ("The run on Zenoh"),
/// exactly as the page shows it, written into `dir`; `None` (after
/// [`missing_prerequisite`]) when Python has no `zenoh`.
fn contract_example(dir: &Path) -> Option<PathBuf> {
    let ok = Command::new("python3")
        .args(["-c", "import zenoh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        missing_prerequisite(
            "Python's `zenoh` (pip install -r python/requirements.txt: eclipse-zenoh)",
        );
        return None;
    }
    let page = std::fs::read_to_string(repo_file("docs/CONTRACT.md")).expect("CONTRACT.md");
    let section = page
        .find("## The run on Zenoh")
        .expect("CONTRACT.md has a section `## The run on Zenoh`");
    let rest = &page[section..];
    let start = rest.find("```python\n").expect("a ```python block") + "```python\n".len();
    let len = rest[start..].find("```").expect("the end of the block");
    let path = dir.join("remote_subscriber.py");
    std::fs::write(&path, &rest[start..start + len]).expect("write the example");
    Some(path)
}

/// Starts the contract's example against the bridge at `port` (its lines
/// read as they come: a pipe left full would stop it).
fn python_subscriber(script: &Path, env: &TestEnv, port: u16) -> Watched {
    let mut cmd = Command::new("python3");
    cmd.arg(script).arg(endpoint(port)).arg(&env.prefix);
    Watched::spawn("python subscriber", &mut cmd)
}

/// The ticks the example printed (first column), in the order received.
fn printed_ticks(lines: &[String]) -> Vec<u64> {
    lines
        .iter()
        .map(|l| {
            let first = l.split_whitespace().next().unwrap_or("");
            first
                .parse()
                .unwrap_or_else(|_| panic!("not a tick line: `{l}`"))
        })
        .collect()
}

/// Socket inodes of process `pid`.
pub fn socket_inodes(pid: u32) -> HashSet<u64> {
    let mut out = HashSet::new();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return out;
    };
    for fd in fds.flatten() {
        let Ok(link) = std::fs::read_link(fd.path()) else {
            continue;
        };
        let l = link.to_string_lossy();
        if let Some(n) = l.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
            if let Ok(n) = n.parse() {
                out.insert(n);
            }
        }
    }
    out
}

/// Rows `(local address, remote address, state)` of `/proc/net/<table>`
/// whose socket is one of `inodes` (addresses as the kernel writes them).
pub fn sockets(table: &str, inodes: &HashSet<u64>) -> Vec<(String, String, String)> {
    let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split_whitespace().collect();
            let inode: u64 = c.get(9)?.parse().ok()?;
            inodes
                .contains(&inode)
                .then(|| (c[1].to_string(), c[2].to_string(), c[3].to_string()))
        })
        .collect()
}

/// `127.0.0.1:<port>` as `/proc/net/tcp` writes it (little-endian host).
pub fn loopback_hex(port: u16) -> String {
    format!("0100007F:{port:04X}")
}
