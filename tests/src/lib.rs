//! The harness of the multi-process tests: builds the service binaries once, runs
//! `aura-supervisor` on a scenario in a private directory, and always cleans up: on drop a
//! run kills the supervisor and every child it recorded, then removes the group's files.
//! Every launch gets its own run id, hence its own iceoryx2 prefix: tests run in parallel.
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Once;
use std::time::{Duration, Instant};

/// The service arguments every module gets (`ServiceArgs::to_argv`), as a fixture's
/// command line reads them with clap (beside the fixture's own).
#[derive(Debug, clap::Args)]
pub struct ServiceFlags {
    #[arg(long)]
    pub run_dir: PathBuf,
    #[arg(long)]
    pub run_id: u64,
    #[arg(long)]
    pub prefix: String,
    #[arg(long)]
    pub root: PathBuf,
}

impl From<ServiceFlags> for aura_runtime::service::ServiceArgs {
    fn from(f: ServiceFlags) -> Self {
        aura_runtime::service::ServiceArgs { run_dir: f.run_dir, run_id: f.run_id, prefix: f.prefix, root: f.root }
    }
}

/// Where cargo put this test's binaries (target/<profile>).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.parent().and_then(Path::parent).expect("target/<profile>/deps/..").to_path_buf()
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the repository").to_path_buf()
}

/// Built together in one cargo call, so that every test binary asks for the same feature
/// set and no build undoes another's (the `aura` tool is among them).
const BINARIES: [&str; 8] = [
    "aura",
    "aura-supervisor",
    "aura-executor",
    "aura-replanner",
    "aura-optimiser",
    "aura-synchroniser",
    "aura-sim-bridge",
    "aura-mppi-service",
];

/// Builds the service binaries and the `aura` tool (other packages' binaries are not built
/// for this one's tests).
pub fn build_services() {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        let mut cmd = Command::new(env!("CARGO"));
        cmd.arg("build").current_dir(repo());
        if bin_dir().file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        for s in BINARIES {
            cmd.args(["-p", s]);
        }
        let status = cmd.status().expect("cargo build runs");
        assert!(status.success(), "building the services failed");
    });
}

/// The `aura` command-line tool, built with the services.
pub fn aura_tool() -> PathBuf {
    build_services();
    bin_dir().join("aura")
}

/// A private scratch directory, removed on drop.
#[derive(Debug)]
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(tag: &str) -> Scratch {
        static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("aura-test-{}-{tag}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::env::var_os("AURA_TEST_KEEP").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// A scenario copied with `edits` applied: each (key line prefix, replacement line); the
/// scene path is made absolute. The test-sized lockstep copies in tests/scenarios come
/// first, then the shipped ones in config/scenarios (paper settings, realtime).
pub fn scenario(base: &str, edits: &[(&str, &str)], into: &Path) -> PathBuf {
    let test_sized = repo().join("tests/scenarios").join(base);
    let src = if test_sized.exists() { test_sized } else { repo().join("config/scenarios").join(base) };
    let mut text = std::fs::read_to_string(&src).expect("scenario");
    let scene_dir = repo().join("config/scenes");
    for prefix in ["scene = \"../scenes/", "scene = \"../../config/scenes/"] {
        text = text.replace(prefix, &format!("scene = \"{}/", scene_dir.display()));
    }
    for (key, line) in edits {
        let mut done = false;
        text = text
            .lines()
            .map(|l| {
                if !done && l.trim_start().starts_with(key) {
                    done = true;
                    line.to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        assert!(done, "no line starting with `{key}` in {base}");
    }
    let path = into.join(base);
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// A running (or finished) `aura-supervisor`.
#[derive(Debug)]
pub struct Run {
    pub out: PathBuf,
    child: Option<Child>,
    pub status: Option<ExitStatus>,
    pub stderr_path: PathBuf,
}

impl Run {
    /// Starts the supervisor on `scenario`, writing into `out`.
    pub fn start(scenario: &Path, out: &Path) -> Run {
        build_services();
        let stderr_path = out.with_extension("stderr");
        let err = std::fs::File::create(&stderr_path).expect("stderr file");
        let child = Command::new(bin_dir().join("aura-supervisor"))
            .arg(scenario)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .expect("aura-supervisor starts");
        Run { out: out.to_path_buf(), child: Some(child), status: None, stderr_path }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// Waits for the supervisor to exit; panics (after cleaning up) past `limit`.
    pub fn wait(&mut self, limit: Duration) -> ExitStatus {
        let until = Instant::now() + limit;
        loop {
            if let Some(s) = self.child.as_mut().and_then(|c| c.try_wait().expect("try_wait")) {
                self.child = None;
                self.status = Some(s);
                return s;
            }
            if let Some(s) = self.status {
                return s;
            }
            assert!(Instant::now() < until, "the run did not end within {limit:?}: {}", self.stderr());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    pub fn file(&self, name: &str) -> String {
        std::fs::read_to_string(self.out.join(name)).unwrap_or_else(|e| panic!("{name}: {e}\n{}", self.stderr()))
    }

    /// (module, pid, program, args) of every process the supervisor started, in order
    /// (processes.csv: a header, then CSV rows; args is the argument list as shell words).
    pub fn processes(&self) -> Vec<(String, u32, String, String)> {
        let text = std::fs::read_to_string(self.out.join("processes.csv")).unwrap_or_default();
        read_processes(&text).into_iter().map(|p| (p.module, p.pid, p.program, p.args)).collect()
    }

    /// The latest pid of `module`, once the supervisor started it.
    pub fn pid_of(&self, module: &str) -> Option<u32> {
        self.processes().into_iter().rev().find(|p| p.0 == module).map(|p| p.1)
    }

    /// The value of `flag` in the children's arguments.
    fn child_arg(&self, flag: &str) -> Option<String> {
        let p = self.processes();
        let args = shell_words(&p.first()?.3);
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if a == flag {
                return it.next().cloned();
            }
        }
        None
    }

    /// The group's iceoryx2 prefix (from the children's arguments).
    pub fn prefix(&self) -> Option<String> {
        self.child_arg("--prefix")
    }

    /// Waits until `module`'s log contains `needle`.
    pub fn wait_for_log(&self, module: &str, needle: &str, limit: Duration) {
        let until = Instant::now() + limit;
        let path = self.out.join("logs").join(format!("{module}.log"));
        while !std::fs::read_to_string(&path).unwrap_or_default().contains(needle) {
            assert!(Instant::now() < until, "`{needle}` never appeared in {}", path.display());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// The supervisor's own readers of what it writes: processes.csv, and any record file's
/// complete records (the header first).
pub use aura_runtime::supervisor::journal::{csv_reader, read_processes};

/// The words of a command line in POSIX shell quoting, as processes.csv writes argument
/// lists (the `shlex` crate's reading).
pub fn shell_words(line: &str) -> Vec<String> {
    shlex::split(line).unwrap_or_else(|| panic!("not shell words: {line}"))
}

/// A record file's text as its header and rows of fields, every row as wide as the header.
pub fn csv_table(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv_reader(text);
    let header: Vec<String> = r.headers().expect("a header").iter().map(String::from).collect();
    let rows: Vec<Vec<String>> =
        r.records().map(|f| f.expect("a CSV record").iter().map(String::from).collect()).collect();
    for (i, f) in rows.iter().enumerate() {
        assert_eq!(f.len(), header.len(), "row {} of {header:?} is {f:?}", i + 1);
    }
    (header, rows)
}

/// The index of column `name` in a record file's header.
pub fn column_index(header: &[String], name: &str) -> usize {
    header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no `{name}` column in {header:?}"))
}

/// A record file's column `name`, row by row (none while the file has no complete line:
/// a live run's file is created before its header is written).
pub fn csv_column(text: &str, name: &str) -> Vec<String> {
    let (header, rows) = csv_table(text);
    if header.is_empty() {
        return Vec::new();
    }
    let i = column_index(&header, name);
    rows.into_iter().map(|mut f| f.swap_remove(i)).collect()
}

/// Whether a process with this pid exists (a zombie counts as gone).
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat.rsplit(')').next().unwrap_or("").trim_start().starts_with('Z'),
        Err(_) => false,
    }
}

/// Polls `done` every 2 ms until it holds or `limit` has passed; whether it held. How a test
/// waits for another process: on the condition itself, never on a fixed sleep.
pub fn poll_until(limit: Duration, mut done: impl FnMut() -> bool) -> bool {
    let until = Instant::now() + limit;
    loop {
        if done() {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Whether every thread of process `pid` has stopped (taken a SIGSTOP: state T in /proc).
/// `kill` returns before the signal is taken, so a test that freezes a process polls this.
pub fn stopped(pid: u32) -> bool {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return false };
    tasks.flatten().all(|t| {
        std::fs::read_to_string(t.path().join("stat"))
            .is_ok_and(|stat| stat.rsplit(')').next().unwrap_or("").trim_start().starts_with(['T', 't']))
    })
}

/// /dev/shm files with this prefix.
pub fn shm_files(prefix: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(e.path());
            }
        }
    }
    out
}

impl Drop for Run {
    fn drop(&mut self) {
        // Whatever happened, leave no process and no shared memory behind.
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for (_, pid, _, _) in self.processes() {
            if alive(pid) {
                let _ = kill(Pid::from_raw(pid as i32), Signal::SIGKILL);
            }
        }
        if let Some(prefix) = self.prefix() {
            for f in shm_files(&prefix) {
                let _ = std::fs::remove_file(f);
            }
        }
        // What a supervisor that was killed outright could not remove.
        if let Some(root) = self.child_arg("--root").filter(|r| r.contains("/aura-iox-")) {
            let _ = std::fs::remove_dir_all(root);
        }
    }
}

/// The `cycle` column of trajectory.csv.
pub fn cycles_of(trajectory: &str) -> Vec<u64> {
    csv_column(trajectory, "cycle").iter().filter_map(|c| c.parse().ok()).collect()
}

/// One row of trajectory.csv: where cycle k's control came from, the fallback bits, the
/// state observed at the end of the cycle, the nominal state it aimed at, and the control.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryRow {
    pub source: u32,
    pub fallbacks: u32,
    pub observed: Vec<f64>,
    pub nominal: Vec<f64>,
    pub control: Vec<f64>,
}

/// trajectory.csv, row by row (the widths from its header: x0.., nominal0.., u0..).
pub fn trajectory_rows(trajectory: &str) -> Vec<TrajectoryRow> {
    let (header, rows) = csv_table(trajectory);
    let width = |p: &str| header.iter().filter(|h| h.strip_prefix(p).is_some_and(|n| n.parse::<u32>().is_ok())).count();
    let (nx, nu) = (width("x"), width("u"));
    let col = |n: &str| column_index(&header, n);
    let (source, fallbacks, x0, n0, u0) = (col("source"), col("fallbacks"), col("x0"), col("nominal0"), col("u0"));
    rows.iter()
        .map(|f| {
            let l = format!("{f:?}");
            let l = l.as_str();
            let v = |from: usize, n: usize| f[from..from + n].iter().map(|v| v.parse().expect(l)).collect();
            TrajectoryRow {
                source: f[source].parse().expect(l),
                fallbacks: f[fallbacks].parse().expect(l),
                observed: v(x0, nx),
                nominal: v(n0, nx),
                control: v(u0, nu),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use aura_runtime::supervisor::journal::processes_row;

    #[test]
    fn processes_csv_reads_back_what_the_supervisor_writes() {
        let args: Vec<String> = ["--run-dir", "/tmp/a, \"b\" c/it's", "", "x\ny", "--prefix", "aura1_"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let text = format!(
            "{}{}",
            processes_row(true, "bridge", 12, Path::new("/odd, \"dir\"/br"), &args),
            processes_row(false, "executor", 13, Path::new("/bin/aura-executor"), &args[4..])
        );
        let (header, rows) = csv_table(&text);
        assert_eq!(header, ["module", "pid", "program", "args"]);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0][2], "/odd, \"dir\"/br");
        assert_eq!(shell_words(&rows[0][3]), args);
        assert_eq!(shell_words(&rows[1][3]), ["--prefix", "aura1_"]);
    }
}
