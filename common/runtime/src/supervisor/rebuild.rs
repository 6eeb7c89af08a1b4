//! `aura trace --rebuild RUN_DIR` (`aura-supervisor --rebuild RUN_DIR`): summary.json and
//! picture.svg of a run whose supervisor died, from what is on disk: trajectory.csv (the
//! cycles, cost, tracking error, fallbacks, whether the goal was reached), cycles.csv
//! (safe holds, the last span's end), processes.csv (restarts) and scene.json. The
//! outcome says it was rebuilt; figures only the synchroniser knew (offline, execution and
//! blocking time) are null. A last line cut short by the kill is dropped from both CSV
//! files.
use super::journal::{self, OnDisk};
use super::outputs::{self, Ending, Heard};
use super::rundir;
use aura_bus::Module;
use aura_model::{open, Scene};
use std::collections::BTreeMap;
use std::path::Path;

/// The outcome a rebuilt summary.json states.
pub const REBUILT: &str = "supervisor died (rebuilt from disk)";

/// What a rebuild found.
#[derive(Debug, Clone, PartialEq)]
pub struct Rebuilt {
    pub cycles: usize,
    pub contiguous: bool,
    pub reached_goal: bool,
    pub cost: f64,
}

/// Module name → restarts, from processes.csv (every start after a module's first).
fn restarts(dir: &Path) -> BTreeMap<String, u32> {
    let text = open::read_text(&dir.join("processes.csv"), open::MAX_RECORD_BYTES).unwrap_or_default();
    let mut starts: BTreeMap<String, u32> = BTreeMap::new();
    let known = |m: &str| (0..16).any(|i| Module::from_u32(i).is_some_and(|x| x.name() == m));
    for p in journal::read_processes(&text).into_iter().filter(|p| known(&p.module)) {
        *starts.entry(p.module).or_default() += 1;
    }
    starts.into_iter().map(|(m, n)| (m, n.saturating_sub(1))).collect()
}

/// Drops a last line that has no newline (a write cut short by the kill).
fn drop_torn_line(path: &Path) -> std::io::Result<()> {
    let Ok(text) = open::read_text(path, open::MAX_RECORD_BYTES) else { return Ok(()) };
    if text.is_empty() || text.ends_with('\n') {
        return Ok(());
    }
    let end = text.rfind('\n').map(|i| i + 1).unwrap_or(0);
    journal::replace_file(path, &text[..end])
}

/// Rebuilds summary.json and picture.svg of `dir`.
pub fn rebuild(dir: &Path) -> Result<Rebuilt, String> {
    let show = dir.display();
    if !dir.join(journal::TRAJECTORY).exists() {
        return Err(format!("{show} holds no trajectory.csv: not a run directory (or the run never started)"));
    }
    if dir.join("summary.json").exists() {
        return Err(format!("{show} already has a summary.json: its supervisor finished the run"));
    }
    // Not while the run's supervisor still holds the directory.
    let held = rundir::take_existing(dir).map_err(|e| e.to_string())?;
    // Every record file is checked before anything reads it: a FIFO would hang the reads,
    // a link to /dev/zero would never end.
    for f in [journal::TRAJECTORY, journal::CYCLES, "processes.csv"] {
        let path = dir.join(f);
        if f == journal::TRAJECTORY || path.symlink_metadata().is_ok() {
            open::open(&path, open::MAX_RECORD_BYTES).map_err(|e| e.to_string())?;
        }
    }
    let scene = Scene::load(dir.join("scene.json")).map_err(|e| format!("{show}: {e}"))?;
    for f in [journal::TRAJECTORY, journal::CYCLES] {
        drop_torn_line(&dir.join(f)).map_err(|e| format!("{show}: cannot repair {f}: {e}"))?;
    }
    let trajectory =
        open::read_text(&dir.join(journal::TRAJECTORY), open::MAX_RECORD_BYTES).map_err(|e| e.to_string())?;
    journal::replace_file(&dir.join(journal::TRAJECTORY), &journal::sort_trajectory(&trajectory))
        .map_err(|e| format!("{show}: cannot rewrite trajectory.csv: {e}"))?;
    if let Ok(cycles) = open::read_text(&dir.join(journal::CYCLES), open::MAX_RECORD_BYTES) {
        journal::replace_file(&dir.join(journal::CYCLES), &journal::sort_cycles(&cycles))
            .map_err(|e| format!("{show}: cannot rewrite cycles.csv: {e}"))?;
    }
    let disk = OnDisk::read(dir).map_err(|e| format!("{show}: {e}"))?;
    let fig = outputs::Figures::of(&scene, &disk);
    let ending = Ending { outcome: REBUILT.into(), exit_code: None, reached_goal: fig.in_goal };
    outputs::write_summary(dir, &scene, &Heard::default(), &ending, disk.last_end_s, &restarts(dir))
        .map_err(|e| format!("{show}: cannot write the summary: {e}"))?;
    drop(held);
    Ok(Rebuilt { cycles: disk.rows.len(), contiguous: disk.contiguous(), reached_goal: fig.in_goal, cost: fig.cost })
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_bus::{CycleRecord, Header, Report, Vector};
    use aura_bus::{FALLBACK_LATE_REPLANNER, FLAG_SAFE_HOLD, SOURCE_OPTIMISED};

    fn scratch(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("aura-rebuild-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn scene() -> Scene {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/scenes/car_two_routes.toml");
        Scene::load(path).expect("shipped scene")
    }

    #[test]
    fn a_run_whose_supervisor_died_gets_its_summary_from_the_rows_on_disk() {
        let dir = scratch("died");
        let scene = scene();
        std::fs::write(dir.join("scene.json"), scene.to_json()).unwrap();
        let mut j = journal::Journal::create(&dir, 3, 2, 0).unwrap();
        let s = &scene.start;
        let at = |k: u64, x: f64, fallbacks: u32| CycleRecord {
            header: Header { cycle: k, ..Header::default() },
            observed: Vector::from_slice(&[s[0] + x, s[1], s[2]]),
            nominal: Vector::from_slice(&[s[0] + x, s[1] + 0.5, s[2]]),
            control: Vector::from_slice(&[1.0, 0.0]),
            plan: 0,
            source: SOURCE_OPTIMISED,
            fallbacks,
            seq: 1,
            last_input_ns: 0,
            decided_ns: 0,
        };
        j.records(&[at(1, 1.0, 0), at(2, 2.0, FALLBACK_LATE_REPLANNER), at(3, 3.0, 0)]).unwrap();
        let hold = Report {
            header: Header { cycle: 2, sender: Module::Executor as u32, ..Header::default() },
            flags: FLAG_SAFE_HOLD,
            end_ns: 4_000_000_000,
            ..Report::default()
        };
        j.reports(&[hold]).unwrap();
        std::fs::write(
            dir.join("processes.csv"),
            "module,pid,program,args\nbridge,1,/b,\"'a\nreplanner,b'\"\nreplanner,2,/r,\nreplanner,3,/r,\n",
        )
        .unwrap();
        // Killed: the journal is never finished, and the last line is torn.
        drop(j);
        use std::io::Write;
        std::fs::OpenOptions::new()
            .append(true)
            .open(dir.join("trajectory.csv"))
            .unwrap()
            .write_all(b"4,0,0,0,1.2")
            .unwrap();
        let r = rebuild(&dir).expect("rebuilt");
        assert_eq!(r.cycles, 3);
        assert!(r.contiguous && !r.reached_goal);
        let w = outputs::distance(&scene, s, &[s[0] + 1.0, s[1], s[2]]).unwrap();
        assert!((r.cost - 3.0 * w).abs() < 1e-9, "cost {}", r.cost);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        assert_eq!(summary["outcome"], REBUILT);
        assert_eq!(summary["cycles"], 3);
        assert!(summary["exit_code"].is_null() && summary["offline_s"].is_null());
        assert_eq!(summary["fallback_counts"]["late_replanner"], 1);
        assert_eq!(summary["fallback_counts"]["safe_hold"], 1);
        assert_eq!(summary["fallbacks"], 2);
        assert_eq!(summary["service_restarts"]["replanner"], 1);
        assert_eq!(summary["wall_time_s"], 4.0);
        assert!((summary["mean_tracking_error"].as_f64().unwrap() - 0.5 * w).abs() < 1e-9);
        assert!(std::fs::read_to_string(dir.join("picture.svg")).unwrap().contains("3 cycles"));
        assert!(std::fs::read_to_string(dir.join("trajectory.csv")).unwrap().ends_with('\n'), "torn line dropped");
        // Once rebuilt (or finished), it is not rebuilt again.
        assert!(rebuild(&dir).unwrap_err().contains("already has a summary.json"));
        assert!(rebuild(&dir.join("nothing")).unwrap_err().contains("no trajectory.csv"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
