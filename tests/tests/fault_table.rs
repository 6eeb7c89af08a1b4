//! The fault table of docs/runtime.md: SIGKILL, at a seeded cycle, of each of bridge,
//! executor, replanner, optimiser, synchroniser and supervisor, in lockstep and in realtime
//! (12 cases, one test each, named `<module>_killed_in_<clock>`).
//!
//! Stated outcome of each case (from `supervisor::Supervisor::children`: only the replanner
//! and the optimiser may be restarted, up to `supervision.max_restarts`, here 1):
//! - replanner, optimiser: restarted once, the run reaches the goal, exit 0;
//! - bridge, executor, synchroniser: a clean stop, exit 4 ("a service failed: MODULE exited
//!   (signal: 9 (SIGKILL)) and may not be restarted"), summary.json written by the supervisor;
//! - supervisor: no exit code (it dies of the signal); every module ends by itself (parent-death
//!   signal) within a few seconds, `aura-supervisor --rebuild DIR` writes summary.json from the
//!   rows on disk.
//!
//! Checked for every case: that outcome; trajectory.csv holds cycles 1..n, contiguous, with
//! n ≥ N where N is the number of rows that were on disk when the kill was sent (the kill
//! lands in cycle N + 1 or later: nothing up to the fault is lost); in lockstep those rows equal,
//! byte for byte, the first rows of the same scenario's uninterrupted run; after the run every
//! process of processes.csv is gone; and after the next launch (the uninterrupted lockstep
//! run, in a fresh directory) no /dev/shm file with the killed group's prefix, no group root
//! and no process carrying the group's run id (`AURA_RUN_ID`) is left.
//!
//! Also `<module>_stopped_and_continued_in_lockstep`: SIGSTOP, 100 ms, SIGCONT of each process
//! changes nothing (exit 0, no restart, the uninterrupted run's trajectory byte for byte).
//!
//! "At a random cycle": N = 2 + splitmix64(SEED ^ case index) mod 5, that is 2..=6, fixed per
//! case and printed (`--nocapture`); the kill is sent a seeded 0..30 ms (lockstep) or 0..100 ms
//! (realtime, one cycle) after cycle N's row appeared, so it lands at different points of a
//! cycle.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::Write;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const SEED: u64 = 0x0fa1_7ab1_e000_0014;

/// Short supervision times, so that a hang fails within seconds, and one restart.
const SUPERVISION: &str =
    "\n[supervision]\nmax_restarts = 1\nbackoff_ms = 50\nhealth_timeout_s = 5.0\nstop_timeout_s = 1.0\n";

#[derive(Clone, Copy, Debug, PartialEq)]
enum Clock {
    Lockstep,
    Realtime,
}

#[derive(Debug, PartialEq)]
enum Expect {
    /// Restarted once, goal reached, exit 0.
    Restarted,
    /// A clean stop with this exit code (a service that may not be restarted).
    Stop(i32),
    /// The supervisor itself: killed by the signal, the modules end by themselves.
    SupervisorDied,
}

const MODULES: [&str; 6] = ["bridge", "executor", "replanner", "optimiser", "synchroniser", "supervisor"];

fn expected(module: &str) -> Expect {
    match module {
        "replanner" | "optimiser" => Expect::Restarted,
        "supervisor" => Expect::SupervisorDied,
        _ => Expect::Stop(4),
    }
}

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn draw(module: &str, clock: Clock) -> u64 {
    let m = MODULES.iter().position(|&x| x == module).expect("a module") as u64;
    let index = m * 2 + (clock == Clock::Realtime) as u64;
    splitmix64(SEED ^ index)
}

/// The seeded kill cycle of a case: 2..=6.
fn kill_cycle(module: &str, clock: Clock) -> u64 {
    2 + draw(module, clock) % 5
}

/// The seeded point in the next cycle at which the kill is sent, after cycle N's row is on
/// disk: 0..30 ms in lockstep (a cycle takes about 35 ms in the debug build), 0..100 ms in
/// realtime (one cycle).
fn kill_delay(module: &str, clock: Clock) -> Duration {
    let span = if clock == Clock::Lockstep { 30 } else { 100 };
    Duration::from_millis((draw(module, clock) >> 32) % span)
}

/// The case's scenario (with [`SUPERVISION`] appended).
fn scenario_for(clock: Clock, dir: &Path) -> PathBuf {
    let path = match clock {
        Clock::Lockstep => scenario("car_two_routes.toml", &[], dir),
        // One cycle per 0.1 s of wall time, 0.5 s of offline planning.
        Clock::Realtime => scenario("car_realtime_bench.toml", &[], dir),
    };
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).expect("scenario");
    f.write_all(SUPERVISION.as_bytes()).expect("append");
    path
}

fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("trajectory.csv")).map(|t| cycles_of(&t).len()).unwrap_or(0)
}

/// The last cycle the synchroniser's log says it started (`cycle started cycle=K`): it
/// publishes cycle K − 1's record before it starts cycle K.
fn last_started(dir: &Path) -> u64 {
    let log = std::fs::read_to_string(dir.join("logs/synchroniser.log")).unwrap_or_default();
    log.lines()
        .filter_map(|l| l.split("cycle started cycle=").nth(1))
        .filter_map(|t| t.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok())
        .max()
        .unwrap_or(0)
}

/// Live processes of this user whose environment carries `AURA_RUN_ID=id`.
fn processes_of_run(id: &str) -> Vec<u32> {
    let needle = format!("AURA_RUN_ID={id}");
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(env) = std::fs::read(e.path().join("environ")) else { continue };
        if env.split(|&b| b == 0).any(|v| v == needle.as_bytes()) && alive(pid) {
            out.push(pid);
        }
    }
    out
}

/// The value of `flag` in the first child's arguments (processes.csv).
fn child_arg(run: &Run, flag: &str) -> String {
    let p = run.processes();
    let args = shell_words(&p.first().unwrap_or_else(|| panic!("no process started: {}", run.stderr())).3);
    let i = args.iter().position(|a| a == flag).unwrap_or_else(|| panic!("no {flag} in {args:?}"));
    args[i + 1].clone()
}

fn case(module: &str, clock: Clock) {
    let name = format!("{module} killed in {clock:?}");
    let expect = expected(module);
    let (n_kill, delay) = (kill_cycle(module, clock), kill_delay(module, clock));
    eprintln!("[{name}] SIGKILL {delay:?} after {n_kill} cycles are on disk; expected: {expect:?}");
    let tmp = Scratch::new(&format!("fault-{module}-{clock:?}"));
    let path = scenario_for(clock, &tmp.0);
    let out = tmp.0.join("run");
    let mut run = Run::start(&path, &out);

    // Wait for cycle N on disk, then kill.
    let until = Instant::now() + Duration::from_secs(60);
    while rows(&out) < n_kill as usize {
        assert!(alive(run.pid()), "[{name}] the run ended before cycle {n_kill}: {}", run.stderr());
        assert!(Instant::now() < until, "[{name}] no {n_kill} cycles on disk within 60 s: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(delay);
    let victim = if module == "supervisor" {
        run.pid()
    } else {
        run.pid_of(module).unwrap_or_else(|| panic!("[{name}] {module} not in processes.csv"))
    };
    kill(Pid::from_raw(victim as i32), Signal::SIGKILL).unwrap_or_else(|e| panic!("[{name}] kill: {e}"));
    let prefix = run.prefix().unwrap_or_else(|| panic!("[{name}] no prefix"));
    let root = child_arg(&run, "--root");
    let run_id = root.trim_end_matches('/').rsplit("aura-iox-").next().expect("run id").to_string();

    // The outcome.
    let status = run.wait(Duration::from_secs(90));
    let err = run.stderr();
    let procs = run.processes();
    match expect {
        Expect::Restarted => {
            assert_eq!(status.code(), Some(0), "[{name}] expected the goal (exit 0), got {status}: {err}");
            let summary = run.file("summary.json");
            assert!(summary.contains("\"reached_goal\": true"), "[{name}] {summary}");
            assert!(summary.contains("\"exit_code\": 0"), "[{name}] {summary}");
            assert!(summary.contains(&format!("\"{module}\": 1")), "[{name}] one restart of the {module}: {summary}");
            let starts = procs.iter().filter(|p| p.0 == module).count();
            assert_eq!(starts, 2, "[{name}] {module} started twice: {procs:?}");
            assert_eq!(procs.len(), 6, "[{name}] only the {module} restarted: {procs:?}");
        }
        Expect::Stop(code) => {
            assert_eq!(status.code(), Some(code), "[{name}] expected exit {code}, got {status}: {err}");
            let why = format!("a service failed: {module} exited (signal: 9 (SIGKILL)) and may not be restarted");
            assert!(err.contains(&why), "[{name}] the reason, naming the {module}: {err}");
            let summary = run.file("summary.json");
            assert!(summary.contains(&format!("\"exit_code\": {code}")), "[{name}] {summary}");
            assert!(summary.contains(&why), "[{name}] {summary}");
            assert!(summary.contains("\"reached_goal\": false"), "[{name}] {summary}");
            assert!(summary.contains(&format!("\"cycles\": {},", rows(&out))), "[{name}] {summary}");
            assert_eq!(procs.len(), 5, "[{name}] nothing restarted: {procs:?}");
        }
        Expect::SupervisorDied => {
            assert_eq!(status.signal(), Some(9), "[{name}] the supervisor died of the SIGKILL: {status}");
            // Every module ends by itself (parent-death signal), within a few seconds.
            let until = Instant::now() + Duration::from_secs(5);
            while procs.iter().any(|p| alive(p.1)) {
                let left: Vec<_> = procs.iter().filter(|p| alive(p.1)).map(|p| (&p.0, p.1)).collect();
                assert!(Instant::now() < until, "[{name}] modules outlived their supervisor by 5 s: {left:?}");
                std::thread::sleep(Duration::from_millis(10));
            }
            assert!(!out.join("summary.json").exists(), "[{name}] a summary from a supervisor killed outright?");
        }
    }
    for (m, pid, _, _) in &procs {
        assert!(!alive(*pid), "[{name}] {m} ({pid}) still running after the run");
    }

    // The trajectory on disk: cycles 1..n, nothing lost up to the fault.
    let trajectory = run.file("trajectory.csv");
    let cycles = cycles_of(&trajectory);
    let n = cycles.len() as u64;
    assert_eq!(cycles, (1..=n).collect::<Vec<_>>(), "[{name}] trajectory.csv not contiguous from 1");
    assert!(n >= n_kill, "[{name}] {n} cycles on disk, {n_kill} were there when the kill was sent");
    assert!(trajectory.ends_with('\n'), "[{name}] the last row is cut short");
    let (header, rows) = csv_table(&trajectory);
    assert!(rows.iter().all(|f| f.len() == header.len()), "[{name}] a row is not whole");
    if expect != Expect::SupervisorDied {
        // The supervisor lived: every record the synchroniser published reached the disk.
        let started = last_started(&out);
        assert!(n + 1 >= started, "[{name}] {n} cycles on disk, the synchroniser had started cycle {started}");
    }
    eprintln!("[{name}] {status}; {n} cycles on disk");

    if expect == Expect::SupervisorDied {
        let rebuilt = Command::new(bin_dir().join("aura-supervisor"))
            .arg("--rebuild")
            .arg(&out)
            .output()
            .expect("aura-supervisor --rebuild runs");
        assert!(rebuilt.status.success(), "[{name}] rebuild: {}", String::from_utf8_lossy(&rebuilt.stderr));
        let summary = run.file("summary.json");
        assert!(summary.contains("\"outcome\": \"supervisor died (rebuilt from disk)\""), "[{name}] {summary}");
        assert!(summary.contains(&format!("\"cycles\": {n},")), "[{name}] {summary}");
    }

    // The next launch: the uninterrupted lockstep run, in a fresh directory.
    eprintln!("[{name}] before the next launch: {} /dev/shm files of the group", shm_files(&prefix).len());
    let next_dir = Scratch::new(&format!("fault-next-{module}-{clock:?}"));
    let next_path = scenario_for(Clock::Lockstep, &next_dir.0);
    let mut next = Run::start(&next_path, &next_dir.0.join("run"));
    let next_status = next.wait(Duration::from_secs(90));
    assert_eq!(next_status.code(), Some(0), "[{name}] the next launch: {}", next.stderr());
    if clock == Clock::Lockstep {
        // The rows on disk are the uninterrupted run's, byte for byte (the first N of them
        // where a restart changed what came after).
        let complete = next.file("trajectory.csv");
        let same = if expect == Expect::Restarted { n_kill as usize + 1 } else { n as usize + 1 };
        let lines: Vec<&str> = trajectory.lines().take(same).collect();
        let reference: Vec<&str> = complete.lines().take(same).collect();
        assert_eq!(lines, reference, "[{name}] the rows up to the fault differ from the uninterrupted run");
    }
    let files = shm_files(&prefix);
    assert!(files.is_empty(), "[{name}] /dev/shm files of the killed group after the next launch: {files:?}");
    assert!(!Path::new(&root).exists(), "[{name}] the killed group's root {root} is left after the next launch");
    let left = processes_of_run(&run_id);
    assert!(left.is_empty(), "[{name}] processes of the killed group after the next launch: {left:?}");
    for (m, pid, _, _) in &procs {
        assert!(!alive(*pid), "[{name}] {m} ({pid}) alive after the next launch");
    }
}

macro_rules! cases {
    ($($test:ident: $module:literal, $clock:ident;)*) => {
        $(
            #[test]
            fn $test() {
                case($module, Clock::$clock);
            }
        )*
    };
}

cases! {
    bridge_killed_in_lockstep: "bridge", Lockstep;
    bridge_killed_in_realtime: "bridge", Realtime;
    executor_killed_in_lockstep: "executor", Lockstep;
    executor_killed_in_realtime: "executor", Realtime;
    replanner_killed_in_lockstep: "replanner", Lockstep;
    replanner_killed_in_realtime: "replanner", Realtime;
    optimiser_killed_in_lockstep: "optimiser", Lockstep;
    optimiser_killed_in_realtime: "optimiser", Realtime;
    synchroniser_killed_in_lockstep: "synchroniser", Lockstep;
    synchroniser_killed_in_realtime: "synchroniser", Realtime;
    supervisor_killed_in_lockstep: "supervisor", Lockstep;
    supervisor_killed_in_realtime: "supervisor", Realtime;
}

#[test]
fn the_kill_cycles_are_fixed_and_within_2_to_6() {
    for m in MODULES {
        for c in [Clock::Lockstep, Clock::Realtime] {
            let k = kill_cycle(m, c);
            assert!((2..=6).contains(&k), "{m} {c:?}: {k}");
            assert_eq!(k, kill_cycle(m, c));
        }
    }
}

/// The uninterrupted lockstep run's trajectory.csv (computed once).
fn reference_trajectory() -> &'static str {
    static REFERENCE: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    REFERENCE.get_or_init(|| {
        let tmp = Scratch::new("fault-reference");
        let path = scenario_for(Clock::Lockstep, &tmp.0);
        let mut run = Run::start(&path, &tmp.0.join("run"));
        assert_eq!(run.wait(Duration::from_secs(90)).code(), Some(0), "the reference run: {}", run.stderr());
        run.file("trajectory.csv")
    })
}

/// SIGSTOP, 100 ms, SIGCONT of one process in lockstep (job control, a debugger): nothing
/// changes. (Linux makes a continued process's epoll_wait fail with EINTR even without a
/// handler; the node loop took that for SIGINT/SIGTERM, so a Ctrl-Z and `fg` of the
/// supervisor ended the run with exit 130, and of a module ended that module.)
fn stop_and_continue(module: &str) {
    let name = format!("{module} stopped and continued in Lockstep");
    let n_stop = kill_cycle(module, Clock::Lockstep);
    let reference = reference_trajectory();
    let tmp = Scratch::new(&format!("fault-stop-{module}"));
    let path = scenario_for(Clock::Lockstep, &tmp.0);
    let out = tmp.0.join("run");
    let mut run = Run::start(&path, &out);
    let until = Instant::now() + Duration::from_secs(60);
    while rows(&out) < n_stop as usize {
        assert!(alive(run.pid()), "[{name}] the run ended before cycle {n_stop}: {}", run.stderr());
        assert!(Instant::now() < until, "[{name}] no {n_stop} cycles on disk within 60 s: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(1));
    }
    let pid = if module == "supervisor" { run.pid() } else { run.pid_of(module).expect("started") };
    kill(Pid::from_raw(pid as i32), Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    kill(Pid::from_raw(pid as i32), Signal::SIGCONT).unwrap();
    let status = run.wait(Duration::from_secs(90));
    assert_eq!(status.code(), Some(0), "[{name}] expected the goal (exit 0), got {status}: {}", run.stderr());
    assert_eq!(run.processes().len(), 5, "[{name}] nothing restarted: {:?}", run.processes());
    assert_eq!(run.file("trajectory.csv"), reference, "[{name}] the trajectory differs from the uninterrupted run");
}

macro_rules! stop_cases {
    ($($test:ident: $module:literal;)*) => {
        $(
            #[test]
            fn $test() {
                stop_and_continue($module);
            }
        )*
    };
}

stop_cases! {
    bridge_stopped_and_continued_in_lockstep: "bridge";
    executor_stopped_and_continued_in_lockstep: "executor";
    replanner_stopped_and_continued_in_lockstep: "replanner";
    optimiser_stopped_and_continued_in_lockstep: "optimiser";
    synchroniser_stopped_and_continued_in_lockstep: "synchroniser";
    supervisor_stopped_and_continued_in_lockstep: "supervisor";
}
