//! The MPPI baseline (`strategy = "mppi"`): its own process (`aura-mppi`, in the
//! synchroniser's slot) on the same bridge and executor, no replanner, no optimiser. In
//! lockstep it reaches the goal of di_boxes with every cycle on disk and repeats byte for
//! byte; on the car (where it stalls under the wall) it ends cleanly at the cycle limit; a
//! realtime run ends by itself with its cycles recorded; a bad `[mppi]` table is refused.
use aura_tests::*;
use std::time::Duration;

const MPPI: (&str, &str) = ("planner =", "planner = \"sst\"\nstrategy = \"mppi\"");

fn launch(tmp: &Scratch, base: &str, edits: &[(&str, &str)], out: &str) -> Run {
    let path = scenario(base, edits, &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join(out));
    run.wait(Duration::from_secs(60));
    run
}

/// Column `name` of the synchroniser's work rows in cycles.csv text.
fn synchroniser_work(cycles: &str, name: &str) -> Vec<String> {
    let (header, rows) = csv_table(cycles);
    let col = |n: &str| column_index(&header, n);
    let (m, w, i) = (col("module"), col("what"), col(name));
    rows.into_iter().filter(|f| f[m] == "synchroniser" && f[w] == "work").map(|mut f| f.swap_remove(i)).collect()
}

/// The modules the supervisor started, and the program in the synchroniser's slot.
fn started(run: &Run) -> (Vec<String>, String) {
    let p = run.processes();
    let sync = p.iter().find(|p| p.0 == "synchroniser").map(|p| p.2.clone()).unwrap_or_default();
    (p.into_iter().map(|p| p.0).collect(), sync)
}

fn check_processes(run: &Run) {
    let (modules, sync) = started(run);
    assert_eq!(modules, ["bridge", "executor", "synchroniser"], "no replanner, no optimiser");
    assert!(sync.ends_with("/aura-mppi"), "the MPPI process in the synchroniser's slot: {sync}");
}

#[test]
fn mppi_reaches_the_goal_on_di_boxes_and_repeats_byte_for_byte() {
    let tmp = Scratch::new("mppi-di");
    let mut trajectories = Vec::new();
    for i in 0..2 {
        let run = launch(&tmp, "di_boxes.toml", &[MPPI], &format!("run{i}"));
        assert_eq!(run.status.and_then(|s| s.code()), Some(0), "run {i}: {}", run.stderr());
        let summary = run.file("summary.json");
        assert!(summary.contains("\"reached_goal\": true"), "{summary}");
        let t = run.file("trajectory.csv");
        let cycles = cycles_of(&t);
        assert_eq!(cycles, (1..=cycles.len() as u64).collect::<Vec<_>>(), "every cycle on disk, in order");
        assert!(csv_column(&t, "source").iter().all(|s| s == "5"), "source: the controller (SOURCE_MPPI)");
        check_processes(&run);
        // One MPPI computation per cycle in cycles.csv, each of the settings' one iteration.
        let c = run.file("cycles.csv");
        let work = synchroniser_work(&c, "done");
        assert_eq!(work.len(), cycles.len(), "{c}");
        assert!(work.iter().all(|d| d == "1"), "{work:?}");
        trajectories.push(t);
    }
    assert_eq!(trajectories[0], trajectories[1], "lockstep MPPI repeats for a seed");
}

#[test]
fn mppi_on_the_car_ends_cleanly_at_the_cycle_limit() {
    let tmp = Scratch::new("mppi-car");
    let run = launch(&tmp, "car_two_routes.toml", &[MPPI, ("max_cycles =", "max_cycles = 6")], "run");
    assert_eq!(run.status.and_then(|s| s.code()), Some(3), "{}", run.stderr());
    assert_eq!(cycles_of(&run.file("trajectory.csv")), (1..=6).collect::<Vec<_>>());
    let summary = run.file("summary.json");
    assert!(summary.contains("cycle limit"), "{summary}");
    check_processes(&run);
    // No replanner, so no final tree to wait for (the supervisor would give it 3 s).
    let wall: f64 = summary
        .lines()
        .find_map(|l| l.trim().strip_prefix("\"wall_time_s\": "))
        .and_then(|v| v.trim_end_matches(',').parse().ok())
        .expect("wall_time_s");
    assert!(wall < 3.0, "six cycles took {wall} s: {summary}");
}

#[test]
fn mppi_in_realtime_ends_by_itself_with_its_cycles_recorded() {
    let tmp = Scratch::new("mppi-rt");
    let edits = [MPPI, ("clock =", "clock = \"realtime\""), ("max_cycles =", "max_cycles = 12")];
    let run = launch(&tmp, "di_boxes.toml", &edits, "run");
    let code = run.status.and_then(|s| s.code());
    assert!(matches!(code, Some(0) | Some(3)), "exit {code:?}: {}", run.stderr());
    let n = cycles_of(&run.file("trajectory.csv")).len();
    assert!(n >= 1, "cycles on disk");
    let c = run.file("cycles.csv");
    let work: Vec<f64> = synchroniser_work(&c, "duration_us").iter().map(|d| d.parse().unwrap()).collect();
    assert_eq!(work.len(), n, "{c}");
    // The computations fit their budget (0.8 × Δt × time_scale = 80 ms; one iteration here):
    // the median, as a loaded 2-core machine may stall any single one.
    let median = aura_stats::median(&work).expect("work rows");
    eprintln!("MPPI per cycle (µs): {work:?}");
    assert!(median < 80_000.0, "median MPPI cycle {median} µs: {work:?}");
}

#[test]
fn a_bad_mppi_table_is_refused_with_the_field() {
    let tmp = Scratch::new("mppi-bad");
    let path = scenario("di_boxes.toml", &[MPPI, ("[optimise]", "[mppi]\nsamples = 1\n\n[optimise]")], &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(30));
    assert_eq!(status.code(), Some(2));
    assert!(run.stderr().contains("mppi.samples"), "{}", run.stderr());
}
