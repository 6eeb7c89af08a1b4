//! Liveness under long work: a module that plans or optimises for longer than the health
//! timeout keeps sending heartbeats (it is not killed as hung), and SIGTERM or the
//! supervisor's death (SIGKILL, seen through the parent-death signal) ends it at once, in
//! the middle of that work.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::Write;
use std::time::{Duration, Instant};

/// A stop must end a module within 100 ms (docs/runtime.md); the test allows ten times
/// that for a loaded machine, far below the minutes the work itself would take.
const PROMPT: Duration = Duration::from_secs(1);

/// Ten minutes of offline planning in realtime: only cancellation can end it sooner.
/// (The wall limit holds every offline round, as a scenario must.)
const LONG_PLAN: &[(&str, &str)] = &[
    ("clock =", "clock = \"realtime\""),
    ("time_scale =", "time_scale = 1.0"),
    ("seconds = 5.0", "seconds = 600.0"),
    ("max_wall_s", "max_wall_s = 3000.0"),
];

fn long_work_scenario(tmp: &Scratch, edits: &[(&str, &str)]) -> std::path::PathBuf {
    let path = scenario("car_two_routes.toml", edits, &tmp.0);
    let mut f = std::fs::OpenOptions::new().append(true).open(&path).unwrap();
    writeln!(f, "\n[supervision]\nmax_restarts = 0\nbackoff_ms = 100\nhealth_timeout_s = 1.0\nstop_timeout_s = 5.0")
        .unwrap();
    // Few children per target, so that the scenario's bound on optimiser work per cycle
    // admits a long descent.
    writeln!(f, "\n[limits]\nmax_path = 512\nmax_children = 8\nmax_tree_edges = 40000").unwrap();
    path
}

/// How long `pid` takes to end after `signal` (panics past `limit`).
fn ends_after(pid: u32, signal: Option<Signal>, limit: Duration) -> Duration {
    let t = Instant::now();
    if let Some(s) = signal {
        kill(Pid::from_raw(pid as i32), s).unwrap();
    }
    while alive(pid) {
        assert!(t.elapsed() < limit, "pid {pid} still running {:?} after {signal:?}", t.elapsed());
        std::thread::sleep(Duration::from_millis(1));
    }
    t.elapsed()
}

#[test]
fn a_long_plan_keeps_its_heartbeats_and_sigterm_ends_it_at_once() {
    let tmp = Scratch::new("liveness-plan");
    let path = long_work_scenario(&tmp, LONG_PLAN);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "offline phase", Duration::from_secs(60));
    let planner = run.pid_of("replanner").expect("started");
    // Three health timeouts of planning: heartbeats must have kept it alive.
    std::thread::sleep(Duration::from_secs(3));
    assert!(alive(planner), "the planning replanner was killed: {}", run.stderr());
    assert_eq!(run.processes().iter().filter(|p| p.0 == "replanner").count(), 1, "restarted: {}", run.stderr());
    let took = ends_after(planner, Some(Signal::SIGTERM), PROMPT);
    eprintln!("replanner ended {took:?} after SIGTERM, mid-plan");
    // It may not be restarted: the run ends as a failed service, and cleanly.
    let status = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(4), "{}", run.stderr());
    for (module, pid, _, _) in run.processes() {
        assert!(!alive(pid), "{module} ({pid}) still running");
    }
}

#[test]
fn the_supervisors_death_ends_a_planning_replanner_at_once() {
    let tmp = Scratch::new("liveness-pdeath");
    let path = long_work_scenario(&tmp, LONG_PLAN);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "offline phase", Duration::from_secs(60));
    std::thread::sleep(Duration::from_millis(500));
    let modules = run.processes();
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGKILL).unwrap();
    let _ = run.wait(Duration::from_secs(10));
    for (module, pid, _, _) in modules {
        let took = ends_after(pid, None, PROMPT);
        eprintln!("{module} ended {took:?} after the supervisor's SIGKILL");
    }
}

#[test]
fn a_long_optimisation_keeps_its_heartbeats_and_sigterm_ends_it_at_once() {
    let tmp = Scratch::new("liveness-optimise");
    // A short offline plan, then a descent of about a minute from cycle 1 (256 samples ×
    // up to 8 children × 48 000 Adam steps).
    let path = long_work_scenario(
        &tmp,
        &[
            ("iterations = 20000", "iterations = 5000"),
            ("samples = 32", "samples = 256"),
            ("steps = 25", "steps = 48000"),
        ],
    );
    let mut run = Run::start(&path, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "cycle started cycle=1 ", Duration::from_secs(120));
    let optimiser = run.pid_of("optimiser").expect("started");
    std::thread::sleep(Duration::from_secs(3));
    assert!(alive(optimiser), "the optimising optimiser was killed: {}", run.stderr());
    assert_eq!(run.processes().iter().filter(|p| p.0 == "optimiser").count(), 1, "restarted: {}", run.stderr());
    let took = ends_after(optimiser, Some(Signal::SIGTERM), PROMPT);
    eprintln!("optimiser ended {took:?} after SIGTERM, mid-descent");
    let status = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(4), "{}", run.stderr());
}
