//! One run directory per run: a launch takes an exclusive lock on `RUN_DIR/.lock` for the
//! run's life (so two launches into one directory cannot mix, `--replace` or not), and
//! refuses a directory that already holds a run unless told to replace it (then the earlier
//! run's files are removed first; other files are left alone).
use nix::fcntl::{Flock, FlockArg};
use std::fs::File;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The lock file inside a run directory.
pub const LOCK: &str = ".lock";

/// The files and directories a run writes into its directory; any of them there means the
/// directory holds a run.
pub const RUN_FILES: [&str; 10] = [
    "scenario.toml",
    "scene.json",
    "processes.csv",
    "trajectory.csv",
    "cycles.csv",
    "summary.json",
    "picture.svg",
    "trajectory.tmp",
    "cycles.tmp",
    "logs",
];

/// Why a run directory cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    #[error("{} already holds a run ({found}); choose another --out, or pass --replace to remove that run first", dir.display())]
    HoldsRun { dir: PathBuf, found: String },
    #[error("{} is locked by another launch that is still running (its {LOCK}); it is refused even with --replace", dir.display())]
    Locked { dir: PathBuf },
    #[error("cannot prepare {}: {what}: {err}", dir.display())]
    Io { dir: PathBuf, what: String, err: std::io::Error },
}

/// A run directory this process holds (the lock is released when it is dropped, or when
/// the process dies).
#[derive(Debug)]
pub struct RunDir {
    pub path: PathBuf,
    _lock: Flock<File>,
}

/// The run files found in `dir`.
pub fn run_files(dir: &Path) -> Vec<&'static str> {
    RUN_FILES.into_iter().filter(|f| dir.join(f).symlink_metadata().is_ok()).collect()
}

/// Locks an existing run directory (to rebuild its files): refused while a launch holds it.
pub fn take_existing(dir: &Path) -> Result<RunDir, RunDirError> {
    let io = |err| RunDirError::Io { dir: dir.to_path_buf(), what: "open the lock file".into(), err };
    lock(dir, open_lock(dir).map_err(io)?)
}

/// The directory's lock file (user-only), created if missing, never truncated. Opened
/// without following a link and without blocking (a FIFO there would hang a plain open);
/// anything but a regular file is refused.
fn open_lock(dir: &Path) -> std::io::Result<File> {
    let path = dir.join(LOCK);
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .mode(0o600)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOFOLLOW | libc::O_NOCTTY)
        .open(&path)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    if !f.metadata()?.is_file() {
        return Err(std::io::Error::other(format!("{}: not a regular file", path.display())));
    }
    Ok(f)
}

fn lock(dir: &Path, file: File) -> Result<RunDir, RunDirError> {
    match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
        Ok(l) => Ok(RunDir { path: dir.to_path_buf(), _lock: l }),
        Err((_, nix::errno::Errno::EWOULDBLOCK)) => Err(RunDirError::Locked { dir: dir.to_path_buf() }),
        Err((_, e)) => Err(RunDirError::Io { dir: dir.to_path_buf(), what: "lock".into(), err: e.into() }),
    }
}

/// Creates (mode 0700) and locks `dir`; refuses it if it holds a run, unless `replace`.
pub fn take(dir: &Path, replace: bool) -> Result<RunDir, RunDirError> {
    // Errors name the directory as an absolute path.
    let dir = &std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    let io = |what: &str| {
        let what = what.to_string();
        move |err| RunDirError::Io { dir: dir.to_path_buf(), what, err }
    };
    std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir).map_err(io("create the directory"))?;
    let held = lock(dir, open_lock(dir).map_err(io("open the lock file"))?)?;
    let found = run_files(dir);
    if !found.is_empty() {
        if !replace {
            return Err(RunDirError::HoldsRun { dir: dir.to_path_buf(), found: found.join(", ") });
        }
        for f in found {
            let p = dir.join(f);
            let r = if p.symlink_metadata().is_ok_and(|m| m.is_dir()) {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            r.map_err(io(&format!("remove the earlier run's {f}")))?;
        }
    }
    Ok(held)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("aura-rundir-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_directory_with_a_run_is_refused_unless_replaced_and_a_held_one_always() {
        let dir = scratch("refuse");
        let held = take(&dir, false).expect("a fresh directory");
        // A second launch while the first holds it: refused, even with --replace.
        assert!(matches!(take(&dir, true), Err(RunDirError::Locked { .. })));
        std::fs::write(dir.join("scenario.toml"), "x").unwrap();
        std::fs::create_dir_all(dir.join("logs")).unwrap();
        std::fs::write(dir.join("logs/bridge.log"), "x").unwrap();
        std::fs::write(dir.join("notes.txt"), "mine").unwrap();
        drop(held);
        let e = take(&dir, false).unwrap_err();
        assert!(matches!(e, RunDirError::HoldsRun { .. }));
        let text = e.to_string();
        assert!(text.contains(&dir.display().to_string()) && text.contains("scenario.toml, logs"), "{text}");
        let again = take(&dir, true).expect("replaced");
        assert!(run_files(&dir).is_empty());
        assert!(dir.join("notes.txt").exists(), "only run files are removed");
        drop(again);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_fifo_or_a_link_as_the_lock_file_is_refused_without_hanging() {
        let dir = scratch("fifo");
        std::fs::create_dir_all(&dir).unwrap();
        assert!(std::process::Command::new("mkfifo").arg(dir.join(LOCK)).status().unwrap().success());
        let (tx, rx) = std::sync::mpsc::channel();
        let d = dir.clone();
        std::thread::spawn(move || tx.send(take(&d, false).map(drop).map_err(|e| e.to_string())));
        let e = rx.recv_timeout(std::time::Duration::from_secs(10)).expect("hung on a FIFO").unwrap_err();
        assert!(e.contains(LOCK), "{e}");
        std::fs::remove_file(dir.join(LOCK)).unwrap();
        std::os::unix::fs::symlink("/dev/null", dir.join(LOCK)).unwrap();
        assert!(take_existing(&dir).is_err(), "a link is not followed");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
