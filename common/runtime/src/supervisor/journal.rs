//! The run's records on disk as they happen: every cycle record is appended to
//! trajectory.csv and every report to cycles.csv the moment the supervisor takes it off the
//! bus (one `write` per batch, no user-space buffer), so a supervisor killed outright loses
//! at most what it had not yet taken. Also the readers of those files (for the summary at
//! the end, and for `aura trace --rebuild` of a run whose supervisor died) and the CSV
//! quoting of processes.csv.
use super::outputs::{cycles_row, trajectory_header, trajectory_row, CYCLES_HEADER};
use aura_bus::*;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

pub const TRAJECTORY: &str = "trajectory.csv";
pub const CYCLES: &str = "cycles.csv";

/// The two append-only record files of a live run.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    trajectory: File,
    cycles: File,
    t0_ns: u64,
    /// The last cycle appended to trajectory.csv; whether every row came in order, once.
    last_cycle: Option<u64>,
    in_order: bool,
    rows: u64,
    buf: String,
}

fn create(path: &Path) -> std::io::Result<File> {
    OpenOptions::new().create(true).write(true).truncate(true).mode(0o600).open(path)
}

impl Journal {
    /// Creates trajectory.csv (header for `nx` states and `nu` controls) and cycles.csv in
    /// `dir`; `t0_ns` is the supervisor's start (cycles.csv times are relative to it).
    pub fn create(dir: &Path, nx: usize, nu: usize, t0_ns: u64) -> std::io::Result<Journal> {
        let mut trajectory = create(&dir.join(TRAJECTORY))?;
        trajectory.write_all(trajectory_header(nx, nu).as_bytes())?;
        let mut cycles = create(&dir.join(CYCLES))?;
        cycles.write_all(CYCLES_HEADER.as_bytes())?;
        Ok(Journal {
            dir: dir.to_path_buf(),
            trajectory,
            cycles,
            t0_ns,
            last_cycle: None,
            in_order: true,
            rows: 0,
            buf: String::new(),
        })
    }

    /// Appends cycle records (already checked) to trajectory.csv, in one write.
    pub fn records(&mut self, records: &[CycleRecord]) -> std::io::Result<()> {
        if records.is_empty() {
            return Ok(());
        }
        self.buf.clear();
        for r in records {
            let k = r.header.cycle;
            if self.last_cycle.is_some_and(|last| k <= last) {
                self.in_order = false;
            }
            self.last_cycle = Some(self.last_cycle.map_or(k, |l| l.max(k)));
            self.rows += 1;
            self.buf.push_str(&trajectory_row(k, r));
        }
        self.trajectory.write_all(self.buf.as_bytes())
    }

    /// Appends reports to cycles.csv (arrival order), in one write.
    pub fn reports(&mut self, reports: &[Report]) -> std::io::Result<()> {
        if reports.is_empty() {
            return Ok(());
        }
        self.buf.clear();
        for r in reports {
            self.buf.push_str(&cycles_row(r, self.t0_ns));
        }
        self.cycles.write_all(self.buf.as_bytes())
    }

    /// The run directory the records are in.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Rows appended to trajectory.csv so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// At a normal end: trajectory.csv rewritten in cycle order (one row per cycle) if the
    /// records did not come in order, and cycles.csv sorted by cycle, module and span.
    pub fn finish(self) -> std::io::Result<()> {
        let Journal { dir, trajectory, cycles, in_order, .. } = self;
        trajectory.sync_data()?;
        cycles.sync_data()?;
        drop((trajectory, cycles));
        if !in_order {
            let path = dir.join(TRAJECTORY);
            let text = read_record_file(&path)?;
            replace_file(&path, &sort_trajectory(&text))?;
        }
        let path = dir.join(CYCLES);
        let text = read_record_file(&path)?;
        replace_file(&path, &sort_cycles(&text))
    }
}

/// A record file's text, read only from a regular file of at most 1 GiB (a FIFO or a
/// device put in its place is refused, never waited on or read without end).
fn read_record_file(path: &Path) -> std::io::Result<String> {
    aura_model::open::read_text(path, aura_model::open::MAX_RECORD_BYTES)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))
}

/// Writes `text` to a temporary file beside `path`, then renames it over `path`: `path`
/// is whole or as it was, and a failed write (a full disk) leaves no temporary behind.
pub fn replace_file(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    let written = create(&tmp).and_then(|mut f| {
        f.write_all(text.as_bytes())?;
        f.sync_data()
    });
    let done = written.and_then(|()| std::fs::rename(&tmp, path));
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

/// The complete lines of `text` (a last line without its newline was cut short by a kill).
fn complete_lines(text: &str) -> impl Iterator<Item = &str> {
    let end = text.rfind('\n').map(|i| i + 1).unwrap_or(0);
    text[..end].lines()
}

/// trajectory.csv text in cycle order, one row per cycle (the last one written wins).
pub fn sort_trajectory(text: &str) -> String {
    let mut lines = complete_lines(text);
    let Some(header) = lines.next() else { return String::new() };
    let mut rows: BTreeMap<u64, &str> = BTreeMap::new();
    for l in lines {
        if let Some(k) = l.split(',').next().and_then(|k| k.parse().ok()) {
            rows.insert(k, l);
        }
    }
    let mut out = format!("{header}\n");
    for l in rows.values() {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// The sort key of a cycles.csv row: cycle, sending module, span kind, start (the order
/// the supervisor wrote at exit before records went to disk as they came).
type CyclesKey = (u64, u32, u32, f64);

fn cycles_key(line: &str) -> CyclesKey {
    let mut f = line.split(',');
    let cycle = f.next().and_then(|c| c.parse().ok()).unwrap_or(u64::MAX);
    let module = f.next().unwrap_or("");
    let module = (0..16).find(|&m| Module::from_u32(m).is_some_and(|x| x.name() == module)).unwrap_or(u32::MAX);
    let what = f.next().unwrap_or("");
    let what = (0..64).find(|&w| what_name(w) == what).unwrap_or(u32::MAX);
    let start = f.next().and_then(|s| s.parse().ok()).unwrap_or(f64::INFINITY);
    (cycle, module, what, start)
}

/// cycles.csv text sorted by cycle, module, span and start; a cut-short last line dropped.
pub fn sort_cycles(text: &str) -> String {
    let mut lines = complete_lines(text);
    let Some(header) = lines.next() else { return String::new() };
    let mut rows: Vec<(CyclesKey, &str)> = lines.map(|l| (cycles_key(l), l)).collect();
    rows.sort_by(|a, b| (a.0 .0, a.0 .1, a.0 .2).cmp(&(b.0 .0, b.0 .1, b.0 .2)).then(a.0 .3.total_cmp(&b.0 .3)));
    let mut out = format!("{header}\n");
    for (_, l) in rows {
        out.push_str(l);
        out.push('\n');
    }
    out
}

/// One row of trajectory.csv read back.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryRow {
    pub cycle: u64,
    pub plan: u32,
    pub source: u32,
    pub fallbacks: u32,
    /// Observed state, nominal state, control, in that order.
    pub values: Vec<f64>,
}

/// What a run directory holds on disk: its trajectory rows (in cycle order, one per cycle)
/// and the figures cycles.csv gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OnDisk {
    pub rows: Vec<TrajectoryRow>,
    /// Rows that could not be read (a line cut short by a kill, a malformed number).
    pub bad_rows: usize,
    /// Reports with the executor's safe-hold flag.
    pub safe_holds: u64,
    /// The latest end of any span in cycles.csv (seconds since the supervisor's start).
    pub last_end_s: f64,
    /// The bridge's answers against their due times (the executor's answer rows).
    pub answers: Answers,
}

/// The bridge's answers as cycles.csv has them (realtime; none in lockstep).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Answers {
    /// Answer rows.
    pub count: u64,
    /// Those flagged late (more than `bridge_timing.late` of an interval past due).
    pub late: u64,
    /// The first and the last cycle answered late.
    pub first_late: Option<u64>,
    pub last_late: Option<u64>,
    /// The largest lateness of any answer (0 when every one was on time), ms, and its cycle.
    pub max_lateness_ms: f64,
    pub max_cycle: Option<u64>,
}

impl Answers {
    fn add(&mut self, cycle: u64, lateness_ms: f64, late: bool) {
        self.count += 1;
        if late {
            self.late += 1;
            self.first_late = Some(self.first_late.map_or(cycle, |c| c.min(cycle)));
            self.last_late = Some(self.last_late.map_or(cycle, |c| c.max(cycle)));
        }
        if lateness_ms > self.max_lateness_ms {
            self.max_lateness_ms = lateness_ms;
            self.max_cycle = Some(cycle);
        }
    }
}

impl OnDisk {
    /// Reads trajectory.csv (required) and cycles.csv (optional) of `dir`.
    pub fn read(dir: &Path) -> std::io::Result<OnDisk> {
        let trajectory = read_record_file(&dir.join(TRAJECTORY))?;
        let mut out = OnDisk::default();
        let mut rows: BTreeMap<u64, TrajectoryRow> = BTreeMap::new();
        for line in complete_lines(&trajectory).skip(1) {
            match parse_trajectory_row(line) {
                Some(r) => {
                    rows.insert(r.cycle, r);
                }
                None => out.bad_rows += 1,
            }
        }
        out.rows = rows.into_values().collect();
        if let Ok(cycles) = read_record_file(&dir.join(CYCLES)) {
            let mut lines = complete_lines(&cycles);
            let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
            let col = |n: &str| header.iter().position(|h| *h == n);
            if let (Some(flags), Some(end), Some(module), Some(what), Some(took)) =
                (col("flags"), col("end_s"), col("module"), col("what"), col("duration_us"))
            {
                for l in lines {
                    let f: Vec<&str> = l.split(',').collect();
                    if f.get(module) == Some(&"executor") && f.get(what) == Some(&"answer") {
                        let cycle = f.first().and_then(|x| x.parse::<u64>().ok());
                        let us = f.get(took).and_then(|x| x.parse::<f64>().ok()).filter(|x| x.is_finite());
                        let bits = f.get(flags).and_then(|x| x.parse::<u32>().ok());
                        if let (Some(cycle), Some(us), Some(bits)) = (cycle, us, bits) {
                            out.answers.add(cycle, us * 1e-3, bits & FLAG_LATE != 0);
                        }
                    }
                    // Only the executor's work rows flag holds (a refusal row's flags are the
                    // refused message's claimed sender).
                    let hold_row = f.get(module) == Some(&"executor") && f.get(what) == Some(&"work");
                    if let Some(v) = f.get(flags).and_then(|x| x.parse::<u32>().ok()).filter(|_| hold_row) {
                        if v & FLAG_SAFE_HOLD != 0 {
                            out.safe_holds += 1;
                        }
                    }
                    if let Some(e) = f.get(end).and_then(|x| x.parse::<f64>().ok()).filter(|e| e.is_finite()) {
                        out.last_end_s = out.last_end_s.max(e);
                    }
                }
            }
        }
        Ok(out)
    }

    /// Whether the rows are cycles 1, 2, …, n without a gap.
    pub fn contiguous(&self) -> bool {
        self.rows.iter().enumerate().all(|(i, r)| r.cycle == i as u64 + 1)
    }
}

fn parse_trajectory_row(line: &str) -> Option<TrajectoryRow> {
    let mut f = line.split(',');
    let cycle = f.next()?.parse().ok()?;
    let plan = f.next()?.parse().ok()?;
    let source = f.next()?.parse().ok()?;
    let fallbacks = f.next()?.parse().ok()?;
    let values = f.map(|x| x.parse::<f64>().ok()).collect::<Option<Vec<f64>>>()?;
    Some(TrajectoryRow { cycle, plan, source, fallbacks, values })
}

/// One CSV field: quoted (with `"` doubled) when it holds a comma, a quote, a line break or
/// leading/trailing space; as is otherwise.
pub fn csv_field(s: &str) -> Cow<'_, str> {
    let needs = s.contains([',', '"', '\n', '\r']) || s.starts_with(' ') || s.ends_with(' ');
    if needs {
        Cow::Owned(format!("\"{}\"", s.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(s)
    }
}

/// The records of CSV text as [`csv_field`] writes them (a quoted field may hold commas,
/// quotes and line breaks).
pub fn csv_records(text: &str) -> Vec<Vec<String>> {
    let (mut out, mut record, mut field) = (Vec::new(), Vec::new(), String::new());
    let (mut quoted, mut chars) = (false, text.chars().peekable());
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                field.push('"');
            }
            (true, '"') => quoted = false,
            (true, c) => field.push(c),
            (false, '"') if field.is_empty() => quoted = true,
            (false, ',') => record.push(std::mem::take(&mut field)),
            (false, '\n') => {
                record.push(std::mem::take(&mut field));
                out.push(std::mem::take(&mut record));
            }
            (false, '\r') => {}
            (false, c) => field.push(c),
        }
    }
    if !field.is_empty() || !record.is_empty() {
        record.push(field);
        out.push(record);
    }
    out
}

/// One word of a command line as a POSIX shell reads it back: as is when it holds only
/// safe characters, single-quoted otherwise (`'` written `'\''`).
pub fn shell_word(s: &str) -> Cow<'_, str> {
    let safe = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+@%,".contains(c));
    if safe {
        Cow::Borrowed(s)
    } else {
        Cow::Owned(format!("'{}'", s.replace('\'', "'\\''")))
    }
}

/// The header line of processes.csv.
pub const PROCESSES_HEADER: &str = "module,pid,program,args\n";

/// One processes.csv row: the program path and the argument list (shell words joined by
/// spaces) are CSV fields, quoted where needed.
pub fn processes_row(module: &str, pid: u32, program: &Path, args: &[String]) -> String {
    let program = program.to_string_lossy();
    let argv = args.iter().map(|a| shell_word(a).into_owned()).collect::<Vec<_>>().join(" ");
    format!("{},{pid},{},{}\n", csv_field(module), csv_field(&program), csv_field(&argv))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(k: u64) -> CycleRecord {
        CycleRecord {
            header: Header { cycle: k, ..Header::default() },
            observed: Vector::from_slice(&[k as f64, 0.5, -1e-9]),
            nominal: Vector::from_slice(&[k as f64, 0.25, 3.0]),
            control: Vector::from_slice(&[1.0, f64::MIN_POSITIVE]),
            plan: 0,
            source: SOURCE_PLANNER,
            fallbacks: FALLBACK_LATE_OPTIMISER,
            seq: 1,
            last_input_ns: 0,
            decided_ns: 0,
        }
    }

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("aura-journal-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn every_record_is_on_disk_as_soon_as_it_is_appended_and_reads_back_bit_exact() {
        let dir = scratch("append");
        let mut j = Journal::create(&dir, 3, 2, 0).unwrap();
        j.records(&[record(1), record(2)]).unwrap();
        // Not finished (as if the supervisor were killed now): the rows are already there.
        let text = std::fs::read_to_string(dir.join(TRAJECTORY)).unwrap();
        let mut map = BTreeMap::new();
        map.insert(1, record(1));
        map.insert(2, record(2));
        assert_eq!(text, super::super::outputs::trajectory_csv(&map, 3, 2), "the same bytes as the file at exit");
        j.records(&[record(3)]).unwrap();
        let disk = OnDisk::read(&dir).unwrap();
        assert_eq!(disk.rows.iter().map(|r| r.cycle).collect::<Vec<_>>(), [1, 2, 3]);
        assert!(disk.contiguous());
        assert_eq!(disk.rows[2].values[2], -1e-9);
        assert_eq!(disk.rows[2].values[7], f64::MIN_POSITIVE);
        assert_eq!(j.rows(), 3);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_line_cut_short_by_a_kill_is_not_read_and_out_of_order_rows_are_sorted_at_the_end() {
        let dir = scratch("torn");
        let mut j = Journal::create(&dir, 3, 2, 0).unwrap();
        j.records(&[record(2), record(1), record(2)]).unwrap();
        let rep = Report {
            header: Header { cycle: 1, sender: Module::Executor as u32, ..Header::default() },
            ..Default::default()
        };
        let late = Report { header: Header { cycle: 0, ..rep.header }, what: HOP_COMMAND, ..rep };
        j.reports(&[rep, late]).unwrap();
        j.finish().unwrap();
        let text = std::fs::read_to_string(dir.join(TRAJECTORY)).unwrap();
        assert_eq!(cycles_of(&text), [1, 2]);
        let cycles = std::fs::read_to_string(dir.join(CYCLES)).unwrap();
        let first: Vec<&str> = cycles.lines().map(|l| l.split(',').next().unwrap()).collect();
        assert_eq!(first, ["cycle", "0", "1"]);
        // A torn last line, as a kill in the middle of a write would leave.
        let mut f = OpenOptions::new().append(true).open(dir.join(TRAJECTORY)).unwrap();
        f.write_all(b"3,0,1,0,1.5,2").unwrap();
        let disk = OnDisk::read(&dir).unwrap();
        assert_eq!(disk.rows.len(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn cycles_of(text: &str) -> Vec<u64> {
        text.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect()
    }

    #[test]
    fn processes_rows_quote_what_would_split_a_field() {
        let row = processes_row(
            "bridge",
            42,
            Path::new("/tmp/my, \"odd\" dir/br"),
            &["--run-dir".into(), "/a b/c".into(), "it's".into(), "".into(), "x\ny".into()],
        );
        assert_eq!(row, "bridge,42,\"/tmp/my, \"\"odd\"\" dir/br\",\"--run-dir '/a b/c' 'it'\\''s' '' 'x\ny'\"\n");
        assert_eq!(
            processes_row("executor", 7, Path::new("/bin/x"), &["--run-id".into(), "9".into()]),
            "executor,7,/bin/x,--run-id 9\n"
        );
        assert_eq!(csv_field("plain"), "plain");
        let rows = csv_records(&format!("{PROCESSES_HEADER}{row}"));
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1][2], "/tmp/my, \"odd\" dir/br");
        assert!(rows[1][3].ends_with("'x\ny'"));
        assert_eq!(csv_field(" lead"), "\" lead\"");
    }
}
