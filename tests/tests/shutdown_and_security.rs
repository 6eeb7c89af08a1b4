//! A running group: its shared memory and files are its user's only, no process opens a
//! network socket, the supervisor starts only its own services and the scenario's bridge;
//! SIGTERM to the supervisor ends every child and leaves no file of the prefix in /dev/shm.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::collections::HashSet;
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

/// A run that lasts: a tiny replanning budget never gets close to the cycle limit quickly.
fn long_run(tmp: &Scratch) -> Run {
    let scenario = scenario(
        "car_two_routes.toml",
        &[("iterations = 300", "iterations = 20000"), ("max_cycles =", "max_cycles = 100000")],
        &tmp.0,
    );
    let run = Run::start(&scenario, &tmp.0.join("run"));
    run.wait_for_log("replanner", "cycle=2}", Duration::from_secs(60));
    run
}

/// Inodes of the IP sockets on this host.
fn ip_socket_inodes() -> HashSet<String> {
    let mut out = HashSet::new();
    for table in ["tcp", "tcp6", "udp", "udp6", "raw", "raw6"] {
        let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
        for line in text.lines().skip(1) {
            if let Some(inode) = line.split_whitespace().nth(9) {
                out.insert(inode.to_string());
            }
        }
    }
    out
}

#[test]
fn a_running_group_is_private_opens_no_network_socket_and_starts_only_its_own_programs() {
    let tmp = Scratch::new("security");
    let mut run = long_run(&tmp);
    let prefix = run.prefix().expect("prefix");
    let files = shm_files(&prefix);
    assert!(!files.is_empty());
    for f in files {
        let mode = std::fs::metadata(&f).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{} has mode {mode:o}", f.display());
    }
    for entry in std::fs::read_dir(&run.out).unwrap().flatten() {
        let mode = entry.metadata().unwrap().permissions().mode() & 0o777;
        assert_eq!(mode & 0o077, 0, "{} has mode {mode:o}", entry.path().display());
    }
    let ip = ip_socket_inodes();
    let procs = run.processes();
    assert_eq!(procs.len(), 5);
    for (module, pid, program, _) in &procs {
        for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).unwrap().flatten() {
            let target = std::fs::read_link(fd.path()).map(|t| t.display().to_string()).unwrap_or_default();
            if let Some(inode) = target.strip_prefix("socket:[").and_then(|s| s.strip_suffix(']')) {
                assert!(!ip.contains(inode), "{module} has a network socket open");
            }
        }
        let name = std::path::Path::new(program).file_name().unwrap().to_string_lossy().to_string();
        assert!(program.starts_with(&bin_dir().display().to_string()), "{program} is not one of ours");
        let expected = if module == "bridge" { "aura-sim-bridge".to_string() } else { format!("aura-{module}") };
        assert_eq!(name, expected, "the scenario's bridge is the built-in one");
    }
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGTERM).unwrap();
    run.wait(Duration::from_secs(30));
}

#[test]
fn sigterm_to_the_supervisor_ends_every_child_and_leaves_no_shared_memory() {
    let tmp = Scratch::new("sigterm");
    let mut run = long_run(&tmp);
    let prefix = run.prefix().expect("prefix");
    let pids: Vec<u32> = run.processes().iter().map(|p| p.1).collect();
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGTERM).unwrap();
    let status = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(130), "interrupted: {}", run.stderr());
    for pid in pids {
        assert!(!alive(pid), "child {pid} still running");
    }
    assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
    assert!(run.file("summary.json").contains("\"reached_goal\": false"));
}

#[test]
fn a_supervisor_killed_outright_leaves_no_child_running() {
    let tmp = Scratch::new("sigkill");
    let mut run = long_run(&tmp);
    let pids: Vec<u32> = run.processes().iter().map(|p| p.1).collect();
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGKILL).unwrap();
    run.wait(Duration::from_secs(10));
    // Each child gets SIGTERM from the kernel (parent-death signal) and stops by itself.
    let until = std::time::Instant::now() + Duration::from_secs(30);
    while pids.iter().any(|&p| alive(p)) {
        assert!(std::time::Instant::now() < until, "children outlived their supervisor");
        std::thread::sleep(Duration::from_millis(20));
    }
}
