//! One running group's isolated iceoryx2 world: its own file prefix (nothing crosses
//! prefixes) and its own root directory (node and socket files), readable by its user only.
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
use std::path::{Path as StdPath, PathBuf};

/// Where iceoryx2 puts its shared-memory segments on Linux.
pub const SHM_DIR: &str = "/dev/shm";

#[derive(Debug, thiserror::Error)]
pub enum GroupError {
    #[error("iceoryx2 prefix `{0}` is not a valid file name (letters, digits, `_`, `-`, `.`)")]
    Prefix(String),
    #[error("iceoryx2 root `{0}` is not a valid absolute directory path")]
    Root(String),
    #[error("cannot read the iceoryx2 config {0}: {1}")]
    ConfigFile(String, String),
    #[error("cannot prepare the group directory {0}: {1}")]
    Io(String, std::io::Error),
}

/// The identity of a running group on the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// File prefix of every iceoryx2 resource of the group.
    pub prefix: String,
    /// The iceoryx2 root directory of the group (must end with `/`).
    pub root: PathBuf,
    /// An iceoryx2 TOML config to start from (QoS defaults); prefix and root override it.
    pub base_config: Option<PathBuf>,
}

impl Group {
    /// A fresh group for run `run_id`: a prefix no other run shares, a root under /tmp.
    pub fn for_run(run_id: u64) -> Group {
        let prefix = format!("aura{run_id:016x}_");
        Group { root: PathBuf::from(format!("/tmp/aura-iox-{run_id:016x}/")), prefix, base_config: None }
    }

    /// The iceoryx2 configuration every process of the group uses.
    pub fn config(&self) -> Result<Config, GroupError> {
        let mut config = match &self.base_config {
            Some(path) => {
                let text = path.to_string_lossy();
                let file = FilePath::new(text.as_bytes())
                    .map_err(|e| GroupError::ConfigFile(text.to_string(), format!("{e:?}")))?;
                Config::from_file(&file).map_err(|e| GroupError::ConfigFile(text.to_string(), format!("{e:?}")))?
            }
            None => Config::default(),
        };
        config.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|_| GroupError::Prefix(self.prefix.clone()))?;
        let root = self.root.to_string_lossy();
        let root = Path::new(root.as_bytes()).map_err(|_| GroupError::Root(root.to_string()))?;
        config.global.set_root_path(&root);
        Ok(config)
    }

    /// Creates the root directory, user-only (rwx------), before any process uses it.
    pub fn create_root(&self) -> Result<(), GroupError> {
        let err = |e| GroupError::Io(self.root.display().to_string(), e);
        std::fs::DirBuilder::new().recursive(true).mode(0o700).create(&self.root).map_err(err)?;
        std::fs::set_permissions(&self.root, std::fs::Permissions::from_mode(0o700)).map_err(err)
    }

    /// Shared-memory files of this group still in /dev/shm.
    pub fn shm_files(&self) -> Vec<PathBuf> {
        files_with_prefix(StdPath::new(SHM_DIR), &self.prefix)
    }

    /// Takes group and other permissions off every shared-memory file of the group.
    ///
    /// iceoryx2 0.10 creates one file world-read-writable on purpose: the 16-byte global
    /// management segment (`enable_global_access(true)`), shared across users. A group runs
    /// as one user, so the supervisor tightens it right after creating its own node.
    pub fn restrict_permissions(&self) -> std::io::Result<()> {
        for f in self.shm_files() {
            let mode = std::fs::metadata(&f)?.permissions().mode();
            if mode & 0o077 != 0 {
                std::fs::set_permissions(&f, std::fs::Permissions::from_mode(mode & 0o700))?;
            }
        }
        Ok(())
    }

    /// Removes the stale resources of every dead node of the group; returns how many
    /// dead nodes were found.
    pub fn cleanup_dead_nodes(config: &Config) -> usize {
        let mut dead = 0;
        let _ = Node::<ipc::Service>::list(config, |state| {
            if let NodeState::Dead(view) = state {
                dead += 1;
                if let Err(e) = view.try_remove_stale_resources() {
                    eprintln!("iceoryx2: cannot clean a dead node: {e:?}");
                }
            }
            CallbackProgression::Continue
        });
        dead
    }

    /// After every process of the group is gone: cleans dead nodes, then removes what the
    /// group still has in /dev/shm (only files with its own prefix) and its root directory.
    /// Returns the files removed by hand.
    pub fn remove_leftovers(&self) -> Vec<PathBuf> {
        if let Ok(config) = self.config() {
            Self::cleanup_dead_nodes(&config);
        }
        let left = self.shm_files();
        for f in &left {
            let _ = std::fs::remove_file(f);
        }
        let _ = std::fs::remove_dir_all(&self.root);
        left
    }
}

/// Where group root directories live, and their name before the run id.
const ROOT_STEM: &str = "/tmp/aura-iox-";

impl Group {
    /// The group whose root directory is `root` (a name [`Group::for_run`] gave it).
    pub fn from_root(root: &StdPath) -> Option<Group> {
        let name = root.file_name()?.to_str()?;
        let id = u64::from_str_radix(name.strip_prefix("aura-iox-")?, 16).ok()?;
        Some(Group::for_run(id))
    }

    /// Removes what groups of this user left behind when their supervisor was killed
    /// outright: a root directory older than `min_age` whose group has no live node.
    /// Returns the groups removed. Younger groups are left alone (one may be starting).
    pub fn sweep_stale(min_age: std::time::Duration) -> Vec<Group> {
        use std::os::unix::fs::MetadataExt;
        let stem = StdPath::new(ROOT_STEM);
        let (Some(dir), Some(prefix)) = (stem.parent(), stem.file_name().and_then(|n| n.to_str())) else {
            return Vec::new();
        };
        // /proc/self belongs to this process's effective user.
        let Ok(me) = std::fs::metadata("/proc/self").map(|m| m.uid()) else {
            return Vec::new();
        };
        let mut removed = Vec::new();
        for root in files_with_prefix(dir, prefix) {
            let Ok(meta) = std::fs::metadata(&root) else { continue };
            let old = meta.modified().ok().and_then(|m| m.elapsed().ok()).is_some_and(|age| age >= min_age);
            let Some(group) = Group::from_root(&root) else { continue };
            if meta.uid() != me || !old {
                continue;
            }
            let Ok(config) = group.config() else { continue };
            let mut alive = 0;
            let _ = Node::<ipc::Service>::list(&config, |state| {
                // Anything not known dead may still be someone's live process.
                if !matches!(state, NodeState::Dead(_)) {
                    alive += 1;
                }
                CallbackProgression::Continue
            });
            if alive == 0 {
                group.remove_leftovers();
                removed.push(group);
            }
        }
        removed
    }
}

fn files_with_prefix(dir: &StdPath, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect();
    out.sort();
    out
}
