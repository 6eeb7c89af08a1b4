//! One run directory per run: a launch into a directory that holds a run is refused (exit 6,
//! the directory named) unless `--replace`; a directory another launch is using is refused
//! even with `--replace`. And a bridge that never sends its first heartbeat fails the run
//! (exit 4, naming the bridge) within the health timeout, its whole process group gone.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `aura-supervisor SCENARIO --out OUT EXTRA…` to its end (bounded), with its output.
fn launch(scenario: &Path, out: &Path, extra: &[&str], limit: Duration) -> Output {
    build_services();
    let mut child = Command::new(bin_dir().join("aura-supervisor"))
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("aura-supervisor starts");
    let until = Instant::now() + limit;
    while child.try_wait().expect("try_wait").is_none() {
        if Instant::now() > until {
            let _ = child.kill();
            panic!("the launch did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn pids(out: &Path) -> Vec<u32> {
    let text = std::fs::read_to_string(out.join("processes.csv")).unwrap_or_default();
    read_processes(&text).into_iter().map(|p| p.pid).collect()
}

#[test]
fn a_directory_that_holds_a_run_is_refused_unless_replaced() {
    let tmp = Scratch::new("rundir");
    let scenario = scenario("car_two_routes.toml", &[], &tmp.0);
    let out = tmp.0.join("run");
    let first = launch(&scenario, &out, &[], Duration::from_secs(120));
    assert_eq!(first.status.code(), Some(0), "{}", stderr(&first));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"refused_messages\": 0"), "no message of a healthy run is refused: {summary}");
    let started = pids(&out);
    assert_eq!(started.len(), 5);

    let again = launch(&scenario, &out, &[], Duration::from_secs(30));
    let err = stderr(&again);
    assert_eq!(again.status.code(), Some(6), "{err}");
    assert!(err.contains(&out.display().to_string()) && err.contains("already holds a run"), "{err}");
    assert!(err.contains("--replace"), "says how to replace it: {err}");
    assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), summary, "the earlier run is untouched");
    assert_eq!(pids(&out), started, "no process was started");

    // A stale file of the earlier run must not survive a replacement.
    std::fs::write(out.join("logs/stale.log"), "old").unwrap();
    let replaced = launch(&scenario, &out, &["--replace"], Duration::from_secs(120));
    assert_eq!(replaced.status.code(), Some(0), "{}", stderr(&replaced));
    let now = pids(&out);
    assert_eq!(now.len(), 5, "only the new run's processes: {now:?}");
    assert!(now.iter().all(|p| !started.contains(p)));
    assert!(!out.join("logs/stale.log").exists(), "the earlier run's files were removed first");
    let trajectory = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let cycles = cycles_of(&trajectory);
    assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "one run's cycles, once each");
}

#[test]
fn a_directory_in_use_by_another_launch_is_refused_even_with_replace() {
    let tmp = Scratch::new("locked");
    let long = scenario(
        "car_two_routes.toml",
        &[("iterations = 300", "iterations = 20000"), ("max_cycles =", "max_cycles = 100000")],
        &tmp.0,
    );
    let out = tmp.0.join("run");
    let mut run = Run::start(&long, &out);
    run.wait_for_log("replanner", "cycle=2}", Duration::from_secs(60));
    let before = pids(&out);
    let second = launch(&long, &out, &["--replace"], Duration::from_secs(30));
    let err = stderr(&second);
    assert_eq!(second.status.code(), Some(6), "{err}");
    assert!(err.contains(&out.display().to_string()) && err.contains("locked by another launch"), "{err}");
    assert_eq!(pids(&out), before, "nothing of the second launch in the directory");
    assert!(out.join("scenario.toml").exists() && out.join("trajectory.csv").exists(), "the first run's files stay");
    assert!(run.status.is_none() && alive(run.pid()), "the first run goes on");
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGTERM).unwrap();
    assert_eq!(run.wait(Duration::from_secs(30)).code(), Some(130), "{}", run.stderr());
}

/// Pids of the processes whose process group is `pgid`.
fn group_members(pgid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else { continue };
        let Some((_, rest)) = stat.rsplit_once(')') else { continue };
        let f: Vec<&str> = rest.split_whitespace().collect();
        // Fields 3 (state) and 5 (pgrp) of /proc/PID/stat.
        if f.first() != Some(&"Z") && f.get(2).and_then(|g| g.parse::<u32>().ok()) == Some(pgid) {
            out.push(pid);
        }
    }
    out
}

#[test]
fn a_bridge_that_never_sends_a_heartbeat_fails_the_run_and_its_children_go_with_it() {
    let tmp = Scratch::new("silent");
    // The bridge forks a child of its own and never speaks the bus.
    let scenario =
        scenario("car_two_routes.toml", &[("bridge =", "bridge = [\"sh\", \"-c\", \"sleep 60 & sleep 60\"]")], &tmp.0);
    let mut f = std::fs::OpenOptions::new().append(true).open(&scenario).unwrap();
    writeln!(f, "\n[supervision]\nmax_restarts = 1\nbackoff_ms = 50\nhealth_timeout_s = 2.0\nstop_timeout_s = 1.0")
        .unwrap();
    drop(f);
    let t = Instant::now();
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    // Both sleeps exist while it runs.
    let until = Instant::now() + Duration::from_secs(20);
    let bridge = loop {
        if let Some(b) = run.pid_of("bridge").filter(|&b| group_members(b).len() >= 2) {
            break b;
        }
        assert!(Instant::now() < until, "the bridge never forked: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(10));
    };
    let status = run.wait(Duration::from_secs(30));
    let took = t.elapsed();
    let err = run.stderr();
    assert_eq!(status.code(), Some(4), "{err}");
    assert!(err.contains("bridge sent no heartbeat within 2 s of its start"), "{err}");
    assert!(took < Duration::from_secs(12), "ended {took:?} after the launch");
    assert!(
        group_members(bridge).is_empty(),
        "the bridge's own children outlived the run: {:?}",
        group_members(bridge)
    );
    for (module, pid, _, _) in run.processes() {
        assert!(!alive(pid), "{module} ({pid}) still running");
    }
    assert!(shm_files(&run.prefix().expect("prefix")).is_empty());
    let summary = run.file("summary.json");
    assert!(summary.contains("\"exit_code\": 4"), "{summary}");
}
