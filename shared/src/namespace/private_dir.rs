//! The check that makes a directory safe to be a user's iceoryx2 root: it is a
//! real directory (not a symbolic link), it belongs to the user, nobody else
//! may write into it, and nobody else may replace it (every directory above it
//! belongs to root or the user and is writable by nobody else, unless it is
//! sticky like `/tmp`). A missing root is created with mode 0700.

use std::fs::{DirBuilder, Metadata};
use std::io::ErrorKind;
use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Why a directory is not a safe iceoryx2 root.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Unsafe {
    /// The path is a symbolic link.
    #[error("it is a symbolic link (to `{}`): whoever made it decides where the files go", .target.display())]
    Symlink {
        /// Where the link points.
        target: PathBuf,
    },
    /// The path is not a directory.
    #[error("it is not a directory")]
    NotADirectory,
    /// The directory belongs to another user.
    #[error("it belongs to uid {owner}, not to this user (uid {euid})")]
    Owner {
        /// Its owner.
        owner: u32,
        /// The effective uid of this process.
        euid: u32,
    },
    /// Group or others may write into it.
    #[error("it is writable by its group or by others (mode {mode:04o}): anyone could replace its files")]
    Writable {
        /// Its permission bits.
        mode: u32,
    },
    /// A directory above it lets another user replace it.
    #[error("`{}` above it {why}: another user could replace the root", .dir.display())]
    Ancestor {
        /// The directory above.
        dir: PathBuf,
        /// What is wrong with it.
        why: String,
    },
    /// It cannot be read or created.
    #[error("{0}")]
    Io(String),
}

/// Makes sure `dir` exists (creating the last component with mode 0700 when
/// it is missing; its parent must exist) and is safe for `euid`.
pub fn ensure(dir: &Path, euid: u32) -> Result<(), Unsafe> {
    match DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
        Err(e) if e.kind() == ErrorKind::NotFound => {
            return Err(Unsafe::Io(
                "cannot create it: its parent directory does not exist".to_string(),
            ))
        }
        Err(e) => return Err(Unsafe::Io(format!("cannot create it: {e}"))),
    }
    check(dir, euid)
}

/// Checks that an existing `dir` is safe for `euid` (see the module doc).
pub fn check(dir: &Path, euid: u32) -> Result<(), Unsafe> {
    let md =
        std::fs::symlink_metadata(dir).map_err(|e| Unsafe::Io(format!("cannot read it: {e}")))?;
    if md.file_type().is_symlink() {
        let target = std::fs::read_link(dir).unwrap_or_default();
        return Err(Unsafe::Symlink { target });
    }
    if !md.is_dir() {
        return Err(Unsafe::NotADirectory);
    }
    if md.uid() != euid {
        return Err(Unsafe::Owner {
            owner: md.uid(),
            euid,
        });
    }
    if md.mode() & 0o022 != 0 {
        return Err(Unsafe::Writable {
            mode: md.mode() & 0o7777,
        });
    }
    check_ancestors(dir, euid)
}

/// Every directory above `dir` (symbolic links resolved) belongs to root or
/// `euid`, and is writable by nobody else unless it is sticky.
fn check_ancestors(dir: &Path, euid: u32) -> Result<(), Unsafe> {
    let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) else {
        return Ok(());
    };
    let real = std::fs::canonicalize(parent)
        .map_err(|e| Unsafe::Io(format!("cannot resolve `{}`: {e}", parent.display())))?;
    for a in real.ancestors() {
        let md = std::fs::metadata(a)
            .map_err(|e| Unsafe::Io(format!("cannot read `{}`: {e}", a.display())))?;
        if let Some(why) = ancestor_problem(&md, euid) {
            return Err(Unsafe::Ancestor {
                dir: a.to_path_buf(),
                why,
            });
        }
    }
    Ok(())
}

fn ancestor_problem(md: &Metadata, euid: u32) -> Option<String> {
    let mode = md.mode();
    if md.uid() != 0 && md.uid() != euid {
        Some(format!("belongs to uid {}", md.uid()))
    } else if mode & 0o022 != 0 && mode & 0o1000 == 0 {
        Some(format!(
            "is writable by its group or by others without the sticky bit (mode {:04o})",
            mode & 0o7777
        ))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::namespace::tests::{chmod, dir, tmp};

    fn euid() -> u32 {
        // SAFETY: geteuid has no preconditions.
        unsafe { libc::geteuid() }
    }

    #[test]
    fn a_missing_root_is_created_0700_and_accepted() {
        let t = tmp();
        let root = t.path().join("root");
        ensure(&root, euid()).unwrap();
        let md = std::fs::symlink_metadata(&root).unwrap();
        assert!(md.is_dir());
        assert_eq!(md.mode() & 0o777, 0o700);
        // A second time (another process of the run) it exists and is fine.
        ensure(&root, euid()).unwrap();
    }

    #[test]
    fn an_existing_root_readable_by_others_but_not_writable_is_accepted() {
        let t = tmp();
        let root = dir(t.path(), "root", 0o750);
        check(&root, euid()).unwrap();
    }

    #[test]
    fn a_root_of_another_owner_is_refused_naming_both_uids() {
        let t = tmp();
        let root = dir(t.path(), "root", 0o700);
        // The directory is ours; checking it for another uid is the same as
        // another user having created it for us.
        let other = euid() + 4242;
        let e = check(&root, other).unwrap_err();
        assert_eq!(
            e,
            Unsafe::Owner {
                owner: euid(),
                euid: other
            }
        );
        assert!(e.to_string().contains(&format!("uid {other}")), "{e}");
    }

    #[test]
    fn a_group_or_world_writable_root_is_refused() {
        let t = tmp();
        let root = t.path().join("root");
        std::fs::create_dir(&root).unwrap();
        for mode in [0o770, 0o702, 0o777, 0o1777] {
            chmod(&root, mode);
            let e = check(&root, euid()).unwrap_err();
            assert!(matches!(e, Unsafe::Writable { .. }), "{mode:o}: {e}");
            assert!(e.to_string().contains(&format!("{mode:04o}")), "{e}");
        }
    }

    #[test]
    fn a_symlink_is_refused_even_to_a_good_directory() {
        let t = tmp();
        let real = dir(t.path(), "real", 0o700);
        let link = t.path().join("link");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        let e = ensure(&link, euid()).unwrap_err();
        assert_eq!(e, Unsafe::Symlink { target: real });
        // A dangling link is not followed into a new directory either.
        let dangling = t.path().join("dangling");
        std::os::unix::fs::symlink(t.path().join("nowhere"), &dangling).unwrap();
        assert!(matches!(
            ensure(&dangling, euid()),
            Err(Unsafe::Symlink { .. })
        ));
        assert!(!t.path().join("nowhere").exists());
    }

    #[test]
    fn a_file_is_not_a_root() {
        let t = tmp();
        let f = t.path().join("file");
        std::fs::write(&f, b"").unwrap();
        assert_eq!(ensure(&f, euid()).unwrap_err(), Unsafe::NotADirectory);
    }

    #[test]
    fn a_missing_parent_is_not_created() {
        let t = tmp();
        let e = ensure(&t.path().join("a/b"), euid()).unwrap_err();
        assert!(
            e.to_string().contains("parent directory does not exist"),
            "{e}"
        );
    }

    #[test]
    fn a_parent_others_may_write_without_the_sticky_bit_is_refused() {
        let t = tmp();
        let open = dir(t.path(), "open", 0o777);
        let root = open.join("root");
        let e = ensure(&root, euid()).unwrap_err();
        assert!(
            matches!(&e, Unsafe::Ancestor { dir, .. } if *dir == open),
            "{e}"
        );
        // Sticky, like /tmp: others cannot rename or remove our entry.
        chmod(&open, 0o1777);
        ensure(&root, euid()).unwrap();
    }

    #[test]
    fn a_parent_of_another_user_is_refused() {
        let t = tmp();
        let root = dir(t.path(), "root", 0o700);
        let md = std::fs::metadata(t.path()).unwrap();
        // SAFETY: plain libc calls on a path we own; only run when the parent
        // can be given away (as root) — otherwise the rule is checked directly.
        if euid() == 0 {
            let c = std::ffi::CString::new(t.path().as_os_str().as_encoded_bytes()).unwrap();
            assert_eq!(unsafe { libc::chown(c.as_ptr(), 4242, 4242) }, 0);
            let e = check(&root, 0).unwrap_err();
            assert!(e.to_string().contains("belongs to uid 4242"), "{e}");
        } else {
            assert!(ancestor_problem(&md, md.uid() + 1).is_some());
        }
    }
}
