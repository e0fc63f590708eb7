//! The Python the cross-language tests run, and where a program is.

use std::path::PathBuf;
use std::process::Command;

use crate::missing_prerequisite;

/// The Python interpreter: `$FNNPID_PYTHON`, else `python3`.
pub fn python() -> String {
    std::env::var("FNNPID_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Whether [`python`] imports the `iceoryx2` package: [`python_imports`].
pub fn python_ready() -> bool {
    python_imports(&["iceoryx2"])
}

/// Whether [`python`] imports every one of `modules`. When it does not,
/// [`missing_prerequisite`] fails the test under CI (`.ci/run` installs
/// them) and prints "skipped: why" elsewhere.
pub fn python_imports(modules: &[&str]) -> bool {
    let out = Command::new(python())
        .args(["-c", &format!("import {}", modules.join(", "))])
        .output();
    let why = match out {
        Ok(o) if o.status.success() => return true,
        Ok(o) => format!(
            "python cannot import {} ({}); install them with \
             `pip install -r python/requirements.txt`",
            modules.join(", "),
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => format!("cannot run `{}`: {e}", python()),
    };
    missing_prerequisite(&why);
    false
}

/// The absolute path of `prog` (a path, or a name on PATH): `fnnpid run
/// --plant` takes a file. Panics when it is on neither.
pub fn which(prog: &str) -> PathBuf {
    if prog.contains('/') {
        return PathBuf::from(prog);
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(prog))
        .find(|p| p.is_file())
        .unwrap_or_else(|| panic!("`{prog}` not on PATH"))
}
