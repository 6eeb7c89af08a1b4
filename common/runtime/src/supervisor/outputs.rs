//! What the supervisor collects during a run and writes into the run directory:
//! summary.json, trajectory.csv, cycles.csv and picture.svg.
use aura_bus::*;
use aura_model::{Scene, System, SystemVisitor};
use aura_planning::picture::Picture;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// Everything heard on the bus that goes into the outputs.
#[derive(Debug, Default)]
pub struct Recorder {
    pub records: BTreeMap<u64, CycleRecord>,
    pub reports: Vec<Report>,
    pub summary: Option<RunSummary>,
    pub tree: Vec<TreeSegment>,
    pub tree_received: bool,
    /// Workspace paths of the best plan of the first and of the latest plan set.
    pub first_plan: Vec<[f64; 3]>,
    pub last_plan: Vec<[f64; 3]>,
}

/// How a run ended, as the supervisor's exit code tells it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    Goal,
    /// Cycle or time limit, or no plan: the goal was not reached.
    NotReached(String),
    BadScenario(String),
    ServiceFailed(String),
    BridgeFault(String),
    Interrupted,
    Internal(String),
}

impl Outcome {
    pub fn exit_code(&self) -> u8 {
        match self {
            Outcome::Goal => 0,
            Outcome::Internal(_) => 1,
            Outcome::BadScenario(_) => 2,
            Outcome::NotReached(_) => 3,
            Outcome::ServiceFailed(_) => 4,
            Outcome::BridgeFault(_) => 5,
            Outcome::Interrupted => 130,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Outcome::Goal => "goal reached".into(),
            Outcome::NotReached(why) => format!("goal not reached: {why}"),
            Outcome::BadScenario(why) => format!("bad scenario: {why}"),
            Outcome::ServiceFailed(why) => format!("a service failed: {why}"),
            Outcome::BridgeFault(why) => format!("bridge fault: {why}"),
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

/// trajectory.csv: one row per cycle (observed state, nominal state, control, plan id).
pub fn trajectory_csv(records: &BTreeMap<u64, CycleRecord>, nx: usize, nu: usize) -> String {
    let mut s = String::from("cycle,plan,source,fallbacks");
    for (p, n) in [("x", nx), ("nominal", nx), ("u", nu)] {
        for i in 0..n {
            let _ = write!(s, ",{p}{i}");
        }
    }
    s.push('\n');
    for (k, r) in records {
        let _ = write!(s, "{k},{},{},{}", r.plan, r.source, r.fallbacks);
        for v in [&r.observed, &r.nominal, &r.control] {
            for x in v.as_slice() {
                let _ = write!(s, ",{}", num(*x));
            }
        }
        s.push('\n');
    }
    s
}

/// cycles.csv: per cycle and module, each work span, decision and bus hop; a replanner's
/// work span also splits its time into re-root and search.
pub fn cycles_csv(reports: &[Report], t0_ns: u64) -> String {
    let mut rows: Vec<&Report> = reports.iter().collect();
    rows.sort_by_key(|r| (r.header.cycle, r.header.sender, r.what, r.start_ns));
    let mut s = String::from(
        "cycle,module,what,start_s,end_s,duration_us,budget,unit,done,flags,replan,reroot_ns,search_ns,tree_nodes\n",
    );
    for r in rows {
        let module = Module::from_u32(r.header.sender).map(|m| m.name()).unwrap_or("unknown");
        let rel = |t: u64| (t as f64 - t0_ns as f64) * 1e-9;
        // Empty for every span but a replanner's work: a 0 there would read as measured.
        let split = match r.replan {
            REPLAN_NONE => ",,,".to_string(),
            k => format!("{},{},{},{}", replan_name(k), r.reroot_ns, r.search_ns, r.tree_nodes),
        };
        let _ = writeln!(
            s,
            "{},{module},{},{:.9},{:.9},{:.3},{},{},{},{},{split}",
            r.header.cycle,
            what_name(r.what),
            rel(r.start_ns),
            rel(r.end_ns),
            r.end_ns.saturating_sub(r.start_ns) as f64 * 1e-3,
            r.budget,
            if r.unit == UNIT_ITERATIONS { "iterations" } else { "ns" },
            r.done,
            r.flags
        );
    }
    s
}

/// picture.svg: scene, final tree, first and last planned paths, executed path (x-y view).
pub fn picture_svg(scene: &Scene, rec: &Recorder) -> String {
    scene.visit(DrawRun { rec })
}

struct DrawRun<'a> {
    rec: &'a Recorder,
}

impl SystemVisitor for DrawRun<'_> {
    type Output = String;
    fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> String {
        let rec = self.rec;
        let mut pic = Picture::new(scene, system, 800.0);
        let segments: Vec<_> = rec.tree.iter().map(|t| ((t.from[0], t.from[1]), (t.to[0], t.to[1]))).collect();
        pic.segments(&segments, &format!("final tree ({} edges)", segments.len()));
        let xy = |p: &[[f64; 3]]| p.iter().map(|q| (q[0], q[1])).collect::<Vec<_>>();
        pic.polyline(&xy(&rec.first_plan), "#e0a030", "first plan (offline)");
        pic.polyline(&xy(&rec.last_plan), "#30a050", "last plan");
        let executed: Vec<(f64, f64)> = std::iter::once((scene.start[0], scene.start[1]))
            .chain(rec.records.values().map(|r| (r.observed.v[0], r.observed.v[1])))
            .collect();
        pic.polyline(&executed, "#c03030", "executed (observed states)");
        pic.caption(&format!("{}: {} cycles", scene.name, rec.records.len()));
        pic.finish()
    }
}

/// Writes summary.json, trajectory.csv, cycles.csv and picture.svg.
pub fn write_all(
    dir: &Path,
    scene: &Scene,
    rec: &Recorder,
    outcome: &Outcome,
    wall_time_s: f64,
    restarts: &BTreeMap<&'static str, u32>,
    t0_ns: u64,
) -> std::io::Result<()> {
    let nx = scene.start.len();
    let nu = rec.records.values().next().map(|r| r.control.dim as usize).unwrap_or(0);
    std::fs::write(dir.join("trajectory.csv"), trajectory_csv(&rec.records, nx, nu))?;
    std::fs::write(dir.join("cycles.csv"), cycles_csv(&rec.reports, t0_ns))?;
    std::fs::write(dir.join("picture.svg"), picture_svg(scene, rec))?;
    let safe_holds = rec.reports.iter().filter(|r| r.flags & FLAG_SAFE_HOLD != 0).count() as u64;
    let s = rec.summary;
    let get = |f: fn(&RunSummary) -> f64| s.as_ref().map(f).unwrap_or(0.0);
    let count = |f: fn(&RunSummary) -> u64| s.as_ref().map(f).unwrap_or(0);
    let (lo, lr, rp) = (count(|s| s.late_optimiser), count(|s| s.late_replanner), count(|s| s.restart_plans));
    let summary = serde_json::json!({
        "scene": scene.name,
        "outcome": outcome.describe(),
        "exit_code": outcome.exit_code(),
        "reached_goal": *outcome == Outcome::Goal,
        "cycles": rec.records.len(),
        "wall_time_s": wall_time_s,
        "offline_s": get(|s| s.offline_s),
        "execution_s": get(|s| s.execution_s),
        "blocking_replan_s": get(|s| s.blocking_replan_s),
        "cost": get(|s| s.cost),
        "mean_tracking_error": get(|s| s.mean_tracking_error),
        "fallbacks": lo + lr + rp + safe_holds,
        "fallback_counts": {
            "late_optimiser": lo,
            "late_replanner": lr,
            "restart_plan": rp,
            "safe_hold": safe_holds,
        },
        "restart_plans": rp,
        "restarts": restarts.values().sum::<u32>(),
        "service_restarts": restarts,
    });
    std::fs::write(dir.join("summary.json"), serde_json::to_string_pretty(&summary).expect("json") + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(lines.iter().all(|l| l.split(',').count() == 14));
    }
}
