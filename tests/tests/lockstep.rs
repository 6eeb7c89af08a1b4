//! Lockstep runs of each scenario reach the goal, and two runs with the same seed write
//! byte-identical trajectories; cycles.csv splits every replanner cycle into re-root and
//! search.
use aura_tests::*;
use std::time::Duration;

/// Every replanner cycle has a work row with its kind, iterations and time split.
fn check_replanner_split(cycles_csv: &str, cycles: usize) {
    let mut lines = cycles_csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no `{name}` column"));
    let (m, w, c, done) = (col("module"), col("what"), col("cycle"), col("done"));
    let (kind, reroot, search, nodes) = (col("replan"), col("reroot_ns"), col("search_ns"), col("tree_nodes"));
    let mut seen = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        if f[m] != "replanner" || f[w] != "work" {
            assert!(f[kind].is_empty() && f[search].is_empty(), "only replanner work is split: {line}");
            continue;
        }
        let n = |i: usize| f[i].parse::<u64>().unwrap_or_else(|_| panic!("column {} in {line}", header[i]));
        // A restart held (no plan found yet) is asked again from the same root and continues
        // that search. A target after a final approach (a control straight into the goal
        // from just outside it) has its root off the tree: planned afresh; the noise may
        // leave the robot outside the goal again, so that can happen before the last cycle.
        let expected: &[&str] = match f[c].parse::<usize>() {
            Ok(0) => &["restart", "continue"],
            _ => &["reroot", "restart", "continue", "fresh"],
        };
        assert!(expected.contains(&f[kind]), "cycle {}: replan `{}`", f[c], f[kind]);
        assert!(n(done) > 0 && n(search) > 0 && n(nodes) > 0, "{line}");
        let _ = n(reroot);
        seen.push(n(c));
    }
    seen.dedup();
    assert_eq!(seen, (0..=cycles as u64).collect::<Vec<_>>(), "one replanner cycle per target");
}

/// The optimiser's recovery controls are executed, not only computed: with plant noise on,
/// the source column shows them on a good share of the cycles (about 9 in 10 on the shipped
/// scenarios; a quarter is the bar).
fn check_recovery_controls_executed(trajectory_csv: &str) {
    let mut lines = trajectory_csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let source = header.iter().position(|h| *h == "source").expect("a source column");
    let sources: Vec<u32> = lines.map(|l| l.split(',').nth(source).and_then(|v| v.parse().ok()).expect(l)).collect();
    let optimised = sources.iter().filter(|s| **s == aura_bus::SOURCE_OPTIMISED).count();
    assert!(
        optimised * 4 >= sources.len(),
        "{optimised} of {} cycles executed an optimised control: {sources:?}",
        sources.len()
    );
}

fn run_twice(base: &str) {
    let tmp = Scratch::new("lockstep");
    let scenario = scenario(base, &[], &tmp.0);
    let mut trajectories = Vec::new();
    for i in 0..2 {
        let mut run = Run::start(&scenario, &tmp.0.join(format!("run{i}")));
        let status = run.wait(Duration::from_secs(120));
        assert_eq!(status.code(), Some(0), "{base} run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        assert!(
            summary.contains("\"first_plan_cost\": ") && !summary.contains("\"first_plan_cost\": null"),
            "{summary}"
        );
        assert!(run.stderr().contains("executed cost") && run.stderr().contains("(first plan "), "the plain summary");
        let t = run.file("trajectory.csv");
        let cycles = cycles_of(&t);
        assert!(!cycles.is_empty());
        assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "every cycle recorded once");
        for f in ["cycles.csv", "picture.svg", "scenario.toml", "scene.json"] {
            assert!(run.out.join(f).exists(), "{f} written");
        }
        check_replanner_split(&run.file("cycles.csv"), cycles.len());
        check_recovery_controls_executed(&t);
        trajectories.push(t);
    }
    assert!(trajectories[0] == trajectories[1], "{base}: the same seed gave different trajectories");
}

#[test]
fn car_two_routes_reaches_the_goal_and_repeats_byte_for_byte() {
    run_twice("car_two_routes.toml");
}

#[test]
fn di_boxes_reaches_the_goal_and_repeats_byte_for_byte() {
    run_twice("di_boxes.toml");
}

#[test]
fn pushing_with_the_learned_model_reaches_the_goal_and_repeats_byte_for_byte() {
    run_twice("push_gaussian.toml");
}
