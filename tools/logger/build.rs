//! Sets `FNNPID_GIT_REV` (the git revision `run.mcap` names) from the
//! environment, else from `git rev-parse HEAD`; left unset when neither
//! works (the logger then says "unknown").

use std::io::Write;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let o = Command::new("git").args(args).output().ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
    let mut out = std::io::stdout();
    let _ = writeln!(out, "cargo:rerun-if-env-changed=FNNPID_GIT_REV");
    let rev = std::env::var("FNNPID_GIT_REV")
        .ok()
        .filter(|s| !s.is_empty())
        .or_else(|| git(&["rev-parse", "HEAD"]));
    if let Some(rev) = rev {
        let _ = writeln!(out, "cargo:rustc-env=FNNPID_GIT_REV={rev}");
    }
    // Built again when HEAD moves (a commit, a checkout).
    for file in ["HEAD", "logs/HEAD"] {
        if let Some(p) = git(&["rev-parse", "--git-path", file]) {
            if std::path::Path::new(&p).exists() {
                let _ = writeln!(out, "cargo:rerun-if-changed={p}");
            }
        }
    }
}
