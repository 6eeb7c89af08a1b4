//! A realtime run (one cycle per 0.1 s of wall time) reaches the goal: late modules get
//! fallbacks instead of stalling the loop, whatever the machine's load. Nothing here
//! asserts a duration.
use aura_tests::*;
use std::time::Duration;

#[test]
fn a_realtime_car_run_reaches_the_goal_with_every_cycle_recorded() {
    let tmp = Scratch::new("realtime");
    let scenario = scenario("car_realtime_bench.toml", &[], &tmp.0);
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(240));
    assert_eq!(status.code(), Some(0), "{}", run.stderr());
    let cycles = cycles_of(&run.file("trajectory.csv"));
    assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>());
    let spans = run.file("cycles.csv");
    for hop in
        ["hop:command", "hop:actuation", "hop:plant_state", "hop:observation", "hop:target", "hop:plan_set", "decision"]
    {
        assert!(spans.contains(hop), "cycles.csv has no {hop}");
    }
}
