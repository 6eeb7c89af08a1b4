//! The run's records on disk as they happen: every cycle record is appended to
//! trajectory.csv and every report to cycles.csv the moment the supervisor takes it off the
//! bus (one `write` per batch, no user-space buffer), so a supervisor killed outright loses
//! at most what it had not yet taken. Also the readers of those files (for the summary at
//! the end, and for `aura trace --rebuild` of a run whose supervisor died) and of
//! processes.csv. Every file is written and read with the `csv` crate.
use super::outputs::{csv_text, csv_writer, trajectory_header, write_cycles_row, write_trajectory_row, CYCLES_HEADER};
use aura_bus::*;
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
    /// The batch being written.
    buf: Vec<u8>,
}

fn create(path: &Path) -> std::io::Result<File> {
    OpenOptions::new().create(true).write(true).truncate(true).mode(0o600).open(path)
}

impl Journal {
    /// Creates trajectory.csv (header for `nx` states and `nu` controls) and cycles.csv in
    /// `dir`; `t0_ns` is the supervisor's start (cycles.csv times are relative to it).
    pub fn create(dir: &Path, nx: usize, nu: usize, t0_ns: u64) -> std::io::Result<Journal> {
        let mut trajectory = create(&dir.join(TRAJECTORY))?;
        trajectory.write_all(csv_text_of(trajectory_header(nx, nu)).as_bytes())?;
        let mut cycles = create(&dir.join(CYCLES))?;
        cycles.write_all(csv_text_of(CYCLES_HEADER).as_bytes())?;
        let buf = Vec::new();
        Ok(Journal {
            dir: dir.to_path_buf(),
            trajectory,
            cycles,
            t0_ns,
            last_cycle: None,
            in_order: true,
            rows: 0,
            buf,
        })
    }

    /// Appends cycle records (already checked) to trajectory.csv, in one write.
    pub fn records(&mut self, records: &[CycleRecord]) -> std::io::Result<()> {
        if records.is_empty() {
            return Ok(());
        }
        self.buf.clear();
        let mut w = csv_writer(&mut self.buf);
        for r in records {
            let k = r.header.cycle;
            if self.last_cycle.is_some_and(|last| k <= last) {
                self.in_order = false;
            }
            self.last_cycle = Some(self.last_cycle.map_or(k, |l| l.max(k)));
            self.rows += 1;
            write_trajectory_row(&mut w, k, r)?;
        }
        w.flush()?;
        drop(w);
        self.trajectory.write_all(&self.buf)
    }

    /// Appends reports to cycles.csv (arrival order), in one write.
    pub fn reports(&mut self, reports: &[Report]) -> std::io::Result<()> {
        if reports.is_empty() {
            return Ok(());
        }
        self.buf.clear();
        let mut w = csv_writer(&mut self.buf);
        for r in reports {
            write_cycles_row(&mut w, r, self.t0_ns)?;
        }
        w.flush()?;
        drop(w);
        self.cycles.write_all(&self.buf)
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

/// One record as CSV text, with its newline.
fn csv_text_of<I: IntoIterator<Item = T>, T: AsRef<[u8]>>(record: I) -> String {
    let mut w = csv_writer(Vec::new());
    w.write_record(record).expect("in memory");
    csv_text(w)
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

/// A reader of a record file's complete records; the first record is the header. Rows of
/// another width than the header are read, for the caller to judge.
pub fn csv_reader(text: &str) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new().flexible(true).from_reader(complete_records(text).as_bytes())
}

/// `text` up to the end of its last complete record: one that ends with its newline outside
/// quotes (a kill may cut the last record short anywhere, inside a quoted field too).
fn complete_records(text: &str) -> &str {
    let mut reader = csv::ReaderBuilder::new().has_headers(false).flexible(true).from_reader(text.as_bytes());
    let (mut record, mut start, mut end) = (csv::ByteRecord::new(), 0, 0);
    while reader.read_byte_record(&mut record).unwrap_or(false) {
        let next = reader.position().byte() as usize;
        let span = &text.as_bytes()[start..next];
        // A quote inside a field is doubled: a record closed outside quotes has an even count.
        if span.ends_with(b"\n") && span.iter().filter(|&&b| b == b'"').count() % 2 == 0 {
            end = next;
        }
        start = next;
    }
    &text[..end]
}

/// The header and the rows of a record file's text; `None` when it has no complete line.
fn header_and_rows(text: &str) -> Option<(csv::StringRecord, Vec<csv::StringRecord>)> {
    let mut r = csv_reader(text);
    let header = r.headers().ok().filter(|h| !h.is_empty())?.clone();
    Some((header, r.records().filter_map(Result::ok).collect()))
}

/// `header` and `rows` as CSV text.
fn csv_of<'a>(header: &'a csv::StringRecord, rows: impl IntoIterator<Item = &'a csv::StringRecord>) -> String {
    let mut w = csv_writer(Vec::new());
    for r in std::iter::once(header).chain(rows) {
        w.write_record(r).expect("in memory");
    }
    csv_text(w)
}

/// trajectory.csv text in cycle order, one row per cycle (the last one written wins).
pub fn sort_trajectory(text: &str) -> String {
    let Some((header, rows)) = header_and_rows(text) else { return String::new() };
    let mut by_cycle: BTreeMap<u64, csv::StringRecord> = BTreeMap::new();
    for r in rows {
        if let Some(k) = r.get(0).and_then(|k| k.parse().ok()) {
            by_cycle.insert(k, r);
        }
    }
    csv_of(&header, by_cycle.values())
}

/// The sort key of a cycles.csv row: cycle, sending module, span kind, start (the order
/// the supervisor wrote at exit before records went to disk as they came).
type CyclesKey = (u64, u32, u32, f64);

fn cycles_key(row: &csv::StringRecord) -> CyclesKey {
    let mut f = row.iter();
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
    let Some((header, rows)) = header_and_rows(text) else { return String::new() };
    let mut rows: Vec<(CyclesKey, csv::StringRecord)> = rows.into_iter().map(|r| (cycles_key(&r), r)).collect();
    rows.sort_by(|a, b| (a.0 .0, a.0 .1, a.0 .2).cmp(&(b.0 .0, b.0 .1, b.0 .2)).then(a.0 .3.total_cmp(&b.0 .3)));
    csv_of(&header, rows.iter().map(|r| &r.1))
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
        for row in csv_reader(&trajectory).records() {
            match row.ok().as_ref().and_then(parse_trajectory_row) {
                Some(r) => {
                    rows.insert(r.cycle, r);
                }
                None => out.bad_rows += 1,
            }
        }
        out.rows = rows.into_values().collect();
        if let Ok(cycles) = read_record_file(&dir.join(CYCLES)) {
            let mut reader = csv_reader(&cycles);
            let header = reader.headers().cloned().unwrap_or_default();
            let col = |n: &str| header.iter().position(|h| h == n);
            if let (Some(flags), Some(end), Some(module), Some(what), Some(took)) =
                (col("flags"), col("end_s"), col("module"), col("what"), col("duration_us"))
            {
                for f in reader.records().filter_map(Result::ok) {
                    if f.get(module) == Some("executor") && f.get(what) == Some("answer") {
                        let cycle = f.get(0).and_then(|x| x.parse::<u64>().ok());
                        let us = f.get(took).and_then(|x| x.parse::<f64>().ok()).filter(|x| x.is_finite());
                        let bits = f.get(flags).and_then(|x| x.parse::<u32>().ok());
                        if let (Some(cycle), Some(us), Some(bits)) = (cycle, us, bits) {
                            out.answers.add(cycle, us * 1e-3, bits & FLAG_LATE != 0);
                        }
                    }
                    // Only the executor's work rows flag holds (a refusal row's flags are the
                    // refused message's claimed sender).
                    let hold_row = f.get(module) == Some("executor") && f.get(what) == Some("work");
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

fn parse_trajectory_row(row: &csv::StringRecord) -> Option<TrajectoryRow> {
    let mut f = row.iter();
    let cycle = f.next()?.parse().ok()?;
    let plan = f.next()?.parse().ok()?;
    let source = f.next()?.parse().ok()?;
    let fallbacks = f.next()?.parse().ok()?;
    let values = f.map(|x| x.parse::<f64>().ok()).collect::<Option<Vec<f64>>>()?;
    Some(TrajectoryRow { cycle, plan, source, fallbacks, values })
}

/// The columns of processes.csv.
pub const PROCESSES_HEADER: [&str; 4] = ["module", "pid", "program", "args"];

/// One processes.csv record (`header` first when the file is new): the argument list is one
/// field, the arguments as a POSIX shell reads them back (the `shlex` crate's quoting), so
/// a row can be pasted into a shell.
pub fn processes_row(header: bool, module: &str, pid: u32, program: &Path, args: &[String]) -> String {
    let argv = shlex::try_join(args.iter().map(String::as_str)).unwrap_or_else(|_| {
        // A NUL byte cannot be an argument of a started process: never seen in practice.
        args.join(" ")
    });
    let mut w = csv_writer(Vec::new());
    if header {
        w.write_record(PROCESSES_HEADER).expect("in memory");
    }
    w.write_record([module.to_string(), pid.to_string(), program.to_string_lossy().into_owned(), argv])
        .expect("in memory");
    csv_text(w)
}

/// One process the supervisor started, as processes.csv has it.
#[derive(Debug, Clone, PartialEq)]
pub struct Process {
    pub module: String,
    pub pid: u32,
    pub program: String,
    /// The argument list as shell words ([`Process::argv`] splits it).
    pub args: String,
}

impl Process {
    /// The arguments one by one (none when the field is not shell words).
    pub fn argv(&self) -> Vec<String> {
        shlex::split(&self.args).unwrap_or_default()
    }
}

/// The processes of processes.csv text, in the order they were started (a row cut short
/// or not of this shape is skipped).
pub fn read_processes(text: &str) -> Vec<Process> {
    csv_reader(text)
        .records()
        .filter_map(|r| {
            let r = r.ok()?;
            let [module, pid, program, args] = [0, 1, 2, 3].map(|i| r.get(i).unwrap_or_default().to_string());
            Some(Process { module, pid: pid.parse().ok()?, program, args }).filter(|_| r.len() == 4)
        })
        .collect()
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
        assert!(cycles.starts_with("cycle,module,"), "{cycles}");
        assert_eq!(cycles_of(&cycles), [0, 1]);
        // A torn last line, as a kill in the middle of a write would leave.
        let mut f = OpenOptions::new().append(true).open(dir.join(TRAJECTORY)).unwrap();
        f.write_all(b"3,0,1,0,1.5,2").unwrap();
        let disk = OnDisk::read(&dir).unwrap();
        assert_eq!(disk.rows.len(), 2);
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn cycles_of(text: &str) -> Vec<u64> {
        csv_reader(text).records().map(|r| r.unwrap()[0].parse().unwrap()).collect()
    }

    #[test]
    fn processes_rows_quote_what_would_split_a_field_and_read_back() {
        let args: Vec<String> = ["--run-dir", "/a b/c", "it's", "", "x\ny", " lead"].map(String::from).into();
        let row = processes_row(true, "bridge", 42, Path::new("/tmp/my, \"odd\" dir/br"), &args);
        assert!(row.starts_with("module,pid,program,args\nbridge,42,\"/tmp/my, \"\"odd\"\" dir/br\","), "{row}");
        assert_eq!(
            processes_row(false, "executor", 7, Path::new("/bin/x"), &["--run-id".into(), "9".into()]),
            "executor,7,/bin/x,--run-id 9\n"
        );
        let rows = read_processes(&row);
        assert_eq!(rows.len(), 1);
        assert_eq!((rows[0].module.as_str(), rows[0].pid), ("bridge", 42));
        assert_eq!(rows[0].program, "/tmp/my, \"odd\" dir/br");
        assert_eq!(rows[0].argv(), args);
        // A row cut short by a kill is not read, also where the cut follows a line break in
        // a quoted field.
        assert_eq!(read_processes(&row[..row.len() - 1]), []);
        let inside = row.find("'x\n").unwrap() + 3;
        assert_eq!(read_processes(&row[..inside]), []);
    }
}
