//! One running group's isolated iceoryx2 world: its own file prefix (nothing crosses
//! prefixes) and its own root directory (node and socket files), readable by its user only.
//!
//! Group roots live in one directory per user, `/tmp/aura-<uid>/` (mode 0700, owned by the
//! user, never a link: [`users_dir`] verifies it and refuses it otherwise), so no other user
//! can plant anything where a sweep looks. Sweeps and removals read entries with
//! `symlink_metadata` and never follow a link: a link where a root should be is left alone.
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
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
    #[error("the per-user group directory {0} is not safe to use: {1} (remove it; aura creates it, mode 0700)")]
    Unsafe(String, String),
}

/// The effective user of this process (the owner of /proc/self).
fn euid() -> Option<u32> {
    std::fs::metadata("/proc/self").map(|m| m.uid()).ok()
}

/// This user's directory of group roots: `/tmp/aura-<uid>`.
pub fn users_dir_path() -> PathBuf {
    PathBuf::from(format!("/tmp/aura-{}", euid().unwrap_or(u32::MAX)))
}

/// Why `dir` is no safe home for this user's group roots, if it is not: it must be a real
/// directory (not a link), owned by this user, with no permission for group or others.
pub fn unsafe_because(dir: &StdPath) -> Option<String> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) => return Some(e.to_string()),
    };
    let Some(me) = euid() else { return Some("this process's user cannot be read from /proc/self".into()) };
    if meta.file_type().is_symlink() {
        Some("it is a symbolic link".into())
    } else if !meta.is_dir() {
        Some("it is not a directory".into())
    } else if meta.uid() != me {
        Some(format!("it belongs to uid {}, not to this user (uid {me})", meta.uid()))
    } else if meta.mode() & 0o077 != 0 {
        Some(format!("its mode is {:o}: group or others may write or read it", meta.mode() & 0o777))
    } else {
        None
    }
}

/// `dir` as this user's directory of group roots: created (0700) when missing, then
/// verified ([`unsafe_because`]); never repaired, never followed.
pub fn verified_dir(dir: &StdPath) -> Result<PathBuf, GroupError> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(GroupError::Io(dir.display().to_string(), e)),
    }
    match unsafe_because(dir) {
        Some(why) => Err(GroupError::Unsafe(dir.display().to_string(), why)),
        None => Ok(dir.to_path_buf()),
    }
}

/// This user's verified directory of group roots ([`users_dir_path`]).
pub fn users_dir() -> Result<PathBuf, GroupError> {
    verified_dir(&users_dir_path())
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
    /// A fresh group for run `run_id`: a prefix no other run shares, a root in this user's
    /// directory of group roots ([`users_dir_path`]; [`Group::create_root`] verifies it).
    pub fn for_run(run_id: u64) -> Group {
        Self::for_run_in(&users_dir_path(), run_id)
    }

    /// The group of run `run_id` with its root in `dir`.
    pub fn for_run_in(dir: &StdPath, run_id: u64) -> Group {
        let prefix = format!("aura{run_id:016x}_");
        Group { root: dir.join(format!("{ROOT_NAME}{run_id:016x}/")), prefix, base_config: None }
    }

    /// The root without its trailing slash: the directory entry itself, so that nothing
    /// resolves through it if it were a link.
    pub fn root_entry(&self) -> PathBuf {
        self.root.components().collect()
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

    /// Creates the root directory, user-only (rwx------), before any process uses it, in a
    /// verified directory of this user's ([`verified_dir`]); an existing entry is refused
    /// unless it is this user's own directory.
    pub fn create_root(&self) -> Result<(), GroupError> {
        let entry = self.root_entry();
        if let Some(parent) = entry.parent() {
            verified_dir(parent)?;
        }
        let err = |e| GroupError::Io(self.root.display().to_string(), e);
        match std::fs::DirBuilder::new().mode(0o700).create(&entry) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(err(e)),
        }
        if let Some(why) = unsafe_because(&entry) {
            return Err(GroupError::Unsafe(entry.display().to_string(), why));
        }
        Ok(())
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
            // Never through a link: a planted one would hand its target's mode to us.
            let meta = std::fs::symlink_metadata(&f)?;
            let mode = meta.permissions().mode();
            if meta.is_file() && mode & 0o077 != 0 {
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
        // Only this user's own directory, in a directory verified as this user's: a link or
        // anything else found there instead is left alone.
        let entry = self.root_entry();
        let verified = entry.parent().is_some_and(|p| unsafe_because(p).is_none()) && unsafe_because(&entry).is_none();
        if verified {
            let _ = std::fs::remove_dir_all(&entry);
        }
        left
    }
}

/// A group root's name before its run id.
const ROOT_NAME: &str = "aura-iox-";

impl Group {
    /// The group whose root directory is `root` (a name [`Group::for_run`] gave it, in
    /// the directory it is in).
    pub fn from_root(root: &StdPath) -> Option<Group> {
        let name = root.file_name()?.to_str()?;
        let id = u64::from_str_radix(name.strip_prefix(ROOT_NAME)?, 16).ok()?;
        Some(Group::for_run_in(root.parent()?, id))
    }

    /// The group roots in `dir` that are real directories of this user's (links and other
    /// users' entries are skipped), with their metadata.
    pub fn roots_in(dir: &StdPath) -> Vec<(Group, std::fs::Metadata)> {
        let Some(me) = euid() else { return Vec::new() };
        files_with_prefix(dir, ROOT_NAME)
            .into_iter()
            .filter_map(|root| {
                let meta = std::fs::symlink_metadata(&root).ok()?;
                let mine = meta.is_dir() && !meta.file_type().is_symlink() && meta.uid() == me;
                Some((Group::from_root(&root)?, meta)).filter(|_| mine)
            })
            .collect()
    }

    /// Removes what groups of this user left behind when their supervisor was killed
    /// outright: a root directory older than `min_age` whose group has no live node.
    /// Returns the groups removed. Younger groups are left alone (one may be starting).
    pub fn sweep_stale(min_age: std::time::Duration) -> Vec<Group> {
        match users_dir() {
            Ok(dir) => Self::sweep_stale_in(&dir, min_age),
            Err(_) => Vec::new(),
        }
    }

    /// [`Group::sweep_stale`] in `dir`, which the caller verified.
    pub fn sweep_stale_in(dir: &StdPath, min_age: std::time::Duration) -> Vec<Group> {
        let mut removed = Vec::new();
        for (group, meta) in Self::roots_in(dir) {
            let old = meta.modified().ok().and_then(|m| m.elapsed().ok()).is_some_and(|age| age >= min_age);
            if !old {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{lchown, symlink};

    /// A scratch directory of this test's own (mode 0700), removed first if left over.
    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("aura-group-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::DirBuilder::new().mode(0o700).create(&dir).unwrap();
        dir
    }

    fn root_user() -> bool {
        euid() == Some(0)
    }

    #[test]
    fn the_users_directory_is_created_private_and_refused_when_anyone_else_could_touch_it() {
        let dir = scratch("users-dir");
        let fresh = dir.join("fresh");
        assert_eq!(verified_dir(&fresh).unwrap(), fresh);
        assert_eq!(std::fs::symlink_metadata(&fresh).unwrap().mode() & 0o777, 0o700);
        assert!(verified_dir(&fresh).is_ok(), "an existing private directory is taken as it is");
        let open = dir.join("open");
        std::fs::create_dir(&open).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o755)).unwrap();
        assert!(verified_dir(&open).unwrap_err().to_string().contains("mode is 755"));
        let link = dir.join("link");
        symlink(&fresh, &link).unwrap();
        assert!(verified_dir(&link).unwrap_err().to_string().contains("symbolic link"));
        if root_user() {
            let theirs = dir.join("theirs");
            std::fs::DirBuilder::new().mode(0o700).create(&theirs).unwrap();
            lchown(&theirs, Some(65534), Some(65534)).unwrap();
            assert!(verified_dir(&theirs).unwrap_err().to_string().contains("belongs to uid 65534"));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_link_where_a_group_root_should_be_is_neither_used_nor_followed() {
        let dir = scratch("planted");
        let victim = scratch("victim");
        std::fs::write(victim.join("precious"), "keep me").unwrap();
        let group = Group::for_run_in(&dir, 0xe1);
        symlink(&victim, group.root_entry()).unwrap();
        assert!(group.create_root().unwrap_err().to_string().contains("symbolic link"), "not used");
        assert!(Group::roots_in(&dir).is_empty(), "not a root");
        group.remove_leftovers();
        Group::sweep_stale_in(&dir, std::time::Duration::ZERO);
        assert_eq!(std::fs::read_to_string(victim.join("precious")).unwrap(), "keep me", "not followed");
        assert!(std::fs::symlink_metadata(group.root_entry()).is_ok(), "left alone");
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&victim);
    }

    #[test]
    fn a_stale_group_root_of_this_user_is_swept_and_another_users_is_not() {
        let dir = scratch("stale");
        let mine = Group::for_run_in(&dir, 0xa1);
        mine.create_root().unwrap();
        std::fs::write(mine.root.join("node"), "").unwrap();
        let theirs = Group::for_run_in(&dir, 0xb1);
        theirs.create_root().unwrap();
        if root_user() {
            lchown(theirs.root_entry(), Some(65534), Some(65534)).unwrap();
        }
        let swept = Group::sweep_stale_in(&dir, std::time::Duration::ZERO);
        assert!(swept.contains(&mine), "{swept:?}");
        assert!(!mine.root.exists(), "removed");
        if root_user() {
            assert!(!swept.contains(&theirs) && theirs.root.exists(), "another user's root is not ours to remove");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
