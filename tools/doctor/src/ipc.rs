//! The iceoryx2 side of a run: this user's namespace (`shared::namespace`:
//! its root directory, owner and mode, its `/dev/shm` prefix), the nodes in
//! it, alive or dead, and the room left on `/dev/shm`.

use std::os::unix::fs::MetadataExt;

use iceoryx2::prelude::*;
use shared::namespace::{Namespace, NamespaceError};

use super::{names, Check, SHM_COMFORT, SHM_NEEDED};

/// Where iceoryx2 keeps its shared-memory segments on Linux.
const SHM: &str = "/dev/shm";

/// `bytes` in KiB, MiB or GiB.
fn human(bytes: u64) -> String {
    let b = bytes as f64;
    match bytes {
        b_ if b_ < 1 << 20 => format!("{:.0} KiB", b / 1024.0),
        b_ if b_ < 1 << 30 => format!("{:.1} MiB", b / f64::from(1u32 << 20)),
        _ => format!("{:.1} GiB", b / f64::from(1u32 << 30)),
    }
}

/// The name of user `uid` from `/etc/passwd` (`uid N` when not there).
fn user_name(uid: u32) -> String {
    std::fs::read_to_string("/etc/passwd")
        .ok()
        .and_then(|p| {
            p.lines().find_map(|l| {
                let f: Vec<&str> = l.split(':').collect();
                (f.get(2) == Some(&uid.to_string().as_str()))
                    .then(|| f.first().map(|n| format!("{n} (uid {uid})")))
                    .flatten()
            })
        })
        .unwrap_or_else(|| format!("uid {uid}"))
}

/// The files of `prefix` in `/dev/shm`: how many, and the space they use.
fn shm_files(prefix: &str) -> (usize, u64) {
    let Ok(dir) = std::fs::read_dir(SHM) else {
        return (0, 0);
    };
    dir.flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .filter_map(|e| e.metadata().ok())
        .fold((0, 0), |(n, b), m| (n + 1, b + m.blocks() * 512))
}

fn describe(ns: &Namespace) -> String {
    let owner = std::fs::symlink_metadata(ns.root()).map_or_else(
        |e| format!("unreadable: {e}"),
        |m| {
            format!(
                "owner {}, mode {:04o}",
                user_name(m.uid()),
                m.mode() & 0o7777
            )
        },
    );
    let prefix = ns.prefix();
    let (files, used) = shm_files(&prefix);
    format!(
        "root `{}` ({owner}; from {}), shm prefix `{prefix}`: {files} file(s) in {SHM}, {} used",
        ns.root(),
        ns.origin,
        human(used)
    )
}

/// The namespace every process of this user's runs uses (worked out, and
/// its root created and checked, as every process does), and its nodes.
pub fn namespace() -> [Check; 2] {
    let ns = match shared::namespace::namespace() {
        Ok(ns) => ns,
        Err(e) => {
            let fix = match &e {
                NamespaceError::Unsafe { origin, .. } => origin.fix(),
                _ => "docs/CONTRACT.md, \"The iceoryx2 namespace\"".to_string(),
            };
            return [
                Check::lacking(names::NAMESPACE, true, e.to_string(), fix),
                Check::lacking(
                    names::NODES,
                    false,
                    "not listed: no namespace",
                    "fix the namespace (above)",
                ),
            ];
        }
    };
    [
        Check::ok(names::NAMESPACE, true, describe(ns)),
        nodes(&ns.config),
    ]
}

/// The nodes of the namespace: alive, and dead with resources left.
fn nodes(config: &Config) -> Check {
    let (mut alive, mut dead, mut other) = (0usize, 0usize, 0usize);
    let listed = Node::<ipc::Service>::list(config, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => other += 1,
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        return Check::lacking(
            names::NODES,
            false,
            format!("cannot list them: {e:?}"),
            "check the namespace's root directory (above)",
        );
    }
    let found = format!(
        "{alive} alive, {dead} dead{}",
        if other > 0 {
            format!(", {other} unreadable")
        } else {
            String::new()
        }
    );
    if dead == 0 {
        return Check::ok(names::NODES, false, found);
    }
    Check::lacking(
        names::NODES,
        false,
        format!("{found}: the dead ones' shared memory and service entries are left"),
        "nothing by hand: `fnnpid run` removes what dead nodes left before it starts",
    )
}

/// Free space on `/dev/shm` (`statvfs`).
pub fn shm_free() -> Check {
    let fix = "a larger /dev/shm: `mount -o remount,size=1G /dev/shm` (a container: \
               `docker run --shm-size=1g`)";
    // SAFETY: a zeroed statvfs is valid; the path is NUL-terminated.
    let (ok, st) = unsafe {
        let mut st: libc::statvfs = std::mem::zeroed();
        (libc::statvfs(c"/dev/shm".as_ptr(), &mut st) == 0, st)
    };
    if !ok {
        let e = std::io::Error::last_os_error();
        return Check::lacking(names::SHM, true, format!("cannot statvfs {SHM}: {e}"), fix);
    }
    let (free, size) = (
        st.f_bavail.saturating_mul(st.f_frsize),
        st.f_blocks.saturating_mul(st.f_frsize),
    );
    let found = format!("{} free of {}", human(free), human(size));
    match free {
        f if f < SHM_NEEDED => Check::lacking(
            names::SHM,
            true,
            format!(
                "{found}: a run's segments need about {} (2-20 MiB at the default buffers)",
                human(SHM_NEEDED)
            ),
            fix,
        ),
        f if f < SHM_COMFORT => Check::ok(
            names::SHM,
            true,
            format!("{found}: runs side by side, or larger logger buffers, may not fit"),
        )
        .with_warning(fix),
        _ => Check::ok(names::SHM, true, found),
    }
}
