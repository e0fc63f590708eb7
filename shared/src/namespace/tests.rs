use super::*;
use std::collections::HashMap;
use std::os::unix::fs::{MetadataExt, PermissionsExt};

pub(super) fn chmod(p: &Path, mode: u32) {
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

/// A directory to put roots in (0755, like a home directory).
pub(super) fn tmp() -> tempfile::TempDir {
    let t = tempfile::tempdir().unwrap();
    chmod(t.path(), 0o755);
    t
}

/// `parent/name`, created with `mode`.
pub(super) fn dir(parent: &Path, name: &str, mode: u32) -> PathBuf {
    let d = parent.join(name);
    std::fs::create_dir(&d).unwrap();
    chmod(&d, mode);
    d
}

fn env(pairs: &[(&str, String)]) -> impl Fn(&str) -> Option<String> {
    let m: HashMap<String, String> = pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    move |k| m.get(k).cloned()
}

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

#[test]
fn without_anything_set_the_root_is_tmp_per_uid_and_the_prefix_names_the_uid() {
    let ns = resolve(env(&[]), euid()).unwrap();
    assert_eq!(ns.root(), format!("/tmp/iceoryx2-{}/", euid()));
    assert_eq!(ns.prefix(), format!("iox2_u{}_", euid()));
    assert_eq!(ns.origin, Origin::Tmp);
    let md = std::fs::symlink_metadata(ns.root()).unwrap();
    assert_eq!(md.uid(), euid());
    assert_eq!(md.mode() & 0o022, 0);
}

#[test]
fn a_private_xdg_runtime_dir_is_preferred() {
    let t = tmp();
    let xdg = dir(t.path(), "run", 0o700);
    let ns = resolve(env(&[("XDG_RUNTIME_DIR", path_str(&xdg))]), euid()).unwrap();
    assert_eq!(ns.root(), format!("{}/iceoryx2/", xdg.display()));
    assert_eq!(ns.origin, Origin::XdgRuntimeDir);
    assert_eq!(ns.prefix(), user_prefix(euid()));
    let md = std::fs::symlink_metadata(xdg.join("iceoryx2")).unwrap();
    assert_eq!(md.mode() & 0o777, 0o700);
}

#[test]
fn an_xdg_runtime_dir_that_is_not_private_or_not_ours_falls_back_to_tmp() {
    let t = tmp();
    let xdg = t.path().join("run");
    std::fs::create_dir(&xdg).unwrap();
    let tmp_root = format!("/tmp/iceoryx2-{}/", euid());
    chmod(&xdg, 0o755);
    let ns = resolve(env(&[("XDG_RUNTIME_DIR", path_str(&xdg))]), euid()).unwrap();
    assert_eq!((ns.root(), &ns.origin), (tmp_root.as_str(), &Origin::Tmp));
    // Private but another user's (as under `sudo -E`): not ours. Checked for
    // a uid that does not own it, whose /tmp root is created for it: only
    // the rule that picks the directory is looked at here.
    chmod(&xdg, 0o700);
    let (root, origin) = default_root(Some(path_str(&xdg)), euid() + 4242);
    assert_eq!(origin, Origin::Tmp);
    assert_eq!(root, format!("/tmp/iceoryx2-{}/", euid() + 4242));
    // Relative: ignored.
    let (_, origin) = default_root(Some("run".to_string()), euid());
    assert_eq!(origin, Origin::Tmp);
}

#[test]
fn the_root_variable_sets_the_root_and_keeps_the_prefix_per_user() {
    let t = tmp();
    let root = t.path().join("iox");
    let ns = resolve(env(&[(ROOT_ENV, format!("{}//", root.display()))]), euid()).unwrap();
    assert_eq!(ns.root(), format!("{}/", root.display()));
    assert_eq!(ns.prefix(), user_prefix(euid()));
    assert_eq!(ns.origin, Origin::RootEnv);
    assert!(ns.describe().contains(ROOT_ENV), "{}", ns.describe());
}

#[test]
fn bad_root_values_are_refused_naming_the_variable_and_the_rule() {
    let e = resolve(env(&[(ROOT_ENV, "relative/dir".into())]), euid()).unwrap_err();
    assert!(
        e.to_string()
            .contains("FNNPID_IOX2_ROOT=`relative/dir`: must be an absolute path"),
        "{e}"
    );
    let e = resolve(env(&[(ROOT_ENV, "/".into())]), euid()).unwrap_err();
    assert!(e.to_string().contains("must not be `/`"), "{e}");
    let long = format!("/tmp/{}", "x".repeat(MAX_ROOT_LEN));
    let e = resolve(env(&[(ROOT_ENV, long)]), euid()).unwrap_err();
    assert!(e.to_string().contains("longer than 128 bytes"), "{e}");
    let e = resolve(
        env(&[
            (ROOT_ENV, "/tmp/a".into()),
            (CONFIG_ENV, "/tmp/b.toml".into()),
        ]),
        euid(),
    )
    .unwrap_err();
    assert!(matches!(e, NamespaceError::BothSet), "{e}");
}

#[test]
fn an_unsafe_root_is_refused_naming_the_path_and_the_fix() {
    let t = tmp();
    let root = dir(t.path(), "shared", 0o777);
    let e = resolve(env(&[(ROOT_ENV, path_str(&root))]), euid()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, NamespaceError::Unsafe { .. }), "{msg}");
    let path = format!("`{}/`", root.display());
    for says in [
        path.as_str(),
        "mode 0777",
        "; set FNNPID_IOX2_ROOT to a directory of yours",
    ] {
        assert!(msg.contains(says), "{msg}");
    }
}

#[test]
fn a_config_file_is_taken_as_written() {
    let t = tmp();
    let root = t.path().join("from-file");
    let file = t.path().join("iceoryx2.toml");
    std::fs::write(
        &file,
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"shared_team_\"\n",
            root.display()
        ),
    )
    .unwrap();
    let ns = resolve(env(&[(CONFIG_ENV, path_str(&file))]), euid()).unwrap();
    assert_eq!(ns.root(), format!("{}/", root.display()));
    assert_eq!(ns.prefix(), "shared_team_");
    assert_eq!(ns.origin, Origin::ConfigFile(file.clone()));
    assert!(root.is_dir(), "the root of the file is created");

    let e = resolve(
        env(&[(CONFIG_ENV, path_str(&t.path().join("none.toml")))]),
        euid(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("ConfigFileDoesNotExist"), "{e}");
    std::fs::write(&file, "[global]\nroot-path = \"rel/\"\n").unwrap();
    let e = resolve(env(&[(CONFIG_ENV, path_str(&file))]), euid()).unwrap_err();
    assert!(e.to_string().contains("must be an absolute path"), "{e}");
}

#[test]
fn the_contract_toml_keys_give_the_same_config() {
    // docs/CONTRACT.md tells a peer to write `[global] root-path` and
    // `prefix`; loading exactly that gives what the rule gives.
    let t = tmp();
    let root = t.path().join("iox");
    let ns = resolve(env(&[(ROOT_ENV, path_str(&root))]), euid()).unwrap();
    let file = t.path().join("peer.toml");
    std::fs::write(
        &file,
        format!(
            "[global]\nroot-path = \"{}\"\nprefix = \"{}\"\n",
            ns.root(),
            ns.prefix()
        ),
    )
    .unwrap();
    let peer = resolve(env(&[(CONFIG_ENV, path_str(&file))]), euid()).unwrap();
    assert_eq!(peer.config, ns.config);
    // And iceoryx2 itself writes these keys.
    let written = toml::to_string(&ns.config).unwrap();
    assert!(
        written.contains(&format!("root-path = \"{}\"", ns.root())),
        "{written}"
    );
    assert!(
        written.contains(&format!("prefix = \"{}\"", ns.prefix())),
        "{written}"
    );
}

#[test]
fn two_users_never_share_a_root_or_a_prefix() {
    // Only the rule is compared (the directories of another uid cannot be
    // created here without being that user).
    let (a, _) = default_root(None, 1000);
    let (b, _) = default_root(None, 1001);
    assert_ne!(a, b);
    assert_ne!(user_prefix(1000), user_prefix(1001));
    // No prefix is a prefix of another's (iceoryx2 lists its files by prefix).
    assert!(!user_prefix(10).starts_with(&user_prefix(1)));
    assert!(!user_prefix(1000).starts_with(&user_prefix(100)));
}
