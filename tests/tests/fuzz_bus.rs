//! A foreign process on every service of a running group (`aura-test-fuzzer`), in two kinds.
//!
//! Refused garbage: at least 10 000 random, truncated and one-field-wrong payloads, many
//! with this run's version and run id and some with the right sender. Nothing may crash: no
//! module panics or dies by a signal, none is restarted, and the run either reaches its goal
//! or stops with exit 5 (the last few payloads are garbage plant states in the bridge's
//! name, which the executor must take as a bridge fault). Every payload with this run's
//! header is one the bus validators refuse, so a receiver that validates what it gets is not
//! moved by any of it: the group must still be running when the 10 000 are out, and every
//! cycle it records must equal the same run's without the fuzzer (lockstep).
//!
//! Accepted but wrong: at least 10 000 messages over every service that the validators
//! accept (right version, sender, run id, a current cycle, every value in range) but that
//! are wrong in meaning (tests/fixtures/adversary.rs lists the classes and what each is
//! expected to do). A realtime group, whose fallbacks promise no stall, must not panic, not
//! hang, restart nothing, and end with exit 0, 3 or 5; each class's stated outcome is
//! checked where the run leaves a trace of it. Two classes end a run on purpose and get a
//! run each: commands for a later cycle and rejected observations (exit 5).
use aura_tests::*;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Payloads of the first phase (every service in turn) and of the bridge-fault phase.
const PAYLOADS: u64 = 12_000;
const BRIDGE_FAULTS: u64 = 50;
/// Accepted-but-wrong payloads of the adversarial run, before its forged end.
const ACCEPTED: u64 = 10_500;
/// As in tests/fixtures/adversary.rs: the `budget` of a forged report, the nominal heading
/// of a forged cycle record.
const REPORT_MARK: u64 = 0xF022_F022;
const RECORD_MARK: &str = "0.123456789";
/// The adversarial run's cycle limit: a forged record for the cycle after it is valid.
const MAX_CYCLES: u64 = 100_000;

/// The service arguments the supervisor gave its children (`--run-dir … --root R`), read
/// from a child's /proc cmdline (exact bytes, whatever processes.csv looks like).
fn service_args(supervisor: u32) -> Option<Vec<String>> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { continue };
        let ppid = stat.rsplit(')').next().and_then(|rest| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        if ppid != Some(supervisor) {
            continue;
        }
        let Ok(cmdline) = std::fs::read(format!("/proc/{pid}/cmdline")) else { continue };
        let argv: Vec<String> =
            cmdline.split(|b| *b == 0).filter(|a| !a.is_empty()).map(|a| String::from_utf8_lossy(a).into()).collect();
        if let Some(i) = argv.iter().position(|a| a == "--run-dir") {
            return Some(argv[i..].to_vec());
        }
    }
    None
}

/// Lines of `text` that show a crash: a panic, an abort, a fatal signal.
fn crash_lines(text: &str) -> Vec<String> {
    const SIGNS: [&str; 7] = [
        "panicked at",
        "memory allocation of",
        "fatal runtime error",
        "stack overflow",
        "core dumped",
        "Segmentation fault",
        "capacity overflow",
    ];
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        if SIGNS.iter().any(|s| l.contains(s)) {
            // A panic's message is on the next line.
            let next = if l.contains("panicked at") { lines.get(i + 1).copied().unwrap_or("") } else { "" };
            out.push(format!("{l} {next}").trim().chars().take(400).collect());
        }
    }
    out
}

/// The number after `"key": ` in summary.json, if any.
fn json_number(json: &str, key: &str) -> Option<u64> {
    let rest = &json[json.find(&format!("\"{key}\": "))? + key.len() + 4..];
    rest.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
}

fn tail(text: &str, lines: usize) -> String {
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

fn log(run: &Run, module: &str) -> String {
    std::fs::read_to_string(run.out.join("logs").join(format!("{module}.log"))).unwrap_or_default()
}

/// What the fuzzer printed and how it ended (`None`: killed after `limit`).
struct Fuzzed {
    report: String,
    stderr: String,
    status: Option<ExitStatus>,
}

/// Runs the fuzzer with `args` against the running group `run`, until it ends (at most
/// `limit`).
fn fuzz(run: &Run, dir: &Path, tag: &str, args: &[&str], limit: Duration) -> Fuzzed {
    let service_args = service_args(run.pid()).expect("the supervisor's children and their arguments");
    let (out, err) = (dir.join(format!("{tag}.out")), dir.join(format!("{tag}.err")));
    let mut fuzzer = Command::new(env!("CARGO_BIN_EXE_aura-test-fuzzer"))
        .args(args)
        .args(["--watch", &run.pid().to_string()])
        .args(&service_args)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out).unwrap())
        .stderr(std::fs::File::create(&err).unwrap())
        .spawn()
        .expect("the fuzzer starts");
    let until = Instant::now() + limit;
    let status = loop {
        if let Some(s) = fuzzer.try_wait().unwrap() {
            break Some(s);
        }
        if Instant::now() > until {
            let _ = fuzzer.kill();
            let _ = fuzzer.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let read = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    Fuzzed { report: read(&out), stderr: read(&err), status }
}

/// Waits for the run to end by itself; `None` if it is still going after `limit` (a hang:
/// it would only end at the supervisor's wall limit, minutes away).
fn ended(run: &mut Run, limit: Duration) -> Option<ExitStatus> {
    poll_until(limit, || !alive(run.pid()));
    (!alive(run.pid())).then(|| run.wait(Duration::from_secs(5)))
}

/// Every sign of a crash: a panic or abort in a module's log or the supervisor's output, a
/// member that died by a signal, a restart, a process left running.
fn crashes(run: &Run) -> Vec<String> {
    let mut out = Vec::new();
    for module in ["bridge", "executor", "replanner", "optimiser", "synchroniser"] {
        out.extend(crash_lines(&log(run, module)).into_iter().map(|l| format!("{module}: {l}")));
    }
    let err = run.stderr();
    out.extend(crash_lines(&err).into_iter().map(|l| format!("supervisor: {l}")));
    for l in err.lines().filter(|l| l.contains("exited") && l.contains("signal")) {
        out.push(format!("supervisor saw: {}", l.chars().take(300).collect::<String>()));
    }
    let summary = std::fs::read_to_string(run.out.join("summary.json")).unwrap_or_default();
    if let Some(n) = json_number(&summary, "restarts").filter(|n| *n > 0) {
        out.push(format!("{n} module restart(s): a module exited mid-run"));
    }
    for (module, pid, _, _) in run.processes() {
        if alive(pid) {
            out.push(format!("{module} ({pid}) still running after the run"));
        }
    }
    out
}

/// How the run ended, for a message: its exit and the supervisor's error lines.
fn ending(run: &Run, status: &ExitStatus) -> String {
    let err = run.stderr();
    let why: Vec<&str> = err.lines().filter(|l| l.starts_with("error") || l.starts_with("aura")).collect();
    let why = if why.is_empty() { tail(&err, 1) } else { why.join(" / ") };
    format!("exit {:?} (signal {:?}): {why}", status.code(), status.signal())
}

fn summary_lines(run: &Run) {
    let summary = std::fs::read_to_string(run.out.join("summary.json")).unwrap_or_default();
    for line in summary
        .lines()
        .filter(|l| ["outcome", "cycles", "refused_messages", "restarts\"", "safe_hold"].iter().any(|k| l.contains(k)))
    {
        println!("summary.json: {}", line.trim());
    }
}

fn check(failures: Vec<String>, what: &str) {
    assert!(failures.is_empty(), "{} finding(s):\n- {}\n({what})", failures.len(), failures.join("\n- "));
}

#[test]
fn garbage_from_a_foreign_process_crashes_nothing() {
    let tmp = Scratch::new("fuzz");
    // Longer replanning cycles than the shipped scenario, so that the run is still going
    // while the fuzzer sends (a few seconds); a smaller tree snapshot, so that the fuzzer's
    // "too many edges" payloads stay small.
    let scenario = scenario("car_two_routes.toml", &[("iterations = 300", "iterations = 10000")], &tmp.0);
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().append(true).open(&scenario).unwrap();
        writeln!(f, "\n[limits]\nmax_path = 512\nmax_children = 64\nmax_tree_edges = 4000").unwrap();
    }
    // The same run without the fuzzer: lockstep is repeatable, so every cycle the fuzzed run
    // records must be this one's (a refused message changes nothing).
    let (baseline, baseline_summary) = {
        let mut base = Run::start(&scenario, &tmp.0.join("baseline"));
        let status = base.wait(Duration::from_secs(60));
        assert_eq!(status.code(), Some(0), "the run without the fuzzer: {}", base.stderr());
        (base.file("trajectory.csv"), base.file("summary.json"))
    };
    let mut run = Run::start(&scenario, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "every module is up", Duration::from_secs(60));
    let (payloads, faults) = (PAYLOADS.to_string(), BRIDGE_FAULTS.to_string());
    let args = ["--count", &payloads, "--seed", "7", "--pace-us", "50", "--bridge-faults", &faults];
    let fuzzed = fuzz(&run, &tmp.0, "fuzzer", &args, Duration::from_secs(40));
    let status = ended(&mut run, Duration::from_secs(40));
    let report = &fuzzed.report;
    println!("{report}");

    let mut failures = Vec::new();
    match fuzzed.status {
        Some(s) if s.success() => {}
        Some(s) => failures.push(format!("the fuzzer failed ({s}): {}", tail(&fuzzed.stderr, 5))),
        None => failures.push("the fuzzer did not finish within 40 s".into()),
    }
    let sent = report
        .lines()
        .find_map(|l| l.strip_prefix("fuzzer: total sent ")?.split(' ').next()?.parse::<u64>().ok())
        .unwrap_or(0);
    println!("payloads sent: {sent}");
    if !report.contains(&format!("phase 1 done ({PAYLOADS} payloads); group alive after it: yes")) {
        failures.push(format!(
            "the group did not outlive the first {PAYLOADS} payloads (only {} were sent to a running group)",
            report
                .lines()
                .find_map(|l| l.strip_prefix("fuzzer: the group ended after "))
                .unwrap_or("all, but it ended before the fuzzer looked again")
        ));
    }

    // How the run ended: the goal, or a bridge fault (exit 5); never a signal.
    let log_tail = |module: &str| {
        let log = log(&run, module);
        let lines: Vec<&str> = log.lines().filter(|l| !l.contains("refused")).collect();
        lines[lines.len().saturating_sub(2)..]
            .iter()
            .map(|l| l.chars().take(250).collect::<String>())
            .collect::<Vec<_>>()
    };
    let Some(status) = status else {
        failures.push(format!(
            "the run hung: still going 40 s after the fuzzer ended; synchroniser: {:?}; executor: {:?}",
            log_tail("synchroniser"),
            log_tail("executor")
        ));
        check(failures, &format!("fuzzer: {sent} payloads sent"));
        return;
    };
    if !matches!(status.code(), Some(0 | 5)) {
        failures.push(format!("the run ended with {}", ending(&run, &status)));
    }
    summary_lines(&run);
    let summary = std::fs::read_to_string(run.out.join("summary.json")).unwrap_or_default();
    // No module crashed: no panic or abort in any log, no exit by a signal, no restart.
    failures.extend(crashes(&run));
    for module in ["bridge", "executor", "replanner", "optimiser", "synchroniser"] {
        let refused = log(&run, module).lines().filter(|l| l.contains("refused")).count();
        println!("{module}: {refused} log lines about refused messages");
    }
    // Nothing moved the run: its cycles are the unfuzzed run's, up to where it ended.
    let trajectory = std::fs::read_to_string(run.out.join("trajectory.csv")).unwrap_or_default();
    let (base, fuzzed): (Vec<&str>, Vec<&str>) = (baseline.lines().collect(), trajectory.lines().collect());
    println!("cycles: {} without the fuzzer, {} with it", base.len().saturating_sub(1), fuzzed.len().saturating_sub(1));
    if let Some(i) = (0..fuzzed.len()).find(|&i| base.get(i) != fuzzed.get(i)) {
        let rows = csv_table(&trajectory).1;
        let cycle = i.checked_sub(1).and_then(|r| rows.get(r)).map_or("?", |f| f[0].as_str());
        failures.push(format!(
            "the fuzzed run differs from the run without the fuzzer from trajectory.csv row {i} (cycle {cycle})"
        ));
    }
    // ... nor its account: a run that reached the goal counts the same fallbacks.
    let fallbacks =
        |json: &str| json.find("\"fallback_counts\"").map(|i| json[i..].split('}').next().unwrap_or("").to_string());
    if status.code() == Some(0) && fallbacks(&summary) != fallbacks(&baseline_summary) {
        let squash = |f: Option<String>| f.unwrap_or_default().split_whitespace().collect::<Vec<_>>().join(" ");
        failures.push(format!(
            "summary.json {} }} with the fuzzer, {} }} without",
            squash(fallbacks(&summary)),
            squash(fallbacks(&baseline_summary))
        ));
    }
    check(failures, &format!("fuzzer: {sent} payloads sent"));
    assert!(sent >= 10_000, "only {sent} payloads sent");
}

/// The realtime group the adversarial runs fuzz: the latency benchmark's car (one cycle per
/// 0.1 s of wall time), with laps and limits far enough away that only the fuzzer ends it,
/// and offline rounds enough for a loaded machine to find the first plan.
fn realtime_scenario(dir: &Path) -> std::path::PathBuf {
    let limits = format!("max_cycles = {MAX_CYCLES}");
    let edits = [
        ("max_cycles = ", limits.as_str()),
        ("max_wall_s = ", "max_wall_s = 120.0\nlaps = 1000"),
        ("seconds = ", "seconds = 5.0\nretries = 20"),
    ];
    scenario("car_realtime_bench.toml", &edits, dir)
}

/// Per-service counts of accepted-but-wrong messages in the fuzzer's report.
fn accepted_per_service(report: &str) -> Vec<(String, u64)> {
    report
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("fuzzer: adversarial service ")?;
            let (service, n) = rest.split_once(": ")?;
            Some((service.to_string(), n.split(' ').next()?.parse().ok()?))
        })
        .collect()
}

/// What the adversarial fuzzer's report says is wrong with the phase itself: messages the
/// validators refused (a fuzzer bug), too few sent, a service without any, a group that
/// died before the forged end.
fn phase_failures(report: &str, at_least: u64, ends_the_run: bool) -> Vec<String> {
    let mut out = Vec::new();
    let total = report
        .lines()
        .find_map(|l| l.strip_prefix("fuzzer: adversarial total ")?.split(' ').next()?.parse::<u64>().ok())
        .unwrap_or(0);
    if total < at_least {
        out.push(format!("only {total} accepted-but-wrong messages sent (at least {at_least})"));
    }
    for l in report.lines().filter(|l| l.starts_with("fuzzer: adversarial class ")) {
        if !l.contains("not accepted 0,") {
            out.push(format!("the validators refused some of a class: {l}"));
        }
    }
    // A class that ends the run may end it before all its messages are out.
    match report.lines().find(|l| l.contains("adversarial: the group ended after")) {
        Some(l) if !ends_the_run => out.push(l.to_string()),
        _ => {}
    }
    out
}

/// A realtime group fuzzed with `set`; returns the run and the fuzzer's output.
fn adversarial_run(tmp: &Path, tag: &str, set: &str, count: u64, pace_us: u64) -> (Run, Fuzzed, Option<ExitStatus>) {
    let scenario = realtime_scenario(tmp);
    let mut run = Run::start(&scenario, &tmp.join(tag));
    run.wait_for_log("synchroniser", "every module is up", Duration::from_secs(60));
    let (count, pace) = (count.to_string(), pace_us.to_string());
    let args = ["--count", "0", "--seed", "11", "--pace-us", &pace, "--adversarial", &count, "--set", set];
    let fuzzed = fuzz(&run, tmp, tag, &args, Duration::from_secs(90));
    let status = ended(&mut run, Duration::from_secs(40));
    println!("== {tag} ({set})\n{}", fuzzed.report);
    if !fuzzed.stderr.is_empty() {
        println!("fuzzer stderr: {}", tail(&fuzzed.stderr, 5));
    }
    (run, fuzzed, status)
}

/// Rows of cycles.csv: (module, what, duration in µs, budget).
fn cycles_rows(run: &Run) -> Vec<(String, String, f64, u64)> {
    let text = std::fs::read_to_string(run.out.join("cycles.csv")).unwrap_or_default();
    if text.is_empty() {
        return Vec::new();
    }
    let (header, rows) = csv_table(&text);
    let col = |n: &str| column_index(&header, n);
    let (m, w, d, b) = (col("module"), col("what"), col("duration_us"), col("budget"));
    rows.iter().filter_map(|f| Some((f[m].clone(), f[w].clone(), f[d].parse().ok()?, f[b].parse().ok()?))).collect()
}

/// The replanner's search spans (s, from its log) once the offline phase is over: each
/// `plan set ready` line after the first plan set sent for a cycle past 0 (a search cut
/// short by the stop order is logged too). As the fuzzer reads it (adversary.rs).
fn searches_after_offline(log: &str) -> Vec<f64> {
    let online = log.lines().position(|l| l.contains("plan set sent") && !l.contains("cycle=0}"));
    let lines = log.lines().skip(online.map_or(usize::MAX, |i| i + 1));
    lines.filter_map(|l| Some(l.split("search_us=").nth(1)?.split(' ').next()?.parse::<f64>().ok()? * 1e-6)).collect()
}

/// Each class's outcome where the run leaves a trace of it (adversary.rs states them all);
/// the rest show only as the group's: running on, no crash, an allowed exit.
fn class_failures(run: &Run, fuzzed: &Fuzzed) -> Vec<String> {
    let mut out = Vec::new();
    let mut expect = |ok: bool, class: &str, what: &str| {
        let sent = fuzzed.report.lines().any(|l| l.contains(&format!("| {class}: sent ")) && !l.contains(": sent 0 "));
        println!(
            "class `{class}`: {}",
            if !sent {
                "none sent"
            } else if ok {
                what
            } else {
                "NOT AS EXPECTED"
            }
        );
        if sent && !ok {
            out.push(format!("`{class}`: expected {what}"));
        }
    };
    let summary = std::fs::read_to_string(run.out.join("summary.json")).unwrap_or_default();
    let (executor, replanner, synchroniser) = (log(run, "executor"), log(run, "replanner"), log(run, "synchroniser"));
    expect(
        json_number(&summary, "safe_hold").unwrap_or(0) > 0,
        "next deadline in the past",
        "a safe hold (summary.json)",
    );
    expect(executor.contains("refused a plant state"), "a cycle not actuated", "refused by the executor");
    expect(
        replanner.contains("refused a target"),
        "re-root at a node the tree does not have",
        "refused by the replanner",
    );
    expect(
        replanner.contains("the target's deadline has passed"),
        "a deadline in the past",
        "not answered by the replanner",
    );
    expect(replanner.contains("final tree sent"), "a finish", "the replanner sent its tree");
    expect(synchroniser.contains("restart plan"), "node keys the tree does not have", "a restart plan followed");
    // The scenario's longest realtime budget is offline.seconds × time_scale = 0.5 s; every
    // search logs its span, a search cut short by the stop order too.
    // Past the offline phase only a far deadline makes a search that long (a cycle's budget
    // is 0.08 s, a restart plan's 0.2 s).
    let searches = searches_after_offline(&replanner);
    let longest = searches.iter().copied().fold(0.0, f64::max);
    let capped = searches.iter().filter(|s| (0.4..1.0).contains(*s)).count();
    println!("replanner searches past the offline phase: the longest {longest:.3} s, {capped} of 0.4 to 1 s");
    expect(longest < 1.0 && capped >= 1, "a deadline far in the future", "searched to the longest budget, no longer");
    let rows = cycles_rows(run);
    expect(rows.iter().any(|r| r.3 == REPORT_MARK), "spans for other cycles, times far off", "rows in cycles.csv");
    let trajectory = std::fs::read_to_string(run.out.join("trajectory.csv")).unwrap_or_default();
    let last = trajectory.lines().last().unwrap_or("");
    expect(
        last.starts_with(&format!("{},", MAX_CYCLES + 1)) && last.contains(RECORD_MARK),
        "a record for the last cycle there may be",
        "the last row of trajectory.csv",
    );
    out
}

#[test]
fn accepted_but_wrong_messages_crash_nothing_and_hang_nothing() {
    let tmp = Scratch::new("fuzz-accepted");
    let started = Instant::now();
    let (run, fuzzed, status) = adversarial_run(&tmp.0, "adversarial", "main", ACCEPTED, 200);
    let mut failures = phase_failures(&fuzzed.report, 10_000, false);
    for (service, n) in accepted_per_service(&fuzzed.report) {
        println!("accepted but wrong on {service}: {n}");
    }
    let services = accepted_per_service(&fuzzed.report);
    for spec in aura_bus::names::ALL {
        if !services.iter().any(|(s, n)| s == spec.name && *n > 0) {
            failures.push(format!("no accepted-but-wrong message on {}", spec.name));
        }
    }
    if !fuzzed.report.contains("group alive after the main part: yes") {
        failures.push("the group did not outlive the main part".into());
    }
    match (&fuzzed.status, &status) {
        (None, _) => failures.push("the fuzzer did not finish within 90 s".into()),
        (Some(s), _) if !s.success() => failures.push(format!("the fuzzer failed ({s}): {}", tail(&fuzzed.stderr, 5))),
        (_, None) => failures.push("the run hung: still going 40 s after the fuzzer ended".into()),
        // The forged summary (a cycle limit) ends the run: exit 3.
        (_, Some(s)) if s.code() != Some(3) => failures.push(format!("expected exit 3, {}", ending(&run, s))),
        _ => {}
    }
    summary_lines(&run);
    failures.extend(crashes(&run));
    failures.extend(class_failures(&run, &fuzzed));
    println!("adversarial run: {:.1} s", started.elapsed().as_secs_f64());
    check(failures, "the adversarial run (realtime, every service)");

    // Classes in a run of their own: commands for earlier cycles, refused (the run goes on
    // to the forged end, exit 3); the two that end a run, exit 5 for their reason.
    for (set, code, reason) in [
        ("earlier-commands", 3, "cycle limit"),
        ("future-commands", 5, "no observation"),
        ("rejected-observations", 5, "unusable state"),
    ] {
        let started = Instant::now();
        let (run, fuzzed, status) = adversarial_run(&tmp.0, set, set, 500, 2000);
        let mut failures = phase_failures(&fuzzed.report, 1, code == 5);
        match status {
            None => failures.push("the run hung: still going 40 s after the fuzzer ended".into()),
            Some(s) if s.code() != Some(code) => failures.push(format!("expected exit {code}, {}", ending(&run, &s))),
            Some(_) => {}
        }
        let summary = std::fs::read_to_string(run.out.join("summary.json")).unwrap_or_default();
        if !summary.contains(reason) {
            failures.push(format!("summary.json does not name `{reason}`"));
        }
        summary_lines(&run);
        failures.extend(crashes(&run));
        println!("{set} run: {:.1} s", started.elapsed().as_secs_f64());
        check(failures, set);
    }
}

/// Lockstep waits for every cycle's plan set: a forged plan set naming nodes the tree does
/// not have makes the synchroniser's next target name them, the replanner refuses that
/// target, and answers it with an empty plan set, so that the synchroniser asks for a
/// restart plan and the run goes on to the goal instead of standing still.
#[test]
fn a_refused_reroot_does_not_stall_a_lockstep_group() {
    let tmp = Scratch::new("fuzz-lockstep-refusal");
    let path = scenario("car_two_routes.toml", &[("seed =", "seed = 2")], &tmp.0);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    run.wait_for_log("synchroniser", "every module is up", Duration::from_secs(60));
    let args = ["--count", "0", "--seed", "3", "--pace-us", "200", "--adversarial", "200"];
    let fuzzed = fuzz(
        &run,
        &tmp.0,
        "refusal",
        &[&args[..], &["--class", "node keys the tree does not have"]].concat(),
        Duration::from_secs(60),
    );
    println!("{}", fuzzed.report);
    let status = ended(&mut run, Duration::from_secs(60));
    let replanner = log(&run, "replanner");
    assert!(replanner.contains("refused a target"), "the forgery never reached a target: {}", tail(&replanner, 5));
    match status {
        None => panic!("the lockstep run stood still after the refusal: {}", tail(&log(&run, "synchroniser"), 5)),
        Some(s) => assert_eq!(s.code(), Some(0), "{}", ending(&run, &s)),
    }
    assert!(crashes(&run).is_empty(), "{:?}", crashes(&run));
}
