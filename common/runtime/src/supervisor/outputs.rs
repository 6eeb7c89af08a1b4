//! What the supervisor writes into the run directory: the rows of trajectory.csv and
//! cycles.csv (appended as they come, see `journal`), and at the end summary.json and
//! picture.svg, computed from what is on disk (so a run whose supervisor died can be
//! rebuilt the same way).
use super::journal::{replace_file, OnDisk};
use aura_bus::*;
use aura_model::{Scene, State, System, SystemVisitor};
use aura_planning::picture::Picture;
use std::collections::BTreeMap;
use std::path::Path;

/// How a run ended, as the supervisor's exit code tells it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    Goal,
    /// The goal was reached, but the bridge answered late (within the tolerance): what and
    /// when ([`late_words`]). Exit 0, never said as a plain success.
    GoalLate(String),
    /// Cycle or time limit, or no plan: the goal was not reached.
    NotReached(String),
    BadScenario(String),
    /// The run directory holds an earlier run (and no `--replace`), or another launch holds
    /// its lock.
    RunDirRefused(String),
    ServiceFailed(String),
    BridgeFault(String),
    /// The run's records could not be written (a full disk, a file-size limit, …): the
    /// group was stopped, what was written so far is kept.
    RecordsFailed(String),
    Interrupted,
    Internal(String),
}

impl Outcome {
    pub fn exit_code(&self) -> u8 {
        match self {
            Outcome::Goal | Outcome::GoalLate(_) => 0,
            Outcome::Internal(_) => 1,
            Outcome::BadScenario(_) => 2,
            Outcome::NotReached(_) => 3,
            Outcome::ServiceFailed(_) => 4,
            Outcome::BridgeFault(_) => 5,
            Outcome::RunDirRefused(_) => 6,
            Outcome::RecordsFailed(_) => 7,
            Outcome::Interrupted => 130,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Outcome::Goal => "goal reached".into(),
            Outcome::GoalLate(late) => format!("goal reached; {late}"),
            Outcome::NotReached(why) => format!("goal not reached: {why}"),
            Outcome::BadScenario(why) => format!("bad scenario: {why}"),
            Outcome::RunDirRefused(why) => format!("run directory refused: {why}"),
            Outcome::ServiceFailed(why) => format!("a service failed: {why}"),
            Outcome::BridgeFault(why) => format!("bridge fault: {why}"),
            Outcome::RecordsFailed(why) => format!("cannot record the run: {why}"),
            Outcome::Interrupted => "interrupted".into(),
            Outcome::Internal(why) => format!("internal error: {why}"),
        }
    }

    /// The outcome the synchroniser's summary reports.
    pub fn of_summary(s: &RunSummary) -> Outcome {
        match s.outcome {
            OUTCOME_GOAL => Outcome::Goal,
            OUTCOME_BRIDGE_FAULT => Outcome::BridgeFault(s.detail_text()),
            OUTCOME_CYCLE_LIMIT => Outcome::NotReached("cycle limit".into()),
            OUTCOME_TIME_LIMIT => Outcome::NotReached("wall-clock limit".into()),
            _ => Outcome::NotReached(s.detail_text()),
        }
    }
}

fn num(x: f64) -> String {
    // Shortest text that reads back to the same f64: identical runs give identical files.
    format!("{x:?}")
}

/// The writer of every record file (the `csv` crate's defaults: a field is quoted only
/// where a comma, a quote or a line break needs it; `\n` ends a record), taking records of
/// any width (one writer serves both files' headers and rows).
pub fn csv_writer<W: std::io::Write>(to: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().flexible(true).from_writer(to)
}

/// The text an in-memory [`csv_writer`] holds.
pub fn csv_text(w: csv::Writer<Vec<u8>>) -> String {
    let bytes = w.into_inner().expect("a Vec takes every byte");
    String::from_utf8(bytes).expect("CSV of UTF-8 fields")
}

/// The columns of trajectory.csv for `nx` states and `nu` controls.
pub fn trajectory_header(nx: usize, nu: usize) -> Vec<String> {
    let mut h: Vec<String> = ["cycle", "plan", "source", "fallbacks"].map(String::from).into();
    for (p, n) in [("x", nx), ("nominal", nx), ("u", nu)] {
        h.extend((0..n).map(|i| format!("{p}{i}")));
    }
    h
}

/// Writes one trajectory.csv row.
pub fn write_trajectory_row<W: std::io::Write>(w: &mut csv::Writer<W>, k: u64, r: &CycleRecord) -> csv::Result<()> {
    for f in [k, u64::from(r.plan), u64::from(r.source), u64::from(r.fallbacks)] {
        w.write_field(f.to_string())?;
    }
    for v in [&r.observed, &r.nominal, &r.control] {
        for x in v.as_slice() {
            w.write_field(num(*x))?;
        }
    }
    w.write_record(None::<&[u8]>)
}

/// trajectory.csv: one row per cycle (observed state, nominal state, control, plan id).
pub fn trajectory_csv(records: &BTreeMap<u64, CycleRecord>, nx: usize, nu: usize) -> String {
    let mut w = csv_writer(Vec::new());
    w.write_record(trajectory_header(nx, nu)).expect("in memory");
    for (k, r) in records {
        write_trajectory_row(&mut w, *k, r).expect("in memory");
    }
    csv_text(w)
}

/// The columns of cycles.csv.
pub const CYCLES_HEADER: [&str; 14] = [
    "cycle",
    "module",
    "what",
    "start_s",
    "end_s",
    "duration_us",
    "budget",
    "unit",
    "done",
    "flags",
    "replan",
    "reroot_ns",
    "search_ns",
    "tree_nodes",
];

/// Writes one cycles.csv row; times relative to `t0_ns`.
pub fn write_cycles_row<W: std::io::Write>(w: &mut csv::Writer<W>, r: &Report, t0_ns: u64) -> csv::Result<()> {
    let module = Module::from_u32(r.header.sender).map(|m| m.name()).unwrap_or("unknown");
    let rel = |t: u64| (t as f64 - t0_ns as f64) * 1e-9;
    // Empty for every span but a replanner's work: a 0 there would read as measured.
    let split = match r.replan {
        REPLAN_NONE => [String::new(), String::new(), String::new(), String::new()],
        k => [replan_name(k).to_string(), r.reroot_ns.to_string(), r.search_ns.to_string(), r.tree_nodes.to_string()],
    };
    let [kind, reroot, search, nodes] = split;
    w.write_record([
        r.header.cycle.to_string(),
        module.to_string(),
        what_name(r.what).to_string(),
        format!("{:.9}", rel(r.start_ns)),
        format!("{:.9}", rel(r.end_ns)),
        format!("{:.3}", r.end_ns.saturating_sub(r.start_ns) as f64 * 1e-3),
        r.budget.to_string(),
        if r.unit == UNIT_ITERATIONS { "iterations" } else { "ns" }.to_string(),
        r.done.to_string(),
        r.flags.to_string(),
        kind,
        reroot,
        search,
        nodes,
    ])
}

/// cycles.csv: per cycle and module, each work span, decision and bus hop; a replanner's
/// work span also splits its time into re-root and search.
pub fn cycles_csv(reports: &[Report], t0_ns: u64) -> String {
    let mut rows: Vec<&Report> = reports.iter().collect();
    rows.sort_by_key(|r| (r.header.cycle, r.header.sender, r.what, r.start_ns));
    let mut w = csv_writer(Vec::new());
    w.write_record(CYCLES_HEADER).expect("in memory");
    for r in rows {
        write_cycles_row(&mut w, r, t0_ns).expect("in memory");
    }
    csv_text(w)
}

/// The state and control dimensions of a scene's system.
pub fn dims(scene: &Scene) -> (usize, usize) {
    struct Dims;
    impl SystemVisitor for Dims {
        type Output = (usize, usize);
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, _: &S, _: &Scene) -> (usize, usize) {
            (NX, NU)
        }
    }
    scene.visit(Dims)
}

/// The scene's metric between two states given as slices (`None` unless both have the
/// system's dimension).
pub fn distance(scene: &Scene, a: &[f64], b: &[f64]) -> Option<f64> {
    struct Dist<'a>(&'a [f64], &'a [f64]);
    impl SystemVisitor for Dist<'_> {
        type Output = Option<f64>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, _: &Scene) -> Option<f64> {
            (self.0.len() == NX && self.1.len() == NX)
                .then(|| s.distance(&State::<NX>::from_column_slice(self.0), &State::<NX>::from_column_slice(self.1)))
        }
    }
    scene.visit(Dist(a, b))
}

/// The workspace position of a state given as a slice ([`System::position`]); `None` unless
/// it has the system's dimension.
pub fn position(scene: &Scene, x: &[f64]) -> Option<[f64; 3]> {
    struct Pos<'a>(&'a [f64]);
    impl SystemVisitor for Pos<'_> {
        type Output = Option<[f64; 3]>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, s: &S, _: &Scene) -> Option<[f64; 3]> {
            (self.0.len() == NX).then(|| s.position(&State::<NX>::from_column_slice(self.0)))
        }
    }
    scene.visit(Pos(x))
}

/// What the bus gave the supervisor besides the records on disk (none of it after the
/// supervisor died).
#[derive(Debug, Default)]
pub struct Heard<'a> {
    pub tree: &'a [TreeSegment],
    pub first_plan: &'a [[f64; 3]],
    pub last_plan: &'a [[f64; 3]],
    pub summary: Option<&'a RunSummary>,
    /// Messages refused (malformed, another run's) during the run.
    pub refused: Option<u64>,
    /// J of the best plan of the first plan set (the offline plan AURA starts from).
    pub first_plan_cost: Option<f64>,
    /// The scenario's strategy (`aura`, `restart`, …), when the supervisor knew it.
    pub strategy: Option<&'a str>,
    /// Which records came (by number), when the supervisor kept count.
    pub receipts: Option<&'a super::receipts::Receipts>,
    /// Seconds the supervisor itself did not run.
    pub paused_s: f64,
}

/// How the run ended, for summary.json.
#[derive(Debug, Clone, PartialEq)]
pub struct Ending {
    pub outcome: String,
    /// `None`: no process gave one (the supervisor died).
    pub exit_code: Option<u8>,
    pub reached_goal: bool,
}

impl Ending {
    pub fn of(outcome: &Outcome) -> Ending {
        Ending {
            outcome: outcome.describe(),
            exit_code: Some(outcome.exit_code()),
            reached_goal: matches!(outcome, Outcome::Goal | Outcome::GoalLate(_)),
        }
    }
}

/// The run's figures from the trajectory on disk: cost (metric length of the observed path
/// from the start), mean tracking error (observed vs nominal, holds excluded), fallback
/// counts from the rows' bits, and whether the last observed state is in the goal region.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Figures {
    pub cost: f64,
    pub mean_tracking_error: f64,
    pub late_optimiser: u64,
    pub late_replanner: u64,
    pub restart_plans: u64,
    /// Executed cycles per control source, in the order of [`SOURCES`] (repairs among them).
    pub sources: [u64; SOURCES.len()],
    pub in_goal: bool,
}

impl Figures {
    /// Executed cycles whose control came from `source`.
    pub fn count_of(&self, source: u32) -> u64 {
        SOURCES.iter().position(|(code, _)| *code == source).map_or(0, |i| self.sources[i])
    }

    pub fn of(scene: &Scene, disk: &OnDisk) -> Figures {
        let (nx, _) = dims(scene);
        let mut f = Figures::default();
        let mut prev: &[f64] = &scene.start;
        let (mut tracking, mut n) = (0.0, 0u64);
        for r in &disk.rows {
            if r.values.len() < 2 * nx {
                continue;
            }
            let (obs, nominal) = (&r.values[..nx], &r.values[nx..2 * nx]);
            f.cost += distance(scene, prev, obs).unwrap_or(0.0);
            prev = obs;
            if r.source != SOURCE_HOLD {
                tracking += distance(scene, obs, nominal).unwrap_or(0.0);
                n += 1;
            }
            let bit = |b: u32| u64::from(r.fallbacks & b != 0);
            f.late_optimiser += bit(FALLBACK_LATE_OPTIMISER);
            f.late_replanner += bit(FALLBACK_LATE_REPLANNER);
            f.restart_plans += bit(FALLBACK_RESTART_PLAN);
            if let Some(i) = SOURCES.iter().position(|(code, _)| *code == r.source) {
                f.sources[i] += 1;
            }
        }
        f.mean_tracking_error = if n > 0 { tracking / n as f64 } else { 0.0 };
        f.in_goal = !disk.rows.is_empty() && distance(scene, prev, &scene.goal).is_some_and(|d| d <= scene.goal_radius);
        f
    }
}

/// summary.json's value: the synchroniser's figures where it sent them, else those the
/// trajectory on disk gives.
pub fn summary_json(
    scene: &Scene,
    disk: &OnDisk,
    heard: &Heard,
    ending: &Ending,
    wall_time_s: f64,
    restarts: &BTreeMap<String, u32>,
) -> serde_json::Value {
    let fig = Figures::of(scene, disk);
    let s = heard.summary;
    let get = |f: fn(&RunSummary) -> f64, disk: f64| s.map(f).unwrap_or(disk);
    let count = |f: fn(&RunSummary) -> u64, disk: u64| s.map(f).unwrap_or(disk);
    let lo = count(|s| s.late_optimiser, fig.late_optimiser);
    let lr = count(|s| s.late_replanner, fig.late_replanner);
    let rp = count(|s| s.restart_plans, fig.restart_plans);
    let safe_holds = disk.safe_holds;
    let mut summary = serde_json::json!({
        "scene": scene.name,
        "outcome": ending.outcome,
        "exit_code": ending.exit_code,
        "reached_goal": ending.reached_goal,
        "cycles": disk.rows.len(),
        "wall_time_s": wall_time_s,
        "offline_s": s.map(|s| s.offline_s),
        "execution_s": s.map(|s| s.execution_s),
        "blocking_replan_s": s.map(|s| s.blocking_replan_s),
        "cost": get(|s| s.cost, fig.cost),
        "first_plan_cost": heard.first_plan_cost,
        "mean_tracking_error": get(|s| s.mean_tracking_error, fig.mean_tracking_error),
        "fallbacks": lo + lr + rp + safe_holds,
        "fallback_counts": {
            "late_optimiser": lo,
            "late_replanner": lr,
            "restart_plan": rp,
            "safe_hold": safe_holds,
        },
        "restart_plans": rp,
        "repairs": fig.count_of(SOURCE_REPAIR),
        "control_sources": SOURCES
            .iter()
            .zip(fig.sources)
            .map(|((_, name), n)| (name.to_string(), serde_json::Value::from(n)))
            .collect::<serde_json::Map<_, _>>(),
        "restarts": restarts.values().sum::<u32>(),
        "service_restarts": restarts,
    });
    let a = &disk.answers;
    summary["late_answers"] = a.late.into();
    // Measured in realtime only: lockstep has no due times.
    summary["max_lateness_ms"] = if a.count > 0 { a.max_lateness_ms.into() } else { serde_json::Value::Null };
    if a.late > 0 {
        summary["late_answer_cycles"] = serde_json::json!({
            "answers": a.count,
            "first": a.first_late,
            "last": a.last_late,
            "latest_at": a.max_cycle,
        });
    }
    if let Some(n) = heard.refused {
        summary["refused_messages"] = n.into();
    }
    if let Some(strategy) = heard.strategy {
        summary["strategy"] = strategy.into();
    }
    if disk.bad_rows > 0 {
        summary["unreadable_rows"] = disk.bad_rows.into();
    }
    if let Some(r) = heard.receipts {
        summary["records"] = r.json(s.map(|s| u64::from(s.records)));
    }
    if heard.paused_s > 0.0 {
        summary["supervisor_paused_s"] = heard.paused_s.into();
    }
    summary
}

/// picture.svg: scene, final tree, first and last planned paths, executed path (x-y view).
pub fn picture_svg(scene: &Scene, disk: &OnDisk, heard: &Heard) -> String {
    scene.visit(DrawRun { disk, heard })
}

struct DrawRun<'a> {
    disk: &'a OnDisk,
    heard: &'a Heard<'a>,
}

impl SystemVisitor for DrawRun<'_> {
    type Output = String;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> String {
        let h = self.heard;
        let mut pic = Picture::new(scene, system, 800.0);
        let finite = |p: &[f64; 3]| p.iter().all(|x| x.is_finite());
        let segments: Vec<_> = h
            .tree
            .iter()
            .filter(|t| finite(&t.from) && finite(&t.to))
            .map(|t| ((t.from[0], t.from[1]), (t.to[0], t.to[1])))
            .collect();
        pic.segments(&segments, &format!("final tree ({} edges)", segments.len()));
        let xy = |p: &[[f64; 3]]| p.iter().filter(|q| finite(q)).map(|q| (q[0], q[1])).collect::<Vec<_>>();
        pic.polyline(&xy(h.first_plan), "#e0a030", "first plan (offline)");
        pic.polyline(&xy(h.last_plan), "#30a050", "last plan");
        let executed: Vec<(f64, f64)> = std::iter::once((scene.start[0], scene.start[1]))
            .chain(
                self.disk
                    .rows
                    .iter()
                    .filter(|r| r.values.len() >= 2 && r.values[..2].iter().all(|x| x.is_finite()))
                    .map(|r| (r.values[0], r.values[1])),
            )
            .collect();
        pic.polyline(&executed, "#c03030", "executed (observed states)");
        pic.caption(&format!("{}: {} cycles", scene.name, self.disk.rows.len()));
        pic.finish()
    }
}

/// Writes summary.json and picture.svg from what is on disk in `dir` (trajectory.csv,
/// cycles.csv) and what the bus gave; returns the cycles on disk.
pub fn write_summary(
    dir: &Path,
    scene: &Scene,
    heard: &Heard,
    ending: &Ending,
    wall_time_s: f64,
    restarts: &BTreeMap<String, u32>,
) -> std::io::Result<usize> {
    let disk = OnDisk::read(dir)?;
    // The summary first: on a disk with room for one file, it is the one to have.
    let summary = summary_json(scene, &disk, heard, ending, wall_time_s, restarts);
    replace_file(&dir.join("summary.json"), &(serde_json::to_string_pretty(&summary).expect("json") + "\n"))?;
    replace_file(&dir.join("picture.svg"), &picture_svg(scene, &disk, heard))?;
    Ok(disk.rows.len())
}

/// What the bridge's late answers were, if any: how many of how many, in which cycles, and
/// the worst lateness.
pub fn late_words(a: &super::journal::Answers) -> Option<String> {
    if a.late == 0 {
        return None;
    }
    let span = match (a.first_late, a.last_late) {
        (Some(x), Some(y)) if x != y => format!("cycles {x}–{y}"),
        (Some(x), _) => format!("cycle {x}"),
        _ => "cycles ?".to_string(),
    };
    let worst = a.max_cycle.map(|k| format!(" at cycle {k}")).unwrap_or_default();
    Some(format!(
        "the bridge answered late {} of {} times ({span}; at most {:.0} ms after its due time{worst})",
        a.late, a.count, a.max_lateness_ms
    ))
}

/// One plain line of a run's summary.json: goal or not, cycles, wall time, executed cost
/// against the first plan's, mean tracking error, fallbacks.
pub fn plain_summary(summary: &serde_json::Value) -> String {
    let num = |k: &str| summary[k].as_f64();
    let first = match num("first_plan_cost") {
        Some(c) => format!(" (first plan {c:.2})"),
        None => String::new(),
    };
    let lost = match summary["records"]["missing"].as_u64() {
        Some(n) if n > 0 => format!("; {n} cycle records lost (see summary.json records.gaps)"),
        _ => String::new(),
    };
    // A goal reached with a late bridge says so in its outcome: said once, at the end.
    let outcome = summary["outcome"].as_str().unwrap_or("?");
    let outcome = outcome.split("; the bridge answered late").next().unwrap_or(outcome);
    let late = match summary["late_answers"].as_u64() {
        Some(n) if n > 0 => {
            let c = &summary["late_answer_cycles"];
            let span = match (c["first"].as_u64(), c["last"].as_u64()) {
                (Some(a), Some(b)) if a != b => format!("cycles {a}–{b}"),
                (Some(a), _) => format!("cycle {a}"),
                _ => "cycles ?".to_string(),
            };
            let of = c["answers"].as_u64().map(|m| format!(" of {m}")).unwrap_or_default();
            let worst = c["latest_at"].as_u64().map(|k| format!(" at cycle {k}")).unwrap_or_default();
            format!(
                "; the bridge answered late {n}{of} times ({span}; at most {:.0} ms after its due time{worst})",
                num("max_lateness_ms").unwrap_or(f64::NAN)
            )
        }
        _ => String::new(),
    };
    format!(
        "{outcome} in {} cycles, {:.2} s wall; executed cost {:.2}{first}; mean tracking error {:.4}; fallbacks {}{late}{lost}",
        summary["cycles"],
        num("wall_time_s").unwrap_or(f64::NAN),
        num("cost").unwrap_or(f64::NAN),
        num("mean_tracking_error").unwrap_or(f64::NAN),
        summary["fallbacks"],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plain_summary_names_goal_cycles_wall_time_both_costs_and_tracking() {
        let v = serde_json::json!({
            "outcome": "goal reached", "cycles": 41, "wall_time_s": 0.92, "cost": 23.7678,
            "first_plan_cost": 18.8086, "mean_tracking_error": 0.03482, "fallbacks": 1,
        });
        assert_eq!(
            plain_summary(&v),
            "goal reached in 41 cycles, 0.92 s wall; executed cost 23.77 (first plan 18.81); \
             mean tracking error 0.0348; fallbacks 1"
        );
        let mut lossy = v.clone();
        lossy["records"] = serde_json::json!({"missing": 3});
        assert!(plain_summary(&lossy).ends_with("fallbacks 1; 3 cycle records lost (see summary.json records.gaps)"));
        let mut late = v.clone();
        late["late_answers"] = 24.into();
        late["max_lateness_ms"] = 152.4.into();
        late["late_answer_cycles"] = serde_json::json!({"answers": 30, "first": 3, "last": 26, "latest_at": 9});
        assert!(
            plain_summary(&late).ends_with(
                "fallbacks 1; the bridge answered late 24 of 30 times (cycles 3–26; at most 152 ms after its due time at cycle 9)"
            ),
            "{}",
            plain_summary(&late)
        );
        let mut no_plan = v.clone();
        no_plan["first_plan_cost"] = serde_json::Value::Null;
        assert!(plain_summary(&no_plan).contains("executed cost 23.77; mean"));
    }

    #[test]
    fn a_replanner_work_row_carries_its_split_and_others_leave_it_empty() {
        let at = |module: Module, cycle: u64| Header { sender: module as u32, cycle, ..Header::default() };
        let work = Report {
            header: at(Module::Replanner, 1),
            what: WHAT_WORK,
            done: 300,
            replan: REPLAN_REROOT,
            reroot_ns: 1_500,
            search_ns: 2_000_000,
            tree_nodes: 4_321,
            ..Report::default()
        };
        let hop = Report { header: at(Module::Replanner, 1), what: HOP_TARGET, ..Report::default() };
        let csv = cycles_csv(&[hop, work], 0);
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].ends_with(",flags,replan,reroot_ns,search_ns,tree_nodes"), "{}", lines[0]);
        assert!(lines[1].ends_with(",300,0,reroot,1500,2000000,4321"), "{}", lines[1]);
        assert!(lines[2].contains("hop:target") && lines[2].ends_with(",0,,,,"), "{}", lines[2]);
        assert!(super::super::journal::csv_reader(&csv).records().all(|r| r.unwrap().len() == 14));
    }
}
