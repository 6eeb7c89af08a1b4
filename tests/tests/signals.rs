//! Signals and resources: SIGHUP or SIGTERM at any moment of a launch, its first
//! milliseconds included, ends it as an interruption (130) with a summary and nothing left
//! in /dev/shm or the group roots; a module hung up ends cleanly; a child's death by SIGBUS
//! is named with its likely cause; a helper the bridge started in its own session is ended
//! with the group.
use aura_tests::*;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A run that lasts: a large replanning budget per cycle, no cycle limit in reach.
const LONG: &[(&str, &str)] = &[("iterations = 300", "iterations = 20000"), ("max_cycles =", "max_cycles = 100000")];

/// When to send the signal, counted from the start of the process.
#[derive(Debug, Clone, Copy)]
enum When {
    /// While the termination signals are blocked and the handler not yet installed.
    Blocked,
    After(Duration),
}

/// Whether `signal` is in the mask named `field` (SigBlk, SigCgt) of /proc/PID/status.
fn in_mask(pid: u32, field: &str, signal: i32) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field).and_then(|v| v.strip_prefix(':')))
        .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        .is_some_and(|m| m & (1 << (signal - 1)) != 0)
}

/// Starts `program args` in `dir` with the default action for every termination signal
/// (whatever this test runner inherited), stderr to `dir/stderr`.
fn start(program: &Path, args: &[&str], dir: &Path) -> Child {
    let err = std::fs::File::create(dir.join("stderr")).expect("stderr file");
    let mut cmd = Command::new(program);
    cmd.args(args).current_dir(dir).stdin(Stdio::null()).stdout(Stdio::null()).stderr(err);
    // SAFETY: only async-signal-safe calls between fork and exec.
    #[allow(unsafe_code)]
    unsafe {
        cmd.pre_exec(|| {
            for s in [Signal::SIGHUP, Signal::SIGTERM, Signal::SIGINT] {
                let _ = nix::sys::signal::signal(s, nix::sys::signal::SigHandler::SigDfl);
            }
            Ok(())
        });
    }
    cmd.spawn().expect("starts")
}

fn wait(child: &mut Child, limit: Duration, dir: &Path) -> std::process::ExitStatus {
    let until = Instant::now() + limit;
    loop {
        if let Some(s) = child.try_wait().expect("try_wait") {
            return s;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("no exit within {limit:?}: {}", std::fs::read_to_string(dir.join("stderr")).unwrap_or_default());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The run directory a launch without --out made under `dir/runs`, and its run id.
fn run_dir_of(dir: &Path) -> Option<(PathBuf, String)> {
    let entry = std::fs::read_dir(dir.join("runs")).ok()?.flatten().next()?;
    let name = entry.file_name().to_string_lossy().into_owned();
    let id = name.rsplit_once('-')?.1.to_string();
    Some((entry.path(), id))
}

fn users_dir() -> PathBuf {
    aura_bus::group::users_dir_path()
}

/// Launches car_two_routes (through `aura launch` or the supervisor itself), sends
/// `signal` at `when`, and checks the interruption and that nothing is left behind.
fn interrupt(tag: &str, through_aura: bool, signal: Signal, when: When) {
    build_services();
    let tmp = Scratch::new(tag);
    let path = scenario("car_two_routes.toml", LONG, &tmp.0);
    let path = path.to_string_lossy().into_owned();
    let mut child = if through_aura {
        start(&bin_dir().join("aura"), &["launch", &path], &tmp.0)
    } else {
        start(&bin_dir().join("aura-supervisor"), &[&path], &tmp.0)
    };
    let pid = child.id();
    match when {
        When::Blocked => {
            let until = Instant::now() + Duration::from_secs(20);
            while !in_mask(pid, "SigBlk", signal as i32) && !in_mask(pid, "SigCgt", signal as i32) {
                assert!(Instant::now() < until, "the launch never blocked or caught {signal}");
                std::hint::spin_loop();
            }
        }
        When::After(d) => std::thread::sleep(d),
    }
    kill(Pid::from_raw(pid as i32), signal).expect("signal");
    let status = wait(&mut child, Duration::from_secs(60), &tmp.0);
    let stderr = std::fs::read_to_string(tmp.0.join("stderr")).unwrap_or_default();
    assert_eq!(status.code(), Some(130), "{tag}: {status}\n{stderr}");
    let (run, id) = run_dir_of(&tmp.0).unwrap_or_else(|| panic!("{tag}: no run directory\n{stderr}"));
    let summary = std::fs::read_to_string(run.join("summary.json"))
        .unwrap_or_else(|e| panic!("{tag}: summary.json: {e}\n{stderr}"));
    assert!(summary.contains("interrupted"), "{tag}: {summary}");
    assert!(shm_files(&format!("aura{id}_")).is_empty(), "{tag}: {:?}", shm_files(&format!("aura{id}_")));
    let root = users_dir().join(format!("aura-iox-{id}"));
    assert!(std::fs::symlink_metadata(&root).is_err(), "{tag}: {} left", root.display());
}

#[test]
fn a_hangup_in_the_first_milliseconds_of_a_launch_is_an_interruption_with_a_summary() {
    interrupt("hup-blocked", false, Signal::SIGHUP, When::Blocked);
    interrupt("hup-20ms", false, Signal::SIGHUP, When::After(Duration::from_millis(20)));
    interrupt("hup-aura-blocked", true, Signal::SIGHUP, When::Blocked);
}

#[test]
fn a_sigterm_in_the_first_milliseconds_of_a_launch_is_an_interruption_with_a_summary() {
    interrupt("term-blocked", false, Signal::SIGTERM, When::Blocked);
    interrupt("term-60ms", true, Signal::SIGTERM, When::After(Duration::from_millis(60)));
    interrupt("int-150ms", false, Signal::SIGINT, When::After(Duration::from_millis(150)));
}

#[test]
fn a_hangup_during_the_run_ends_the_group_cleanly() {
    interrupt("hup-running", false, Signal::SIGHUP, When::After(Duration::from_secs(2)));
}

/// A scenario whose bridge is `sh -c SCRIPT` with the built-in bridge's arguments.
fn with_bridge(tmp: &Scratch, script: &str) -> PathBuf {
    let bridge = format!("bridge = [\"sh\", \"-c\", {:?}, \"sh\"]", script);
    scenario("car_two_routes.toml", &[("bridge =", &bridge)], &tmp.0)
}

#[test]
fn a_module_hung_up_ends_cleanly_not_by_the_signal() {
    let tmp = Scratch::new("module-hup");
    let path = scenario("car_two_routes.toml", LONG, &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    assert!(
        poll_until(Duration::from_secs(60), || run.stderr().contains("up module=\"executor\"")),
        "the executor never came up: {}",
        run.stderr()
    );
    let executor = run.pid_of("executor").expect("executor pid");
    kill(Pid::from_raw(executor as i32), Signal::SIGHUP).expect("SIGHUP");
    let status = run.wait(Duration::from_secs(60));
    let stderr = run.stderr();
    assert_eq!(status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("executor exited (exit status: 0)"), "ended its loop, not killed by SIGHUP: {stderr}");
}

#[test]
fn a_child_killed_by_sigbus_is_reported_as_shared_memory_exhaustion() {
    let tmp = Scratch::new("sigbus");
    let path = with_bridge(&tmp, "kill -BUS $$");
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(60));
    let stderr = run.stderr();
    assert_eq!(status.code(), Some(4), "{stderr}");
    let last = stderr.lines().rev().find(|l| l.starts_with("error:")).unwrap_or_default();
    assert!(last.contains("SIGBUS") && last.contains("shared memory") && last.contains("/dev/shm"), "{stderr}");
}

#[test]
fn a_helper_the_bridge_started_in_its_own_session_is_ended_with_the_group() {
    let tmp = Scratch::new("setsid");
    let pidfile = tmp.0.join("helper.pid");
    let script = format!(
        "setsid sh -c 'echo $$ > {}; trap \"\" TERM; exec sleep 300' </dev/null >/dev/null 2>&1 & exec {} \"$@\"",
        pidfile.display(),
        bin_dir().join("aura-sim-bridge").display()
    );
    let path = with_bridge(&tmp, &script);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(120));
    let text = std::fs::read_to_string(&pidfile).unwrap_or_else(|e| panic!("helper.pid: {e}\n{}", run.stderr()));
    let helper: u32 = text.trim().parse().expect("a pid");
    assert_eq!(status.code(), Some(0), "{}", run.stderr());
    assert!(poll_until(Duration::from_secs(5), || !alive(helper)), "helper {helper} outlived the group");
}

/// In this process: a hang-up is a sticky request, seen by iceoryx2's termination check too.
#[test]
fn a_hangup_is_a_sticky_request_seen_by_iceoryx2_too() {
    aura_runtime::signals::install();
    aura_runtime::signals::install();
    nix::sys::signal::raise(Signal::SIGHUP).expect("raise");
    assert_eq!(aura_runtime::signals::requested(), Some(Signal::SIGHUP as i32));
    let ws = aura_bus::iceoryx2::prelude::WaitSetBuilder::new()
        .create::<aura_bus::iceoryx2::prelude::ipc::Service>()
        .unwrap();
    let _g = ws.attach_interval(std::time::Duration::from_secs(3600));
    let r = ws
        .wait_and_process_once_with_timeout(
            |_| aura_bus::iceoryx2::prelude::CallbackProgression::Continue,
            std::time::Duration::ZERO,
        )
        .unwrap();
    assert_eq!(r, aura_bus::iceoryx2::waitset::WaitSetRunResult::TerminationRequest);
    nix::sys::signal::raise(Signal::SIGTERM).expect("raise");
    assert_eq!(aura_runtime::signals::requested(), Some(Signal::SIGHUP as i32), "the first one is kept");
}
