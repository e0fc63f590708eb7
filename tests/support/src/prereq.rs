//! What a test needs before it can run (root, a private mount namespace),
//! and what it does when that is missing: fail under CI, skip elsewhere.

use std::path::Path;
use std::process::Command;

/// Is this a CI run (`CI` set to anything but empty, `0` or `false`; `.ci/run`
/// sets `CI=true`)?
pub fn under_ci() -> bool {
    ci_value_means_ci(std::env::var("CI").ok().as_deref())
}

/// `CI`'s value read as CI systems set it: any value but unset, empty, `0`
/// or `false` (any case) means "under CI".
pub fn ci_value_means_ci(v: Option<&str>) -> bool {
    v.map(str::trim)
        .is_some_and(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"))
}

/// Called by a test whose prerequisite is missing, before it returns without
/// testing anything. Under CI ([`under_ci`]) it fails the test: `.ci/run`
/// provides every prerequisite, so a missing one is a broken CI machine, not a
/// pass. Elsewhere it prints `skipped: <why>` (shown with `--nocapture`, and
/// in the output of a failing run) and the test returns.
pub fn missing_prerequisite(why: &str) {
    assert!(
        !under_ci(),
        "prerequisite missing under CI (CI is set), the test cannot run: {why}"
    );
    eprintln!("skipped: {why}");
}

/// `ok`, or [`missing_prerequisite`]`(why)`: a failure under CI, a skip
/// elsewhere. Returns `ok` (the test returns when it is false).
pub fn prerequisite(ok: bool, why: &str) -> bool {
    if !ok {
        missing_prerequisite(why);
    }
    ok
}

/// Does the test run as root?
pub fn is_root() -> bool {
    shared::namespace::euid() == 0
}

/// Can this test make a private mount namespace (`unshare --mount`, root and
/// util-linux), for [`read_only_bind`]?
pub fn can_unshare_mounts() -> bool {
    is_root()
        && Command::new("unshare")
            .args(["--mount", "true"])
            .status()
            .is_ok_and(|s| s.success())
}

/// The command (program and arguments) that runs the program and arguments
/// appended to it in a private mount namespace where `target` shows `source`
/// read-only (`mount --bind`, then `remount,bind,ro`): opening it, or
/// creating anything under it, for writing fails with EROFS even for root.
/// The rest of the machine sees no change. Needs [`can_unshare_mounts`].
pub fn read_only_bind(source: &Path, target: &Path) -> Command {
    let script = format!(
        "mount --bind '{s}' '{t}' && mount -o remount,bind,ro '{t}' && exec \"$@\"",
        s = source.display(),
        t = target.display()
    );
    let mut cmd = Command::new("unshare");
    cmd.args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg(script)
        .arg("sh");
    cmd
}

#[cfg(test)]
mod tests {
    use super::ci_value_means_ci;

    #[test]
    fn ci_is_any_value_but_unset_empty_zero_or_false() {
        for v in [
            None,
            Some(""),
            Some(" "),
            Some("0"),
            Some("false"),
            Some("FALSE"),
        ] {
            assert!(!ci_value_means_ci(v), "{v:?}");
        }
        for v in ["true", "1", "yes", "github", "True"] {
            assert!(ci_value_means_ci(Some(v)), "{v}");
        }
    }
}
