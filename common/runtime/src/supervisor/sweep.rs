//! The leftovers of groups whose supervisor was killed outright. Each supervisor writes
//! `supervisor` (its pid and kernel start time) into its group's root directory; a launch
//! that finds a group root of its user whose supervisor is gone kills whatever still runs
//! with that group's run id in its environment (a bridge's own children, a module that
//! missed its parent-death signal) and removes the group's files at once. Roots without
//! the marker are left to the age rule (`Group::sweep_stale`).
use super::children::RUN_ID_ENV;
use aura_bus::Group;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// The marker's name inside the group root.
pub const MARKER: &str = "supervisor";

/// The kernel's start time of a process (clock ticks since boot), from /proc/PID/stat.
fn start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command (which may hold spaces) start at the state, field 3; the
    // start time is field 22.
    stat.rsplit_once(')')?.1.split_whitespace().nth(19)?.parse().ok()
}

/// Whether the process is a zombie (or gone).
fn gone(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat.rsplit_once(')').is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => true,
    }
}

/// Writes this process's marker into the group root.
pub fn mark(group: &Group) -> std::io::Result<()> {
    let me = std::process::id();
    let start = start_time(me).unwrap_or(0);
    std::fs::write(group.root.join(MARKER), format!("{me} {start}\n"))
}

/// Whether the supervisor the marker names is still running.
fn supervisor_alive(marker: &str) -> bool {
    let mut f = marker.split_whitespace();
    let (Some(pid), Some(start)) =
        (f.next().and_then(|p| p.parse::<u32>().ok()), f.next().and_then(|s| s.parse::<u64>().ok()))
    else {
        // Unreadable: treat as alive, the age rule applies.
        return true;
    };
    !gone(pid) && start_time(pid) == Some(start)
}

/// Processes of this user whose environment carries `RUN_ID_ENV=run_id`.
pub fn processes_of_run(run_id: &str) -> Vec<u32> {
    let Ok(me) = std::fs::metadata("/proc/self").map(|m| m.uid()) else { return Vec::new() };
    let needle = format!("{RUN_ID_ENV}={run_id}");
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else { return out };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        if pid == std::process::id() || e.metadata().map(|m| m.uid()).ok() != Some(me) {
            continue;
        }
        let Ok(env) = std::fs::read(e.path().join("environ")) else { continue };
        if env.split(|&b| b == 0).any(|v| v == needle.as_bytes()) {
            out.push(pid);
        }
    }
    out
}

/// Kills the leftovers of every group of this user whose supervisor has died and removes
/// its files; returns the group roots removed. Only this user's verified directory of group
/// roots is looked in ([`aura_bus::group::users_dir`]); nothing when it is not safe.
pub fn sweep_dead_groups() -> Vec<PathBuf> {
    match aura_bus::group::users_dir() {
        Ok(dir) => sweep_in(&dir),
        Err(e) => {
            tracing::warn!("no sweep of dead groups: {e}");
            Vec::new()
        }
    }
}

/// The longest marker read: a pid and a start time.
const MARKER_BYTES: u64 = 64;

/// The marker in `root`, if it is a regular file (opened without following a link and
/// without blocking on a FIFO), read up to [`MARKER_BYTES`].
fn read_marker(root: &Path) -> Option<String> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(root.join(MARKER))
        .ok()?;
    if !f.metadata().ok()?.is_file() {
        return None;
    }
    let mut text = String::new();
    f.take(MARKER_BYTES).read_to_string(&mut text).ok()?;
    Some(text)
}

fn sweep_in(dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    for (mut group, _) in Group::roots_in(dir) {
        let root = group.root_entry();
        let Some(id) = root.file_name().and_then(|n| n.to_str()).and_then(|n| n.strip_prefix("aura-iox-")) else {
            continue;
        };
        let id = id.to_string();
        let Some(marker) = read_marker(&root) else { continue };
        if supervisor_alive(&marker) {
            continue;
        }
        let pids = processes_of_run(&id);
        for &p in &pids {
            tracing::warn!(pid = p, group = id, "a process of a group whose supervisor died: SIGKILL");
            let _ = kill(Pid::from_raw(p as i32), Signal::SIGKILL);
        }
        // Give the kernel a moment to let them go (their new parent reaps them).
        let until = std::time::Instant::now() + std::time::Duration::from_secs(2);
        while pids.iter().any(|&p| !gone(p)) && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        // The marker is not iceoryx2 configuration: the default config is enough to list
        // and clean the group's nodes.
        group.base_config = None;
        group.remove_leftovers();
        removed.push(root);
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_marker_names_a_live_supervisor_only_while_that_very_process_runs() {
        let me = std::process::id();
        let start = start_time(me).expect("own start time");
        assert!(supervisor_alive(&format!("{me} {start}")));
        assert!(!supervisor_alive(&format!("{me} {}", start + 1)), "a reused pid is another process");
        assert!(!supervisor_alive("4194304999 1"), "no such pid");
        assert!(supervisor_alive("garbage"), "unreadable: left to the age rule");
    }

    #[test]
    fn the_processes_of_a_run_are_found_by_their_environment() {
        let id = format!("{:016x}", 0xdead_0000_0000_0000u64 ^ std::process::id() as u64);
        let mut child = std::process::Command::new("sleep").arg("30").env(RUN_ID_ENV, &id).spawn().expect("sleep");
        // Until the child has exec'd, /proc shows the parent's environment: look again.
        let until = std::time::Instant::now() + std::time::Duration::from_secs(5);
        let mut found = processes_of_run(&id);
        while found.is_empty() && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(5));
            found = processes_of_run(&id);
        }
        let _ = child.kill();
        let _ = child.wait();
        assert_eq!(found, vec![child.id()]);
        assert!(processes_of_run("0000000000000000-none").is_empty());
    }

    #[test]
    fn a_dead_group_is_removed_and_a_live_one_kept() {
        let tmp = std::env::temp_dir().join(format!("aura-sweep-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        let dead = tmp.join("aura-iox-00000000000000d1");
        let live = tmp.join("aura-iox-00000000000000a1");
        let unmarked = tmp.join("aura-iox-00000000000000c1");
        for d in [&dead, &live, &unmarked] {
            std::fs::create_dir_all(d).unwrap();
        }
        std::fs::write(dead.join(MARKER), "4194304999 1\n").unwrap();
        let me = std::process::id();
        std::fs::write(live.join(MARKER), format!("{me} {}\n", start_time(me).unwrap())).unwrap();
        // Group::remove_leftovers removes the group's own root under /tmp, not this copy:
        // what is checked here is which groups are chosen.
        let removed = sweep_in(&tmp);
        assert_eq!(removed, vec![dead.clone()]);
        let _ = std::fs::remove_dir_all(&tmp);
    }

    /// A link of this user's where a group root should be, to a directory holding a marker
    /// of a dead supervisor, and a root whose marker is a FIFO: the sweep deletes nothing
    /// outside the group roots and does not hang.
    #[test]
    fn a_planted_link_and_a_fifo_marker_are_left_alone() {
        use std::os::unix::fs::DirBuilderExt;
        let scratch = |tag: &str| {
            let d = std::env::temp_dir().join(format!("aura-sweep-{tag}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&d);
            std::fs::DirBuilder::new().mode(0o700).create(&d).unwrap();
            d
        };
        let (dir, victim) = (scratch("planted"), scratch("victim"));
        std::fs::write(victim.join(MARKER), "4194304999 1\n").unwrap();
        std::fs::write(victim.join("precious"), "keep me").unwrap();
        std::os::unix::fs::symlink(&victim, dir.join("aura-iox-00000000000000e1")).unwrap();
        let fifo = dir.join("aura-iox-00000000000000f1");
        std::fs::DirBuilder::new().mode(0o700).create(&fifo).unwrap();
        nix::unistd::mkfifo(&fifo.join(MARKER), nix::sys::stat::Mode::S_IRWXU).unwrap();
        assert_eq!(sweep_in(&dir), Vec::<PathBuf>::new());
        assert_eq!(std::fs::read_to_string(victim.join("precious")).unwrap(), "keep me");
        assert!(victim.join(MARKER).exists() && fifo.exists());
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&victim);
    }
}
