//! The supervisor's children: how each is started (its own process group, stdin closed,
//! a clean signal mask, output to its log file), restarted with a limit and a back-off,
//! and stopped stop → SIGTERM → SIGKILL, always reaped. Signals go to the child's whole
//! process group, so what a bridge forks goes with it; what left the group (a helper in its
//! own session) is found by the run id in its environment and ended too.
//!
//! Logs are capped ([`crate::telemetry::log_cap`]): our own modules rotate their log
//! themselves; any other program (an external bridge) writes into a pipe that a thread here
//! copies into its log with the same cap and rotation.
use super::journal::processes_row;
use crate::telemetry::{rotate_file, Rotation};
use aura_bus::Module;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::fs::OpenOptions;
use std::io::{Read, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How long a process left with the run's marker has between SIGTERM and SIGKILL.
const LEFTOVER_GRACE: Duration = Duration::from_secs(2);

/// The pipe that carries an external program's output to the supervisor (the most an
/// unprivileged process may ask for): a slow disk stalls the program only once it is full.
const PIPE_BYTES: i32 = 1 << 20;

/// The thread that copies an external program's output into its capped log.
#[derive(Debug)]
struct Pump {
    rotation: Arc<Mutex<Rotation>>,
    thread: std::thread::JoinHandle<()>,
}

/// One supervised process.
#[derive(Debug)]
pub struct Supervised {
    pub module: Module,
    pub program: PathBuf,
    pub args: Vec<String>,
    pub process: Option<Child>,
    pub pid: u32,
    pub restarts: u32,
    pub max_restarts: u32,
    pub restart_at: Option<Instant>,
    /// Its first heartbeat arrived: every port is connected.
    pub up: bool,
    pub last_seen: Instant,
    /// When the current process was started.
    pub started: Instant,
    /// Why the supervisor killed the current process (no heartbeat), for the message.
    pub killed_for: Option<String>,
    /// The process groups of every process started for this module (= their pids).
    pub groups: Vec<i32>,
    /// The run id its processes carry in their environment (set at the first start).
    run_id: Option<u64>,
    /// The copy of the current process's output into its log, if it is not ours.
    pump: Option<Pump>,
    /// Its log file (once started).
    log: Option<PathBuf>,
}

/// The environment variable that carries the run id (hex) to every child and whatever it
/// forks: the next launch finds the leftovers of a group whose supervisor died by it.
pub const RUN_ID_ENV: &str = "AURA_RUN_ID";

impl Supervised {
    pub fn new(module: Module, program: PathBuf, args: Vec<String>, max_restarts: u32) -> Self {
        Supervised {
            module,
            program,
            args,
            process: None,
            pid: 0,
            restarts: 0,
            max_restarts,
            restart_at: None,
            up: false,
            last_seen: Instant::now(),
            started: Instant::now(),
            killed_for: None,
            groups: Vec::new(),
            run_id: None,
            pump: None,
            log: None,
        }
    }

    fn log_path(&self, run_dir: &Path) -> PathBuf {
        run_dir.join("logs").join(format!("{}.log", self.module.name()))
    }

    /// Starts the process; every start is appended to `processes.csv` in `run_dir`.
    pub fn spawn(&mut self, run_dir: &Path, run_id: u64) -> std::io::Result<()> {
        let logs = run_dir.join("logs");
        std::fs::create_dir_all(&logs)?;
        let path = self.log_path(run_dir);
        let cap = crate::telemetry::log_cap();
        let mut cmd = Command::new(&self.program);
        let mut pumped = None;
        if is_ours(&self.program) {
            let log = OpenOptions::new().create(true).append(true).open(&path)?;
            cmd.stdout(log.try_clone()?).stderr(log);
            cmd.env(crate::telemetry::LOG_FILE_ENV, &path).env(crate::telemetry::LOG_CAP_ENV, cap.to_string());
        } else {
            let (read, write) = nix::unistd::pipe2(nix::fcntl::OFlag::O_CLOEXEC).map_err(std::io::Error::from)?;
            let _ = nix::fcntl::fcntl(&write, nix::fcntl::FcntlArg::F_SETPIPE_SZ(PIPE_BYTES));
            cmd.stdout(write.try_clone()?).stderr(write);
            pumped = Some(pump(read, path.clone(), cap)?);
        }
        cmd.args(&self.args)
            .stdin(Stdio::null())
            // Its own process group: a terminal's Ctrl-C reaches the supervisor only, which
            // then stops the children in order.
            .process_group(0);
        // SAFETY: `reset_for_child` makes only async-signal-safe calls.
        #[allow(unsafe_code)]
        unsafe {
            // Not what the supervisor blocked or ignored: each child starts with the defaults.
            cmd.pre_exec(|| {
                crate::signals::reset_for_child();
                Ok(())
            });
        }
        cmd.env(crate::service::SUPERVISOR_PID_ENV, std::process::id().to_string());
        cmd.env(RUN_ID_ENV, format!("{run_id:016x}"));
        if std::env::var_os("RAYON_NUM_THREADS").is_none() {
            // Five processes share the cores: one worker thread each unless told otherwise.
            cmd.env("RAYON_NUM_THREADS", "1");
        }
        let child = cmd.spawn()?;
        // The parent's copies of the pipe's writing end go with `cmd`: the pump sees the end
        // of the output once the child and whatever it forked have closed theirs.
        drop(cmd);
        self.pump = pumped;
        self.log = Some(path);
        self.run_id = Some(run_id);
        self.pid = child.id();
        self.process = Some(child);
        self.groups.push(self.pid as i32);
        self.up = false;
        self.last_seen = Instant::now();
        self.started = Instant::now();
        self.killed_for = None;
        self.restart_at = None;
        let path = run_dir.join("processes.csv");
        let mut record = OpenOptions::new().create(true).append(true).open(&path)?;
        let new = record.metadata()?.len() == 0;
        let row = processes_row(new, self.module.name(), self.pid, &self.program, &self.args);
        record.write_all(row.as_bytes())?;
        tracing::info!(module = self.module.name(), pid = self.pid, program = %self.program.display(), "started");
        Ok(())
    }

    /// The exit status if the process has ended (reaped). A death by SIGBUS is named with
    /// its likely cause (in `killed_for`, for the failure message); what its log lost to
    /// the cap is said.
    pub fn reap(&mut self) -> Option<ExitStatus> {
        let status = self.process.as_mut()?.try_wait().ok()??;
        self.process = None;
        self.up = false;
        if status.signal() == Some(libc::SIGBUS) && self.killed_for.is_none() {
            let why = format!("died of SIGBUS (a bus error): {}", crate::signals::shm_exhausted_words());
            tracing::error!(module = self.module.name(), pid = self.pid, "{why}");
            self.killed_for = Some(why);
        }
        self.say_log_losses();
        Some(status)
    }

    /// Says what the current process's log lost to the cap, if anything.
    fn say_log_losses(&mut self) {
        let name = format!("{}.log", self.module.name());
        if let Some(p) = self.pump.take() {
            // The rest of its output is still in the pipe: a moment to copy it.
            let until = Instant::now() + Duration::from_millis(500);
            while !p.thread.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(5));
            }
            let r = *p.rotation.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(line) = r.describe(&name) {
                tracing::warn!(module = self.module.name(), "{line}");
            }
        } else if let Some(log) = &self.log {
            // Ours: its last words say what the cap cost (`service::main_of`).
            let mut older = log.as_os_str().to_owned();
            older.push(".1");
            if Path::new(&older).exists() {
                let line = last_line_with(log, &format!("{name} reached its cap"))
                    .unwrap_or_else(|| format!("{name} reached its cap and was rotated (see {name}.1)"));
                tracing::warn!(module = self.module.name(), "{line}");
            }
        }
    }

    pub fn running(&self) -> bool {
        self.process.is_some()
    }

    /// Sends `signal` to the running process's whole process group.
    pub fn signal(&self, signal: Signal) {
        if self.process.is_some() {
            let _ = kill(Pid::from_raw(-(self.pid as i32)), signal);
        }
    }

    /// SIGKILL to every process group this module's processes had that still has a live
    /// member (what a bridge forked and left behind), then SIGTERM and, after a grace,
    /// SIGKILL to every process of this user that carries the run's marker in its
    /// environment (what left the group: a helper in its own session, a daemon). Called
    /// once every leader is reaped; returns the groups and processes signalled.
    pub fn kill_leftover_groups(&self) -> usize {
        // The marked first: it waits for them to end, so the group sweep after it does not
        // count again a process a SIGKILL has not yet taken.
        let marked = self.run_id.map_or(0, |run_id| end_marked(run_id, LEFTOVER_GRACE));
        marked + self.kill_leftover_process_groups()
    }

    fn kill_leftover_process_groups(&self) -> usize {
        let mut n = 0;
        for &g in &self.groups {
            let members = live_members(g);
            if g > 1 && !members.is_empty() {
                tracing::warn!(
                    module = self.module.name(),
                    group = g,
                    ?members,
                    "processes left in its group: SIGKILL"
                );
                let _ = kill(Pid::from_raw(-g), Signal::SIGKILL);
                n += 1;
            }
        }
        n
    }

    /// Schedules a restart if the policy allows one; returns whether it does.
    pub fn schedule_restart(&mut self, backoff: Duration) -> bool {
        if self.restarts >= self.max_restarts {
            return false;
        }
        let delay = backoff * 2u32.saturating_pow(self.restarts);
        self.restarts += 1;
        self.restart_at = Some(Instant::now() + delay);
        true
    }
}

/// Lines of a log's tail a failure message quotes, and the most characters of each.
const TAIL_LINES: usize = 3;
const TAIL_LINE_CHARS: usize = 240;

impl Supervised {
    /// For a failure message: where the current process's output is, and its last lines
    /// (what a program that failed at once printed: a missing module, a bad path).
    pub fn log_words(&self) -> String {
        let Some(log) = &self.log else { return String::new() };
        let lines = last_lines(log, TAIL_LINES);
        if lines.is_empty() {
            return format!("; its log {} is empty", log.display());
        }
        let quoted: Vec<String> = lines.iter().map(|l| format!("\"{l}\"")).collect();
        format!("; see {}, which ends: {}", log.display(), quoted.join(" / "))
    }
}

/// The last `n` non-blank lines of the last 16 KiB of `path`, each cut to
/// [`TAIL_LINE_CHARS`] characters.
fn last_lines(path: &Path, n: usize) -> Vec<String> {
    use std::io::{Seek, SeekFrom};
    let Ok(mut f) = std::fs::File::open(path) else { return Vec::new() };
    let len = f.metadata().map(|m| m.len()).unwrap_or(0);
    if f.seek(SeekFrom::Start(len.saturating_sub(16 << 10))).is_err() {
        return Vec::new();
    }
    let mut tail = Vec::new();
    if f.take(16 << 10).read_to_end(&mut tail).is_err() {
        return Vec::new();
    }
    let text = String::from_utf8_lossy(&tail);
    let mut lines: Vec<String> = text
        .lines()
        .rev()
        .map(str::trim_end)
        .filter(|l| !l.trim().is_empty())
        .take(n)
        .map(|l| {
            let cut: String = l.chars().take(TAIL_LINE_CHARS).collect();
            if cut.len() < l.len() {
                cut + "…"
            } else {
                cut
            }
        })
        .collect();
    lines.reverse();
    lines
}

/// From `needle` on, the last line of the last 16 KiB of `path` that holds it.
fn last_line_with(path: &Path, needle: &str) -> Option<String> {
    use std::io::{Seek, SeekFrom};
    let mut f = std::fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(16 << 10))).ok()?;
    let mut tail = Vec::new();
    f.take(16 << 10).read_to_end(&mut tail).ok()?;
    let text = String::from_utf8_lossy(&tail);
    let line = text.lines().rev().find(|l| l.contains(needle))?;
    line.find(needle).map(|at| line[at..].to_string())
}

/// Starts every child in order, none once a termination signal has come; how the run
/// ended if it ended here (interrupted, or a child that cannot be started).
pub fn spawn_all(kids: &mut [Supervised], run_dir: &Path, run_id: u64) -> Option<super::Outcome> {
    for k in kids.iter_mut() {
        if crate::signals::requested().is_some() {
            return Some(super::Outcome::Interrupted);
        }
        if let Err(e) = k.spawn(run_dir, run_id) {
            let hint = match k.module {
                Module::Bridge => " (the scenario's `bridge`: a path is relative to the scenario's directory, a bare name is looked up on PATH)",
                _ => " (the runtime's binaries are found in $AURA_BIN_DIR or beside aura-supervisor)",
            };
            let why = format!("cannot start {} ({}): {e}{hint}", k.module.name(), k.program.display());
            return Some(super::Outcome::ServiceFailed(why));
        }
    }
    None
}

/// Whether `program` is one of ours (in the runtime's binary directory): it caps its own log.
fn is_ours(program: &Path) -> bool {
    let here = super::bin_dir();
    program.parent() == Some(here.as_path())
        && program.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("aura-"))
}

/// Starts the thread that copies `read` into the log at `path`, capped at `cap` bytes.
fn pump(read: std::os::fd::OwnedFd, path: PathBuf, cap: u64) -> std::io::Result<Pump> {
    let rotation = Arc::new(Mutex::new(Rotation { cap: cap.max(1), ..Rotation::default() }));
    let shared = Arc::clone(&rotation);
    let thread = std::thread::Builder::new()
        .name("log-pump".into())
        .spawn(move || copy_capped(std::fs::File::from(read), &path, &shared))?;
    Ok(Pump { rotation, thread })
}

/// Copies everything from `input` into `path` until the end of the input; a write that
/// fails is dropped and counted, never retried: the writer is never held up by a full disk.
fn copy_capped(mut input: std::fs::File, path: &Path, rotation: &Mutex<Rotation>) {
    let mut file = OpenOptions::new().create(true).append(true).open(path).ok();
    let mut size = file.as_ref().and_then(|f| f.metadata().ok()).map(|m| m.len()).unwrap_or(0);
    let mut buf = vec![0u8; 64 << 10];
    loop {
        let n = match input.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => return,
        };
        let mut r = rotation.lock().unwrap_or_else(|e| e.into_inner());
        let cap = r.cap as usize;
        for piece in buf[..n].chunks(cap.max(1)) {
            let lines = piece.iter().filter(|&&b| b == b'\n').count() as u64;
            if r.must_rotate(size, piece.len() as u64) {
                match rotate_file(path) {
                    Ok(fresh) => {
                        file = Some(fresh);
                        size = 0;
                        r.rotated();
                    }
                    Err(_) => {
                        r.dropped += lines.max(1);
                        continue;
                    }
                }
            }
            match file.as_mut().map(|f| f.write_all(piece)) {
                Some(Ok(())) => {
                    size += piece.len() as u64;
                    r.lines += lines;
                }
                _ => r.dropped += lines.max(1),
            }
        }
    }
}

/// Whether `pid` still carries `needle` in its environment (a zombie's reads as empty).
fn carries(pid: u32, needle: &[u8]) -> bool {
    std::fs::read(format!("/proc/{pid}/environ")).is_ok_and(|env| env.split(|&b| b == 0).any(|v| v == needle))
}

/// Ends every process of this user that carries the run's marker: SIGTERM, then SIGKILL
/// after `grace`. Each is held by a pidfd taken before its marker is checked once more, so a
/// pid reused meanwhile by another process is never signalled. Returns how many there were.
pub fn end_marked(run_id: u64, grace: Duration) -> usize {
    use rustix::process::{pidfd_open, pidfd_send_signal, PidfdFlags, Signal as Sig};
    let id = format!("{run_id:016x}");
    let needle = format!("{}={id}", RUN_ID_ENV).into_bytes();
    let held: Vec<_> = super::sweep::processes_of_run(&id)
        .into_iter()
        .filter_map(|p| {
            let fd = pidfd_open(rustix::process::Pid::from_raw(p as i32)?, PidfdFlags::empty()).ok()?;
            carries(p, &needle).then_some((p, fd))
        })
        .collect();
    for (p, fd) in &held {
        tracing::warn!(pid = p, "a process of this run left behind: SIGTERM");
        let _ = pidfd_send_signal(fd, Sig::TERM);
    }
    let until = Instant::now() + grace;
    while held.iter().any(|(p, _)| carries(*p, &needle)) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    for (p, fd) in &held {
        if carries(*p, &needle) {
            tracing::warn!(pid = p, "did not stop: SIGKILL");
            let _ = pidfd_send_signal(fd, Sig::KILL);
        }
    }
    held.len()
}

/// The processes (not zombies) whose process group is `pgid`, from /proc.
pub fn live_members(pgid: i32) -> Vec<i32> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else { return out };
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<i32>().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else { continue };
        let Some((_, rest)) = stat.rsplit_once(')') else { continue };
        let mut f = rest.split_whitespace();
        // Fields 3 (state), 4 (ppid), 5 (pgrp).
        let state = f.next();
        let pgrp = f.nth(1).and_then(|g| g.parse::<i32>().ok());
        if state != Some("Z") && pgrp == Some(pgid) {
            out.push(pid);
        }
    }
    out
}

/// Waits until every child has ended or `timeout` passed; returns whether all ended.
/// `tick` runs between reaps (the supervisor keeps draining its inboxes).
pub fn wait_all(children: &mut [Supervised], timeout: Duration, tick: &mut dyn FnMut()) -> bool {
    let until = Instant::now() + timeout;
    loop {
        tick();
        for c in children.iter_mut() {
            c.reap();
        }
        if children.iter().all(|c| !c.running()) {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        // Shutdown only: a short, bounded wait between reaps.
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// SIGTERM, then SIGKILL after `grace`, then a blocking reap of every child; then SIGKILL
/// to whatever is left in their process groups.
pub fn terminate_all(children: &mut [Supervised], grace: Duration, tick: &mut dyn FnMut()) {
    if !wait_all(children, Duration::ZERO, tick) {
        for c in children.iter() {
            c.signal(Signal::SIGTERM);
        }
        if !wait_all(children, grace, tick) {
            for c in children.iter() {
                if c.running() {
                    tracing::warn!(module = c.module.name(), pid = c.pid, "did not stop: SIGKILL");
                }
                c.signal(Signal::SIGKILL);
            }
        }
    }
    for c in children.iter_mut() {
        if let Some(mut p) = c.process.take() {
            let _ = p.wait();
        }
    }
    for c in children.iter() {
        c.kill_leftover_groups();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("aura-children-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn wait_until(what: &str, mut f: impl FnMut() -> bool) {
        let until = Instant::now() + Duration::from_secs(10);
        while !f() {
            assert!(Instant::now() < until, "{what}");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    #[test]
    fn what_a_child_forks_is_signalled_with_it_and_killed_when_left_behind() {
        let dir = scratch("groups");
        let sh =
            |script: &str| Supervised::new(Module::Bridge, PathBuf::from("sh"), vec!["-c".into(), script.into()], 0);
        // A signal reaches the whole group.
        let mut both = sh("sleep 30 & sleep 30");
        // A run id of this test's own: the marker sweep must not meet another test's children.
        let run_id = u64::from(std::process::id()) << 20 | 0x5eed;
        both.spawn(&dir, run_id).unwrap();
        let g = both.pid as i32;
        wait_until("the child forks", || live_members(g).len() >= 2);
        both.signal(Signal::SIGKILL);
        wait_until("the group dies", || {
            both.reap();
            live_members(g).is_empty()
        });
        // A leader that exits leaves its child: killed once the leader is reaped.
        let mut leaver = sh("sleep 30 & exit 0");
        leaver.spawn(&dir, run_id).unwrap();
        let g = leaver.pid as i32;
        wait_until("the leader exits", || leaver.reap().is_some());
        assert_eq!(live_members(g).len(), 1, "its sleep is left");
        assert_eq!(leaver.kill_leftover_groups(), 1);
        wait_until("the leftover dies", || live_members(g).is_empty());
        assert_eq!(leaver.kill_leftover_groups(), 0);
        let csv = std::fs::read_to_string(dir.join("processes.csv")).unwrap();
        assert!(csv.starts_with("module,pid,program,args\n") && csv.matches("module,").count() == 1, "{csv}");
        assert!(csv.contains(",sh,-c 'sleep 30 & exit 0'\n"), "{csv}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
