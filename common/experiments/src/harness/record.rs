//! trials.csv: one row per finished trial, appended and flushed as each trial ends, so an
//! interrupted experiment keeps every trial it finished and resumes after the last one.
//! The summary is always recomputed from this file, never from memory. Written and read
//! with the `csv` crate (a field is quoted only where a comma, a quote or a line break
//! needs it).
use super::cells::Cell;
use super::{HarnessConfig, HarnessError};
use crate::csv_text;
use std::io::Write;
use std::path::Path;

/// One trial's outcome, as the run directory's summary.json gave it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRow {
    pub experiment: String,
    pub cell: String,
    pub system: String,
    pub scenario: String,
    pub planner: String,
    pub strategy: String,
    pub t_init_s: f64,
    pub dt_s: f64,
    pub noise_scale: f64,
    pub time_scale: f64,
    pub trial: usize,
    pub seed: u64,
    pub exit_code: i32,
    pub outcome: String,
    pub reached_goal: bool,
    pub cycles: u64,
    /// Executed cost: the sum of distances between consecutive observed states.
    pub cost: f64,
    /// The first plan's cost: the vanilla planner's solution after T_init (NaN: none).
    pub first_plan_cost: f64,
    pub mean_tracking_error: f64,
    /// Wall seconds as measured by the synchroniser.
    pub offline_s: f64,
    pub execution_s: f64,
    pub blocking_replan_s: f64,
    /// Task wall time in plant seconds: (offline + execution + blocking replans) / time_scale.
    pub task_time_s: f64,
    pub fallbacks: u64,
    pub restart_plans: u64,
    pub commit: String,
    pub machine: String,
    /// The trial's run directory, relative to the experiment's.
    pub run_dir: String,
}

/// The columns of trials.csv.
pub const HEADER: [&str; 28] = [
    "experiment",
    "cell",
    "system",
    "scenario",
    "planner",
    "strategy",
    "t_init_s",
    "dt_s",
    "noise_scale",
    "time_scale",
    "trial",
    "seed",
    "exit_code",
    "outcome",
    "reached_goal",
    "cycles",
    "cost",
    "first_plan_cost",
    "mean_tracking_error",
    "offline_s",
    "execution_s",
    "blocking_replan_s",
    "task_time_s",
    "fallbacks",
    "restart_plans",
    "commit",
    "machine",
    "run_dir",
];

impl TrialRow {
    pub fn from_summary(
        c: &HarnessConfig,
        cell: &Cell,
        trial: usize,
        seed: u64,
        exit_code: i32,
        s: &serde_json::Value,
        run_dir: &Path,
    ) -> TrialRow {
        let num = |k: &str| s.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
        let count = |k: &str| s.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        let (offline_s, execution_s, blocking_replan_s) =
            (num("offline_s"), num("execution_s"), num("blocking_replan_s"));
        TrialRow {
            experiment: c.experiment.name().into(),
            cell: cell.id(),
            system: cell.system.clone(),
            scenario: cell.scenario.clone(),
            planner: cell.planner.clone(),
            strategy: cell.strategy.clone(),
            t_init_s: cell.t_init_s,
            dt_s: cell.dt_s,
            noise_scale: cell.noise_scale,
            time_scale: c.time_scale,
            trial,
            seed,
            exit_code,
            outcome: s.get("outcome").and_then(|v| v.as_str()).unwrap_or("unknown").into(),
            reached_goal: s.get("reached_goal").and_then(|v| v.as_bool()).unwrap_or(false),
            cycles: count("cycles"),
            cost: num("cost"),
            first_plan_cost: num("first_plan_cost"),
            mean_tracking_error: num("mean_tracking_error"),
            offline_s,
            execution_s,
            blocking_replan_s,
            task_time_s: (offline_s + execution_s + blocking_replan_s) / c.time_scale,
            fallbacks: count("fallbacks"),
            restart_plans: count("restart_plans"),
            commit: c.commit.clone(),
            machine: c.machine.clone(),
            run_dir: run_dir.display().to_string(),
        }
    }

    fn fields(&self) -> Vec<String> {
        vec![
            self.experiment.clone(),
            self.cell.clone(),
            self.system.clone(),
            self.scenario.clone(),
            self.planner.clone(),
            self.strategy.clone(),
            num(self.t_init_s),
            num(self.dt_s),
            num(self.noise_scale),
            num(self.time_scale),
            self.trial.to_string(),
            self.seed.to_string(),
            self.exit_code.to_string(),
            self.outcome.clone(),
            self.reached_goal.to_string(),
            self.cycles.to_string(),
            num(self.cost),
            num(self.first_plan_cost),
            num(self.mean_tracking_error),
            num(self.offline_s),
            num(self.execution_s),
            num(self.blocking_replan_s),
            num(self.task_time_s),
            self.fallbacks.to_string(),
            self.restart_plans.to_string(),
            self.commit.clone(),
            self.machine.clone(),
            self.run_dir.clone(),
        ]
    }

    /// The CSV record (with its newline).
    pub fn to_csv(&self) -> String {
        csv_text(&[self.fields()])
    }

    /// Reads one CSV record in [`HEADER`]'s order.
    pub fn from_record(f: &csv::StringRecord) -> Result<TrialRow, String> {
        if f.len() != HEADER.len() {
            return Err(format!("{} fields, expected {}", f.len(), HEADER.len()));
        }
        let fl = |i: usize| -> Result<f64, String> {
            match &f[i] {
                "" | "NaN" => Ok(f64::NAN),
                s => s.parse().map_err(|_| format!("field {i}: `{s}` is not a number")),
            }
        };
        let int = |i: usize| -> Result<u64, String> {
            f[i].parse().map_err(|_| format!("field {i}: `{}` is not a count", &f[i]))
        };
        Ok(TrialRow {
            experiment: f[0].to_string(),
            cell: f[1].to_string(),
            system: f[2].to_string(),
            scenario: f[3].to_string(),
            planner: f[4].to_string(),
            strategy: f[5].to_string(),
            t_init_s: fl(6)?,
            dt_s: fl(7)?,
            noise_scale: fl(8)?,
            time_scale: fl(9)?,
            trial: int(10)? as usize,
            seed: int(11)?,
            exit_code: f[12].parse().map_err(|_| format!("field 12: `{}` is not an exit code", &f[12]))?,
            outcome: f[13].to_string(),
            reached_goal: f[14].parse().map_err(|_| format!("field 14: `{}` is not true/false", &f[14]))?,
            cycles: int(15)?,
            cost: fl(16)?,
            first_plan_cost: fl(17)?,
            mean_tracking_error: fl(18)?,
            offline_s: fl(19)?,
            execution_s: fl(20)?,
            blocking_replan_s: fl(21)?,
            task_time_s: fl(22)?,
            fallbacks: int(23)?,
            restart_plans: int(24)?,
            commit: f[25].to_string(),
            machine: f[26].to_string(),
            run_dir: f[27].to_string(),
        })
    }
}

/// Numbers with every digit: the summary recomputed from the file equals the one computed
/// while running.
fn num(v: f64) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v}")
    }
}

/// The rows of DIR/trials.csv (none if it does not exist). A last line cut short by an
/// interruption is dropped (its trial runs again); any other bad line is an error. A trial
/// written twice with the same results counts once (with a warning naming the lines); twice
/// with different results is an error.
pub fn read(path: &Path) -> Result<Vec<TrialRow>, HarnessError> {
    let text = aura_model::open::read_text_if_any(path, aura_model::open::MAX_RECORD_BYTES)
        .map_err(|e| HarnessError::Config(e.to_string()))?;
    let Some(text) = text else { return Ok(Vec::new()) };
    // Every row is written with its newline and synced: a last line without one was cut
    // short by a kill (it may still parse, with a truncated run_dir), and is dropped.
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(complete.as_bytes());
    let mut records = reader.records();
    match records.next() {
        None => return Ok(Vec::new()),
        Some(Ok(h)) if h.iter().eq(HEADER) => {}
        Some(_) => {
            return Err(HarnessError::Config(format!(
                "{}: its header is not the harness's (another tool's file, or an older version)",
                path.display()
            )))
        }
    }
    let mut rows: Vec<TrialRow> = Vec::new();
    // (experiment, cell, trial) → the line and the index of its row.
    let mut seen: std::collections::HashMap<(String, String, usize), (usize, usize)> = Default::default();
    for record in records {
        let f = record.map_err(|e| HarnessError::Config(format!("{}: {e}", path.display())))?;
        // The line the record starts on (a quoted field may hold a line break).
        let line = f.position().map_or(0, |p| p.line() as usize);
        let r = TrialRow::from_record(&f)
            .map_err(|why| HarnessError::Config(format!("{} line {line}: {why}", path.display())))?;
        let key = (r.experiment.clone(), r.cell.clone(), r.trial);
        match seen.get(&key) {
            None => {
                seen.insert(key, (line, rows.len()));
                rows.push(r);
            }
            // Compared as written: NaN costs are equal text.
            Some(&(first, at)) if rows[at].to_csv() == r.to_csv() => {
                let _ = writeln!(
                    std::io::stderr(),
                    "warning: {} line {}: trial {} of cell {} repeats line {first}: counted once",
                    path.display(),
                    line,
                    r.trial,
                    r.cell
                );
            }
            Some(&(first, _)) => {
                return Err(HarnessError::Config(format!(
                    "{} line {}: trial {} of cell {} is also on line {first}, with other results: remove the \
                     wrong one",
                    path.display(),
                    line,
                    r.trial,
                    r.cell
                )))
            }
        }
    }
    Ok(rows)
}

/// Rewrites the file with exactly `rows` (drops a cut-short last line before appending).
pub fn rewrite(path: &Path, rows: &[TrialRow]) -> Result<(), HarnessError> {
    let header = [HEADER.map(String::from).to_vec()];
    let text = csv_text(&header) + &csv_text(&rows.iter().map(TrialRow::fields).collect::<Vec<_>>());
    std::fs::write(path, text).map_err(|e| HarnessError::Io { path: path.to_path_buf(), source: e })
}

/// Appends one row in a single write and flushes it to disk.
pub fn append(path: &Path, row: &TrialRow) -> Result<(), HarnessError> {
    let io = |e| HarnessError::Io { path: path.to_path_buf(), source: e };
    let mut f = std::fs::OpenOptions::new().append(true).create(true).open(path).map_err(io)?;
    f.write_all(row.to_csv().as_bytes()).map_err(io)?;
    f.sync_data().map_err(io)
}

#[cfg(test)]
pub(crate) fn sample_row(cell: &str, strategy: &str, trial: usize, cost: f64, time: f64, goal: bool) -> TrialRow {
    TrialRow {
        experiment: "wall-time".into(),
        cell: cell.into(),
        system: "kinematic_car".into(),
        scenario: "car_two_routes".into(),
        planner: "sst".into(),
        strategy: strategy.into(),
        t_init_s: 5.0,
        dt_s: 1.0,
        noise_scale: 1.0,
        time_scale: 0.1,
        trial,
        seed: trial as u64,
        exit_code: if goal { 0 } else { 3 },
        outcome: if goal { "goal reached" } else { "goal not reached" }.into(),
        reached_goal: goal,
        cycles: 30,
        cost,
        first_plan_cost: cost + 1.0,
        mean_tracking_error: 0.03,
        offline_s: 0.5,
        execution_s: time * 0.1 - 0.5,
        blocking_replan_s: 0.0,
        task_time_s: time,
        fallbacks: 1,
        restart_plans: 0,
        commit: "abc".into(),
        machine: "test, \"2 cores\"".into(),
        run_dir: "runs/x/trial-0/run".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_survive_the_file_with_every_digit() {
        let mut r = sample_row("c", "aura", 3, 17.123456789012345, 31.4, true);
        r.first_plan_cost = f64::NAN;
        let text = r.to_csv();
        let record = csv::ReaderBuilder::new().has_headers(false).from_reader(text.as_bytes()).records().next();
        let back = TrialRow::from_record(&record.unwrap().unwrap()).unwrap();
        assert_eq!(back.cost, r.cost);
        assert!(back.first_plan_cost.is_nan());
        assert_eq!(back.machine, r.machine);
        assert_eq!(format!("{back:?}"), format!("{r:?}"));
    }

    #[test]
    fn a_cut_short_last_line_is_dropped_and_a_bad_middle_line_refused() {
        let dir = std::env::temp_dir().join(format!("aura-harness-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trials.csv");
        let rows = [sample_row("c", "aura", 0, 1.0, 2.0, true), sample_row("c", "aura", 1, 1.0, 2.0, true)];
        rewrite(&path, &rows).unwrap();
        let full = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, &full[..full.len() - 10]).unwrap();
        assert_eq!(read(&path).unwrap().len(), 1);
        let broken = full.replacen("true,30", "maybe,30", 1);
        std::fs::write(&path, broken).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("maybe"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// A fresh directory and the path of its trials.csv.
    fn scratch_csv(tag: &str) -> (std::path::PathBuf, std::path::PathBuf) {
        let dir = std::env::temp_dir().join(format!("aura-harness-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trials.csv");
        (dir, path)
    }

    #[test]
    fn a_repeated_trial_counts_once_and_a_conflicting_one_is_refused() {
        let (dir, path) = scratch_csv("dup");
        let a = sample_row("c", "aura", 0, 1.0, 2.0, true);
        let b = sample_row("c", "aura", 1, 1.0, 2.0, true);
        rewrite(&path, &[a.clone(), b.clone(), a.clone()]).unwrap();
        assert_eq!(read(&path).unwrap(), vec![a.clone(), b]);
        let mut other = a.clone();
        other.cost = 5.0;
        rewrite(&path, &[a, other]).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("also on line 2"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_fifo_or_a_device_as_trials_csv_is_refused() {
        let (dir, path) = scratch_csv("fifo");
        assert!(std::process::Command::new("mkfifo").arg(&path).status().unwrap().success());
        let (tx, rx) = std::sync::mpsc::channel();
        let p = path.clone();
        std::thread::spawn(move || tx.send(read(&p).map_err(|e| e.to_string())));
        let e = rx.recv_timeout(std::time::Duration::from_secs(10)).expect("hung on a FIFO").unwrap_err();
        assert!(e.contains("a FIFO") && e.contains("trials.csv"), "{e}");
        std::fs::remove_file(&path).unwrap();
        std::os::unix::fs::symlink("/dev/zero", &path).unwrap();
        assert!(read(&path).unwrap_err().to_string().contains("a device"));
        std::fs::remove_dir_all(dir).unwrap();
    }
}
