//! A bridge that sends NaN or a wrong-dimension state is refused with a clear error; the run
//! stops safely: non-zero exit, every child gone, no shared memory left.
use aura_tests::*;
use std::time::Duration;

fn refused(mode: &str, reason: &str) {
    let tmp = Scratch::new(mode);
    let bridge = format!("bridge = [\"{}\", \"{mode}\", \"3\"]", env!("CARGO_BIN_EXE_aura-test-bridge"));
    let scenario =
        scenario("car_two_routes.toml", &[("bridge =", &bridge), ("noise_scale =", "noise_scale = 0.0")], &tmp.0);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(60));
    let err = run.stderr();
    assert_eq!(status.code(), Some(5), "bridge fault exit code: {err}");
    assert!(err.contains("bridge fault") && err.contains(reason), "{err}");
    let executor_log = run.file("logs/executor.log");
    assert!(executor_log.contains("the bridge sent an unusable state"), "{executor_log}");
    assert!(executor_log.contains("safe hold"), "the executor held the plant: {executor_log}");
    for (module, pid, _, _) in run.processes() {
        assert!(!alive(pid), "{module} ({pid}) still running");
    }
    assert!(shm_files(&run.prefix().expect("prefix")).is_empty());
    let cycles = cycles_of(&run.file("trajectory.csv"));
    assert!(cycles.iter().all(|&k| k < 3), "no cycle after the bad state was recorded: {cycles:?}");
}

#[test]
fn a_nan_state_is_rejected_and_the_run_stops() {
    refused("nan", "component 1 is NaN");
}

#[test]
fn a_wrong_dimension_state_is_rejected_and_the_run_stops() {
    refused("wrong-dim", "expected 3 numbers, got dimension 2");
}
