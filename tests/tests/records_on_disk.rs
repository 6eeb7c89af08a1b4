//! Records on disk as they happen: a supervisor SIGKILLed mid-run (lockstep and realtime)
//! leaves every cycle it had taken in trajectory.csv (cycles 1…n, the same bytes as an
//! uninterrupted run of the same seed), its modules stop by themselves, `aura trace
//! --rebuild` gives the run a summary with those n cycles, and the next launch removes what
//! the killed group left.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// The `aura` tool (for `aura trace --rebuild`), built beside the services.
fn aura() -> std::path::PathBuf {
    aura_tool()
}

fn data_rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("trajectory.csv")).map(|t| cycles_of(&t).len()).unwrap_or(0)
}

/// The highest cycle number in the synchroniser's log (the cycle in progress).
fn last_logged_cycle(dir: &Path) -> u64 {
    let log = std::fs::read_to_string(dir.join("logs/synchroniser.log")).unwrap_or_default();
    log.split("cycle=")
        .skip(1)
        .filter_map(|t| t.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok())
        .max()
        .unwrap_or(0)
}

#[test]
fn a_supervisor_killed_outright_leaves_its_cycles_on_disk_and_the_run_can_be_rebuilt() {
    let tmp = Scratch::new("records");
    // Slower cycles (more replanning per cycle), so that the kill lands mid-run.
    let scenario = scenario("car_two_routes.toml", &[("iterations = 300", "iterations = 3000")], &tmp.0);
    let out = tmp.0.join("killed");
    let mut run = Run::start(&scenario, &out);
    // (A supervisor that ended early ends the wait too.)
    poll_until(Duration::from_secs(120), || data_rows(&out) >= 3 || !alive(run.pid()));
    assert!(data_rows(&out) >= 3 && alive(run.pid()), "no 3 cycles on disk mid-run: {}", run.stderr());
    let procs = run.processes();
    assert_eq!(procs.len(), 5, "{procs:?}");
    let prefix = run.prefix().expect("prefix");
    let root = procs[0].3.split("--root ").nth(1).expect("--root").trim().to_string();
    assert!(Path::new(&root).exists(), "the group's root, while it runs");
    // Freeze the synchroniser, so the cycles it recorded are known (it had started cycle
    // `logged`, so it recorded at least `logged - 1`), wait until the supervisor has written
    // those, then kill the supervisor outright.
    let sync = run.pid_of("synchroniser").expect("synchroniser");
    kill(Pid::from_raw(sync as i32), Signal::SIGSTOP).unwrap();
    assert!(poll_until(Duration::from_secs(10), || stopped(sync)), "the synchroniser did not stop");
    let logged = last_logged_cycle(&out);
    assert!(
        poll_until(Duration::from_secs(10), || data_rows(&out) as u64 + 1 >= logged),
        "the supervisor never wrote the {} cycles recorded: {} on disk",
        logged.saturating_sub(1),
        data_rows(&out)
    );
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGKILL).unwrap();
    run.wait(Duration::from_secs(10));
    kill(Pid::from_raw(sync as i32), Signal::SIGCONT).unwrap();
    // Every module stops by itself (parent-death signal).
    let gone = poll_until(Duration::from_secs(30), || procs.iter().all(|p| !alive(p.1)));
    assert!(gone, "modules outlived their supervisor: {procs:?}");
    assert!(!out.join("summary.json").exists(), "the supervisor never got to write a summary");

    // On disk: cycles 1…n, n the cycles the synchroniser recorded (it had started cycle
    // `logged`, so it recorded `logged - 1` or, frozen between the record and the next
    // cycle's start, `logged`).
    let trajectory = run.file("trajectory.csv");
    let cycles = cycles_of(&trajectory);
    let n = cycles.len() as u64;
    assert_eq!(cycles, (1..=n).collect::<Vec<_>>(), "contiguous from 1");
    assert!(n >= 3 && (n == logged || n + 1 == logged), "{n} cycles on disk, synchroniser at cycle {logged}");
    let cycles_csv = run.file("cycles.csv");
    assert!(cycles_csv.lines().count() > 3 * n as usize, "reports on disk too");

    // The rebuilt summary counts exactly those cycles.
    let rebuilt = Command::new(aura()).arg("trace").arg("--rebuild").arg(&out).output().expect("aura trace runs");
    let say = format!("{}{}", String::from_utf8_lossy(&rebuilt.stdout), String::from_utf8_lossy(&rebuilt.stderr));
    assert!(rebuilt.status.success(), "{say}");
    assert!(say.contains("hop:command"), "then the trace: {say}");
    let summary = run.file("summary.json");
    assert!(summary.contains("\"outcome\": \"supervisor died (rebuilt from disk)\""), "{summary}");
    assert!(summary.contains(&format!("\"cycles\": {n},")), "{summary}");
    assert!(out.join("picture.svg").exists());

    // The same scenario to the end (the next launch): the same seed gives the same first n
    // rows, byte for byte; and the killed group's files are gone. (Whether they were still
    // there just before is not asked: any launch of this user's sweeps them, and other
    // tests launch in parallel.)
    let mut full = Run::start(&scenario, &tmp.0.join("full"));
    assert_eq!(full.wait(Duration::from_secs(120)).code(), Some(0), "{}", full.stderr());
    let complete = full.file("trajectory.csv");
    let k = trajectory.lines().count();
    assert!(complete.lines().count() > k, "the full run is longer");
    assert_eq!(trajectory.lines().collect::<Vec<_>>(), complete.lines().take(k).collect::<Vec<_>>());
    assert!(shm_files(&prefix).is_empty(), "{:?}", shm_files(&prefix));
    assert!(!Path::new(&root).exists(), "{root} left");
    for (module, pid, _, _) in &procs {
        assert!(!alive(*pid), "{module} ({pid}) still running");
    }
}

/// SIGKILL to the supervisor with no freeze, the kill landing wherever the group is.
fn killed_while_cycles_run(base: &str, edits: &[(&str, &str)]) {
    let tmp = Scratch::new("records-live");
    let scenario = scenario(base, edits, &tmp.0);
    let out = tmp.0.join("killed");
    let mut run = Run::start(&scenario, &out);
    poll_until(Duration::from_secs(120), || data_rows(&out) >= 3 || !alive(run.pid()));
    assert!(data_rows(&out) >= 3 && alive(run.pid()), "no 3 cycles on disk mid-run: {}", run.stderr());
    kill(Pid::from_raw(run.pid() as i32), Signal::SIGKILL).unwrap();
    run.wait(Duration::from_secs(10));
    let procs = run.processes();
    let gone = poll_until(Duration::from_secs(30), || procs.iter().all(|p| !alive(p.1)));
    assert!(gone, "modules outlived their supervisor: {procs:?}");
    // The synchroniser went on until its parent-death signal: it may have recorded a cycle
    // or two the dead supervisor never took, never fewer than were on disk.
    let logged = last_logged_cycle(&out);
    let cycles = cycles_of(&run.file("trajectory.csv"));
    let n = cycles.len() as u64;
    assert_eq!(cycles, (1..=n).collect::<Vec<_>>(), "contiguous from 1");
    assert!(n >= 3 && n <= logged && n + 3 >= logged, "{n} cycles on disk, synchroniser at cycle {logged}");
    let rebuilt = Command::new(aura()).arg("trace").arg("--rebuild").arg(&out).output().expect("aura trace runs");
    assert!(rebuilt.status.success(), "{}", String::from_utf8_lossy(&rebuilt.stderr));
    let summary = run.file("summary.json");
    assert!(summary.contains(&format!("\"cycles\": {n},")), "{summary}");
    // Every row of cycles.csv is whole after the rebuild (`aura trace` read it).
    let csv = run.file("cycles.csv");
    let (header, rows) = csv_table(&csv);
    assert!(csv.ends_with('\n') && rows.iter().all(|f| f.len() == header.len()));
}

#[test]
fn a_supervisor_killed_while_lockstep_cycles_run_leaves_whole_rows_from_cycle_1() {
    killed_while_cycles_run("car_two_routes.toml", &[("iterations = 300", "iterations = 3000")]);
}

#[test]
fn a_supervisor_killed_while_realtime_cycles_run_leaves_whole_rows_from_cycle_1() {
    killed_while_cycles_run("car_realtime_bench.toml", &[("max_cycles =", "max_cycles = 100000")]);
}
