//! `replan.reserve_mib`: the replanner process takes its heap at start and keeps it, so its
//! resident memory is the reserve from the start of the run to its end (what makes a
//! soak's RSS flat, deploy/soak.sh), and the run is otherwise the same.
use aura_tests::*;
use std::time::Duration;

const RESERVE_MIB: u64 = 256;

struct Sampled {
    /// The replanner's resident KiB, every 20 ms once `after` is in its log.
    rss_kib: Vec<u64>,
    code: Option<i32>,
    stderr: String,
    replanner_log: String,
    trajectory: String,
}

/// Runs the test-sized car scenario with `edits`, sampling the replanner's RSS.
fn replanner_rss(tag: &str, edits: &[(&str, &str)], after: &str) -> Sampled {
    let tmp = Scratch::new(tag);
    let path = scenario("car_two_routes.toml", edits, &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let log = run.out.join("logs/replanner.log");
    let mut samples = Vec::new();
    let until = std::time::Instant::now() + Duration::from_secs(240);
    let code = loop {
        if let Some(pid) = run.pid_of("replanner") {
            let logged = std::fs::read_to_string(&log).unwrap_or_default().contains(after);
            let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
            let rss = status
                .lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok());
            if let (true, Some(kib)) = (logged, rss) {
                samples.push(kib);
            }
        }
        if run.status.is_some() || !alive(run.pid()) {
            break run.wait(Duration::from_secs(5)).code();
        }
        assert!(std::time::Instant::now() < until, "the run did not end: {}", run.stderr());
        std::thread::sleep(Duration::from_millis(20));
    };
    let trajectory = if code == Some(0) { run.file("trajectory.csv") } else { String::new() };
    Sampled { rss_kib: samples, code, stderr: run.stderr(), replanner_log: run.file("logs/replanner.log"), trajectory }
}

#[test]
fn a_reserved_heap_stays_resident_for_the_whole_run() {
    let reserve = format!("restart_seconds = 2.0\nreserve_mib = {RESERVE_MIB}");
    let with = replanner_rss("heap_reserve", &[("restart_seconds", &reserve)], "heap reserved");
    assert_eq!(with.code, Some(0), "{}", with.stderr);
    assert!(!with.replanner_log.contains("outgrew"), "the test tree fits in the reserve:\n{}", with.replanner_log);
    assert!(with.rss_kib.len() >= 5, "too few samples of a running replanner: {:?}", with.rss_kib);
    let least = *with.rss_kib.iter().min().unwrap();
    assert!(least >= RESERVE_MIB * 1024 * 95 / 100, "resident {least} KiB, below the {RESERVE_MIB} MiB reserve");

    // The same run without a reserve stays well below it: the residency is the reserve's.
    let without = replanner_rss("heap_no_reserve", &[], "plan set ready");
    assert_eq!(without.code, Some(0), "{}", without.stderr);
    let most = *without.rss_kib.iter().max().expect("samples of a running replanner");
    assert!(most < RESERVE_MIB * 1024 / 2, "without a reserve the replanner peaked at {most} KiB");
    // Where memory comes from changes nothing else: lockstep runs repeat byte for byte.
    assert_eq!(with.trajectory, without.trajectory, "the reserve changed the run");
}
