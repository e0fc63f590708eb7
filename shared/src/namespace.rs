//! The iceoryx2 namespace of a user: the root directory and the `/dev/shm`
//! name prefix every node, service listing and clean-up of the bench uses
//! ([`config`]), so that two users of one machine run side by side and
//! neither sees the other's services. The rule (normative:
//! `docs/CONTRACT.md`, "The iceoryx2 namespace"), for the effective uid `U`:
//!
//! 1. [`CONFIG_ENV`] names an iceoryx2 config file: that file, as written
//!    (its `global.root-path` and `global.prefix` included);
//! 2. else iceoryx2's defaults with the prefix `iox2_u<U>_` and the root
//!    [`ROOT_ENV`] if set, else `$XDG_RUNTIME_DIR/iceoryx2/` when
//!    `XDG_RUNTIME_DIR` is an absolute, real directory of `U` with mode 0700,
//!    else `/tmp/iceoryx2-<U>/`.
//!
//! Whatever the source, the root is created (mode 0700) when missing and
//! must pass [`private_dir::check`]: a directory another user made first, or
//! can write or replace, is refused with [`NamespaceError::Unsafe`] naming the
//! path and the fix. iceoryx2's own search for a config file (relative to the
//! working directory, then the user's and the system's) is not used: a run's
//! namespace does not depend on where a process was started.

pub mod private_dir;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use iceoryx2::prelude::{Config, FileName, FilePath, Path as IoxPath, SemanticString};

/// Environment variable naming an iceoryx2 config file to use as it is.
pub const CONFIG_ENV: &str = "FNNPID_IOX2_CONFIG";
/// Environment variable naming the root directory (the prefix stays per user).
pub const ROOT_ENV: &str = "FNNPID_IOX2_ROOT";
/// Longest root path accepted (bytes): iceoryx2 appends node and service
/// paths to it within its limit of 255.
pub const MAX_ROOT_LEN: usize = 128;

/// Where the root path came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// The config file named by [`CONFIG_ENV`].
    ConfigFile(PathBuf),
    /// [`ROOT_ENV`].
    RootEnv,
    /// `$XDG_RUNTIME_DIR/iceoryx2/`.
    XdgRuntimeDir,
    /// `/tmp/iceoryx2-<uid>/`.
    Tmp,
}

impl Origin {
    /// What the user does about a refused root from here.
    pub fn fix(&self) -> String {
        match self {
            Origin::ConfigFile(_) => {
                "point the file's global.root-path at a directory of yours".to_string()
            }
            Origin::RootEnv => format!("set {ROOT_ENV} to a directory of yours"),
            Origin::XdgRuntimeDir | Origin::Tmp => format!(
                "remove it (it is not this user's to use: as its owner, or root) or set \
                 {ROOT_ENV} to a directory of yours"
            ),
        }
    }
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::ConfigFile(p) => write!(f, "{CONFIG_ENV}={}", p.display()),
            Origin::RootEnv => write!(f, "{ROOT_ENV}"),
            Origin::XdgRuntimeDir => write!(f, "XDG_RUNTIME_DIR"),
            Origin::Tmp => write!(f, "the per-user default"),
        }
    }
}

/// The iceoryx2 config of this user, with where its root came from.
#[derive(Debug, Clone)]
pub struct Namespace {
    /// The config every node is created with.
    pub config: Config,
    /// Where `global.root-path` came from.
    pub origin: Origin,
}

impl Namespace {
    /// The root directory (`global.root-path`, with a trailing `/`).
    pub fn root(&self) -> &str {
        self.config.global.root_path().as_str()
    }

    /// The `/dev/shm` name prefix (`global.prefix`).
    pub fn prefix(&self) -> String {
        self.config.global.prefix.to_string()
    }

    /// `root `R`, shm prefix `P` (from …)`, for messages.
    pub fn describe(&self) -> String {
        format!(
            "iceoryx2 root `{}`, shm prefix `{}` (from {})",
            self.root(),
            self.prefix(),
            self.origin
        )
    }
}

/// Why the namespace cannot be set up.
#[derive(Debug, Clone, thiserror::Error)]
pub enum NamespaceError {
    /// Both overrides are set.
    #[error(
        "{CONFIG_ENV} and {ROOT_ENV} are both set: set one (a config file gives its own \
         root-path and prefix)"
    )]
    BothSet,
    /// An override is not a usable path.
    #[error("{var}=`{value}`: {why}")]
    BadValue {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// The rule it breaks.
        why: String,
    },
    /// The config file cannot be loaded.
    #[error("cannot load the iceoryx2 config file `{}` ({CONFIG_ENV}): {detail}", .path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// iceoryx2's error.
        detail: String,
    },
    /// The root directory is not safe (or cannot be created).
    #[error(
        "the iceoryx2 root `{}` (from {origin}) is refused: {why}; {} (docs/CONTRACT.md, \
         \"The iceoryx2 namespace\")",
        .root.display(),
        .origin.fix()
    )]
    Unsafe {
        /// The root directory.
        root: PathBuf,
        /// Where it came from.
        origin: Origin,
        /// What is wrong with it.
        why: private_dir::Unsafe,
    },
}

/// The namespace of this process, worked out once (from the environment and
/// the effective uid) and then shared by every node, listing and clean-up.
pub fn namespace() -> Result<&'static Namespace, NamespaceError> {
    static NS: OnceLock<Result<Namespace, NamespaceError>> = OnceLock::new();
    NS.get_or_init(|| {
        resolve(
            |k| std::env::var_os(k).map(|v| v.to_string_lossy().into_owned()),
            euid(),
        )
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// The iceoryx2 config of this process (see [`namespace`]).
pub fn config() -> Result<&'static Config, NamespaceError> {
    namespace().map(|n| &n.config)
}

/// The effective uid of this process.
pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The `/dev/shm` name prefix of user `euid` when no config file is given.
pub fn user_prefix(euid: u32) -> String {
    format!("iox2_u{euid}_")
}

/// The namespace for the environment `env` and the effective uid `euid`;
/// creates and checks the root.
pub fn resolve(
    env: impl Fn(&str) -> Option<String>,
    euid: u32,
) -> Result<Namespace, NamespaceError> {
    let set = |k: &str| env(k).filter(|v| !v.is_empty());
    let (config, origin) = match (set(CONFIG_ENV), set(ROOT_ENV)) {
        (Some(_), Some(_)) => return Err(NamespaceError::BothSet),
        (Some(file), None) => (load(&file)?, Origin::ConfigFile(PathBuf::from(file))),
        (None, root) => {
            let (root, origin) = match root {
                Some(r) => (absolute(ROOT_ENV, &r)?, Origin::RootEnv),
                None => default_root(set("XDG_RUNTIME_DIR"), euid),
            };
            let mut config = Config::default();
            config.global.set_root_path(&iox_path(ROOT_ENV, &root)?);
            config.global.prefix = FileName::new(user_prefix(euid).as_bytes()).map_err(|e| {
                NamespaceError::BadValue {
                    var: "global.prefix",
                    value: user_prefix(euid),
                    why: format!("not a file name: {e:?}"),
                }
            })?;
            (config, origin)
        }
    };
    let root = PathBuf::from(config.global.root_path().as_str());
    private_dir::ensure(&root, euid).map_err(|why| NamespaceError::Unsafe {
        root,
        origin: origin.clone(),
        why,
    })?;
    Ok(Namespace { config, origin })
}

/// `$XDG_RUNTIME_DIR/iceoryx2/` when that is a private directory of `euid`,
/// else `/tmp/iceoryx2-<euid>/`.
fn default_root(xdg: Option<String>, euid: u32) -> (String, Origin) {
    use std::os::unix::fs::MetadataExt;
    let private = |d: &Path| {
        d.is_absolute()
            && std::fs::symlink_metadata(d)
                .is_ok_and(|m| m.is_dir() && m.uid() == euid && m.mode() & 0o077 == 0)
    };
    match xdg {
        Some(x) if private(Path::new(&x)) => (
            format!("{}/iceoryx2/", x.trim_end_matches('/')),
            Origin::XdgRuntimeDir,
        ),
        _ => (format!("/tmp/iceoryx2-{euid}/"), Origin::Tmp),
    }
}

/// `value` as an absolute root path of at most [`MAX_ROOT_LEN`] bytes, with a
/// trailing `/`.
fn absolute(var: &'static str, value: &str) -> Result<String, NamespaceError> {
    let bad = |why: &str| NamespaceError::BadValue {
        var,
        value: value.to_string(),
        why: why.to_string(),
    };
    if !value.starts_with('/') {
        return Err(bad("must be an absolute path"));
    }
    let root = format!("{}/", value.trim_end_matches('/'));
    if root == "/" {
        return Err(bad("must not be `/`"));
    }
    if root.len() > MAX_ROOT_LEN {
        return Err(bad(&format!("longer than {MAX_ROOT_LEN} bytes")));
    }
    Ok(root)
}

fn iox_path(var: &'static str, root: &str) -> Result<IoxPath, NamespaceError> {
    IoxPath::new(root.as_bytes()).map_err(|e| NamespaceError::BadValue {
        var,
        value: root.to_string(),
        why: format!("not a path iceoryx2 accepts: {e:?}"),
    })
}

fn load(file: &str) -> Result<Config, NamespaceError> {
    let err = |detail: String| NamespaceError::ConfigFile {
        path: PathBuf::from(file),
        detail,
    };
    let path =
        FilePath::new(file.as_bytes()).map_err(|e| err(format!("not a file path: {e:?}")))?;
    let config = Config::from_file(&path).map_err(|e| err(format!("{e:?}")))?;
    let root = config.global.root_path().as_str().to_string();
    absolute(CONFIG_ENV, &root).map_err(|e| err(format!("its global.root-path: {e}")))?;
    Ok(config)
}

#[cfg(test)]
mod tests;
