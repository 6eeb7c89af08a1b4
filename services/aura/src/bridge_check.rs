//! `aura bridge check [--scene FILE] -- PROGRAM [ARGS…]`: runs a bridge against a scripted
//! group (no planner: this process plays supervisor and executor) and reports each rule of
//! the bridge protocol (docs/bridges.md) it keeps or breaks. The script: wait for the first
//! heartbeat; three lockstep actuations; two realtime ones (answer at `end_ns`); a hold; a
//! safe hold (never answered); one more actuation; the stop order. Then the bridge is started
//! once more under a stand-in parent (`aura bridge parent`, hidden), which is SIGKILLed
//! after the first answer: the bridge must exit within 2 s. Exit 0 when every rule holds, 1
//! at the first broken one (named, with the evidence and the bridge's last lines).
//!
//! [`Harness`] is also the scripted group of `aura bench bridge` (bench_bridge.rs).
use anyhow::Context;
use aura_bus::{
    monotonic_ns, names, Actuation, Bus, Group, Header, Heartbeat, Inbox, Module, Outbox, PlantState, RunControl,
    Vector, BUS_VERSION, CONTROL_STOP, MODE_APPLY, MODE_HOLD, MODE_SAFE_HOLD,
};
use aura_runtime::service::{limits_of, ServiceArgs, SUPERVISOR_PID_ENV};
use aura_runtime::Scenario;
use clap::{Args, Subcommand};
use nix::sys::signal::{kill, killpg, Signal};
use nix::sys::wait::{waitpid, WaitPidFlag, WaitStatus};
use nix::unistd::Pid;
use std::ffi::OsString;
use std::os::unix::fs::DirBuilderExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Silence between heartbeats that breaks the heartbeat rule (the protocol asks for one
/// every 250 ms; eight periods leave room for a slow step).
const HEARTBEAT_GAP: Duration = Duration::from_secs(2);
/// How long a safe hold is watched for an answer that must not come.
const SAFE_HOLD_WATCH: Duration = Duration::from_millis(500);
/// How long after the stop order the bridge may take to exit (supervision.stop_timeout_s).
const STOP_WAIT: Duration = Duration::from_secs(2);
/// How long after its parent's death the bridge may take to exit (the SDKs: at once, on
/// the parent-death SIGTERM).
const PARENT_WAIT: Duration = Duration::from_secs(2);
/// Realtime actuations fall due this long after they are sent.
const REALTIME_LEAD: Duration = Duration::from_millis(200);
/// An answer this much before its due time is early (clock granularity).
const EARLY_SLACK_NS: u64 = 1_000_000;
/// The check's cycle limit (the script sends 8 actuations).
const CHECK_CYCLES: u64 = 20;

#[derive(Debug, Args)]
pub struct BridgeArgs {
    #[command(subcommand)]
    command: BridgeCommand,
}

#[derive(Debug, Subcommand)]
enum BridgeCommand {
    /// Check a bridge program against the protocol with a scripted group (no planner).
    Check(CheckArgs),
    /// The check's stand-in parent: starts PROGRAM as its child with AURA_SUPERVISOR_PID set
    /// to its own pid, waits for it and exits with its code.
    #[command(hide = true)]
    Parent(ParentArgs),
}

#[derive(Debug, Args)]
struct CheckArgs {
    /// The scene the bridge's plant starts in (its system fixes the dimensions).
    #[arg(long, default_value = "config/scenes/car_two_routes.toml")]
    scene: PathBuf,
    /// Seconds the bridge may take to join and send its first heartbeat.
    #[arg(long, default_value_t = 30.0, value_parser = crate::flags::seconds)]
    join_timeout_s: f64,
    /// Seconds an answer may come after its due time (lockstep: after the actuation).
    #[arg(long, default_value_t = 1.0, value_parser = crate::flags::seconds)]
    deadline_s: f64,
    /// The bridge: program and arguments, as in a scenario's `bridge = [...]`; the group's
    /// arguments `--run-dir DIR --run-id N --prefix P --root R` are appended.
    #[arg(last = true, required = true, num_args = 1..)]
    program: Vec<OsString>,
}

#[derive(Debug, Args)]
struct ParentArgs {
    #[arg(last = true, required = true, num_args = 1..)]
    program: Vec<OsString>,
}

pub fn run(args: BridgeArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        BridgeCommand::Check(a) => check(&a),
        BridgeCommand::Parent(a) => stand_in_parent(&a.program),
    }
}

/// A rule broken: its name and what showed it.
#[derive(Debug)]
pub(crate) struct Broken {
    rule: &'static str,
    evidence: String,
}

impl std::fmt::Display for Broken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the bridge breaks the rule `{}`: {}", self.rule, self.evidence)
    }
}

fn broken(rule: &'static str, evidence: impl Into<String>) -> Broken {
    Broken { rule, evidence: evidence.into() }
}

const JOINS: &str = "joins the group and heartbeats within the timeout";
const BEATS: &str = "keeps heartbeating (no silence over 2 s)";
const RUNS: &str = "keeps running until the stop order";
const ON_TIME: &str = "answers every actuation within its deadline";
const NOT_EARLY: &str = "answers a realtime actuation not before its due time";
const CYCLE: &str = "answers with the actuation's cycle";
const HEADER: &str = "answers with a valid header (version, sender bridge, run id)";
const DIMENSION: &str = "answers with the state's dimension";
const FINITE: &str = "answers with finite numbers";
const HOLDS: &str = "answers a hold";
const SAFE_HOLD: &str = "never answers a safe hold";
const STOPS: &str = "exits 0 on the stop order";
const NO_PROCESS: &str = "leaves no process behind";
const NO_SHM: &str = "leaves no /dev/shm file behind";
const PARENT_DIES: &str = "stops when its parent dies";

/// The scenario around the scene (after `name`, `scene` and `max_cycles`): a lockstep run
/// the bridge reads as it reads a real one (the planner's sections are required by the
/// format, not used here).
const SCENARIO_REST: &str = r#"planner = "sst"
seed = 1
clock = "lockstep"
dt = 1.0
noise_scale = 1.0
max_wall_s = 60.0
bridge = "builtin"
[offline]
iterations = 100
seconds = 1.0
[replan]
iterations = 100
fraction = 0.8
plans = 8
restart_threshold = 0.3
restart_iterations = 100
restart_seconds = 1.0
[optimise]
samples = 32
steps = 25
learning_rate = 0.05
fraction = 0.8
"#;

/// The scripted group's ports: this process's executor and supervisor nodes (dropped
/// ports first, then the nodes).
#[derive(Debug)]
struct Ports {
    actuation: Outbox<Actuation>,
    control: Outbox<RunControl>,
    states: Inbox<PlantState>,
    beats: Inbox<Heartbeat>,
    executor: Bus,
    supervisor: Bus,
}

/// The group's files and the scratch directory, removed when dropped (after every node).
#[derive(Debug)]
struct Files {
    group: Group,
    dir: PathBuf,
}

impl Drop for Files {
    fn drop(&mut self) {
        self.group.remove_leftovers();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The scripted group: this process as supervisor and executor, the bridge its child (or
/// the child of a stand-in parent). Dropping it kills what is left of the bridge's process
/// group and removes the group's files.
#[derive(Debug)]
pub(crate) struct Harness {
    ports: Option<Ports>,
    child: Child,
    pub(crate) nx: usize,
    nu: usize,
    dt: f64,
    run_id: u64,
    deadline: Duration,
    log: PathBuf,
    /// /dev/shm files of this process's own nodes (iceoryx2 may keep some until the process
    /// ends): only files beyond these count against the bridge.
    ours: Vec<PathBuf>,
    last_beat: Option<Instant>,
    started: Instant,
    passed: Vec<String>,
    files: Files,
}

impl Drop for Harness {
    fn drop(&mut self) {
        let pgid = self.pgid();
        let _ = killpg(pgid, Signal::SIGKILL);
        let _ = self.child.wait();
        reap(pgid, false);
    }
}

/// Reaps the members of process group `pgid` that are this process's children (the bridge
/// is, once its stand-in parent is gone: this process is a subreaper then); with `nohang`,
/// only those that have exited. The last exit status seen.
fn reap(pgid: Pid, nohang: bool) -> Option<WaitStatus> {
    let flags = nohang.then_some(WaitPidFlag::WNOHANG);
    let mut last = None;
    while let Ok(status) = waitpid(Pid::from_raw(-pgid.as_raw()), flags) {
        if status == WaitStatus::StillAlive {
            break;
        }
        last = Some(status);
    }
    last
}

fn check(args: &CheckArgs) -> anyhow::Result<ExitCode> {
    let deadline = Duration::from_secs_f64(args.deadline_s);
    let join = Duration::from_secs_f64(args.join_timeout_s);
    let mut h = Harness::start(&args.program, &args.scene, CHECK_CYCLES, deadline, false)?;
    let scene = std::fs::canonicalize(&args.scene)?;
    println!("bridge check: {} on {} (nx {}, nu {})", show(&args.program), scene.display(), h.nx, h.nu);
    let verdict = h.script(join);
    let mut verdict = h.finish(verdict);
    let mut passed = std::mem::take(&mut h.passed);
    let mut output = h.output();
    drop(h);
    if verdict.is_ok() {
        // Once more, under a parent that dies (this process becomes the orphan's reaper).
        let _ = nix::sys::prctl::set_child_subreaper(true);
        let mut h = Harness::start(&args.program, &args.scene, CHECK_CYCLES, deadline, true)?;
        verdict = h.parent_dies(join);
        passed.append(&mut h.passed);
        output = h.output();
    }
    for rule in &passed {
        println!("ok    {rule}");
    }
    match verdict {
        Ok(()) => {
            println!("bridge check: every rule holds");
            Ok(ExitCode::SUCCESS)
        }
        Err(b) => {
            println!("FAIL  {}: {}", b.rule, b.evidence);
            let tail: Vec<&str> = output.lines().rev().take(8).collect();
            if !tail.is_empty() {
                println!("the bridge's last output lines:");
                for l in tail.iter().rev() {
                    println!("  | {l}");
                }
            }
            println!("bridge check: broken rule: {}", b.rule);
            Ok(ExitCode::FAILURE)
        }
    }
}

/// `aura bridge parent -- PROGRAM…`: what the supervisor is to a bridge, and nothing else.
fn stand_in_parent(program: &[OsString]) -> anyhow::Result<ExitCode> {
    let status = Command::new(&program[0])
        .args(&program[1..])
        .env(SUPERVISOR_PID_ENV, std::process::id().to_string())
        .status()
        .with_context(|| format!("cannot start {}", program[0].to_string_lossy()))?;
    Ok(ExitCode::from(status.code().unwrap_or(1).clamp(0, 255) as u8))
}

pub(crate) fn show(program: &[OsString]) -> String {
    program.iter().map(|a| a.to_string_lossy().into_owned()).collect::<Vec<_>>().join(" ")
}

impl Harness {
    /// A fresh group (its own run id and prefix) for `program` on `scene`, cycles up to
    /// `max_cycles`, and the bridge started in it: as this process's child, or under the
    /// stand-in parent (`stand_in`).
    pub(crate) fn start(
        program: &[OsString],
        scene: &Path,
        max_cycles: u64,
        deadline: Duration,
        stand_in: bool,
    ) -> anyhow::Result<Harness> {
        let scene = std::fs::canonicalize(scene)
            .with_context(|| format!("--scene {}: cannot read it (give a scene file)", scene.display()))?;
        let run_id = (u64::from(std::process::id()) << 32) ^ (monotonic_ns() & 0xffff_ffff);
        let dir = std::env::temp_dir().join(format!("aura-bridge-check-{run_id:x}"));
        // Private (0700), as the group's root must be.
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        let group = Group::for_run(run_id);
        let files = Files { group: group.clone(), dir: dir.clone() };
        let text = format!(
            "name = \"bridge_check\"\nscene = {:?}\nmax_cycles = {max_cycles}\n{SCENARIO_REST}",
            scene.to_str().context("the scene's path is not UTF-8")?,
        );
        let source = dir.join("check.toml");
        std::fs::write(&source, text)?;
        let scenario = Scenario::load(&source).map_err(|e| anyhow::anyhow!("{e}"))?;
        std::fs::write(dir.join("scenario.toml"), scenario.to_toml())?;
        std::fs::write(dir.join("scene.json"), scenario.scene.to_json())?;
        let limits = limits_of(&scenario);
        // The supervisor's own layout (short paths: listeners are Unix sockets under the root).
        group.create_root().map_err(|e| anyhow::anyhow!("cannot create the group's root: {e}"))?;
        let join = |m| Bus::join(&group, m, run_id).map_err(|e| anyhow::anyhow!("cannot join the group: {e}"));
        let (executor, supervisor) = (join(Module::Executor)?, join(Module::Supervisor)?);
        let bus_err = |e: aura_bus::BusError| anyhow::anyhow!("{e}");
        // Every port before the bridge starts: a sample sent before its subscriber exists is lost.
        let ports = Ports {
            actuation: executor.outbox::<Actuation>(&names::ACTUATION).map_err(bus_err)?,
            states: executor.inbox::<PlantState>(&names::PLANT_STATE).map_err(bus_err)?,
            beats: supervisor.inbox::<Heartbeat>(&names::HEARTBEAT).map_err(bus_err)?,
            control: supervisor.outbox::<RunControl>(&names::RUN_CONTROL).map_err(bus_err)?,
            executor,
            supervisor,
        };
        let ours = group.shm_files();
        let log = dir.join("bridge.log");
        let out = std::fs::File::create(&log)?;
        let service =
            ServiceArgs { run_dir: dir.clone(), run_id, prefix: group.prefix.clone(), root: group.root.clone() };
        let mut cmd = if stand_in {
            let mut c = Command::new(std::env::current_exe().context("cannot find the aura executable")?);
            c.args(["bridge", "parent", "--"]);
            c
        } else {
            Command::new(&program[0])
        };
        let child = cmd
            .args(&program[usize::from(!stand_in)..])
            .args(service.to_argv())
            .env(SUPERVISOR_PID_ENV, std::process::id().to_string())
            .env("AURA_RUN_ID", format!("{run_id:x}"))
            .stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out)
            .process_group(0)
            .spawn()
            .with_context(|| format!("cannot start {}", program[0].to_string_lossy()))?;
        Ok(Harness {
            ports: Some(ports),
            child,
            nx: limits.nx,
            nu: limits.nu,
            dt: scenario.file.dt,
            run_id,
            deadline,
            log,
            ours,
            last_beat: None,
            started: Instant::now(),
            passed: Vec::new(),
            files,
        })
    }

    fn ports(&self) -> &Ports {
        self.ports.as_ref().expect("the ports are open until finish")
    }

    fn pgid(&self) -> Pid {
        Pid::from_raw(self.child.id() as i32)
    }

    /// What the bridge (or its stand-in parent) has written to stdout and stderr.
    pub(crate) fn output(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits for the first heartbeat.
    pub(crate) fn join(&mut self, timeout: Duration) -> Result<(), Broken> {
        let until = Instant::now() + timeout;
        while self.last_beat.is_none() {
            self.poll(JOINS)?;
            if Instant::now() > until {
                return Err(broken(JOINS, format!("no heartbeat within {:.1} s", timeout.as_secs_f64())));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.pass(format!("{JOINS} (first heartbeat after {:.2} s)", self.started.elapsed().as_secs_f64()));
        Ok(())
    }

    /// The scripted sequence; the first broken rule ends it.
    fn script(&mut self, join_timeout: Duration) -> Result<(), Broken> {
        self.join(join_timeout)?;
        let zero = vec![0.0; self.nu];
        for cycle in 1..=3 {
            self.answered(cycle, MODE_APPLY, &zero, self.dt, 0)?;
        }
        self.pass(format!("{ON_TIME} (lockstep: cycles 1-3)"));
        for cycle in 4..=5 {
            let due = monotonic_ns() + REALTIME_LEAD.as_nanos() as u64;
            self.answered(cycle, MODE_APPLY, &zero, self.dt, due)?;
        }
        self.pass(format!("{ON_TIME} (realtime: cycles 4-5, at end_ns)"));
        self.answered(6, MODE_HOLD, &[], self.dt, 0)?;
        self.pass(HOLDS.into());
        self.send(7, MODE_SAFE_HOLD, &[], 0.0, 0);
        let until = Instant::now() + SAFE_HOLD_WATCH;
        while Instant::now() < until {
            if let Some(s) = self.poll(RUNS)? {
                return Err(broken(
                    SAFE_HOLD,
                    format!("the safe hold of cycle 7 was answered with cycle {}", s.header.cycle),
                ));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        self.answered(8, MODE_APPLY, &zero, self.dt, 0)?;
        self.pass(format!("{SAFE_HOLD} (and answers the next actuation)"));
        self.pass(format!("{BEATS}; {CYCLE}; {HEADER}; {DIMENSION}; {FINITE}"));
        self.pass(RUNS.into());
        self.stop()
    }

    /// Sends the stop order and waits for the bridge to exit 0.
    pub(crate) fn stop(&mut self) -> Result<(), Broken> {
        let stop = RunControl { header: self.ports().supervisor.header(0), kind: CONTROL_STOP, _pad: 0 };
        let _ = self.ports().control.send(stop);
        let until = Instant::now() + STOP_WAIT;
        loop {
            if let Some(status) = self.child.try_wait().ok().flatten() {
                if status.success() {
                    self.pass(STOPS.into());
                    return Ok(());
                }
                return Err(broken(STOPS, format!("it exited with {status} on the stop order")));
            }
            if Instant::now() > until {
                return Err(broken(
                    STOPS,
                    format!("still running {:.1} s after the stop order", STOP_WAIT.as_secs_f64()),
                ));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// After the bridge has exited: nothing may be left of its process group or of its
    /// /dev/shm files. Closes this process's nodes.
    pub(crate) fn finish(&mut self, verdict: Result<(), Broken>) -> Result<(), Broken> {
        let verdict = verdict.and_then(|()| {
            if killpg(self.pgid(), None).is_ok() {
                return Err(broken(NO_PROCESS, "a process of its process group is still running after it exited"));
            }
            self.pass(NO_PROCESS.into());
            Ok(())
        });
        let _ = killpg(self.pgid(), Signal::SIGKILL);
        let _ = self.child.wait();
        // Our own nodes go first: then only what the bridge left stays.
        self.ports = None;
        verdict.and_then(|()| {
            let left: Vec<PathBuf> =
                self.files.group.shm_files().into_iter().filter(|f| !self.ours.contains(f)).collect();
            if !left.is_empty() {
                return Err(broken(NO_SHM, format!("{} file(s) left, e.g. {}", left.len(), left[0].display())));
            }
            self.pass(NO_SHM.into());
            Ok(())
        })
    }

    /// The bridge under the stand-in parent: joins, answers one actuation; then the parent
    /// is SIGKILLed, as a supervisor that crashes, and the bridge must exit within
    /// [`PARENT_WAIT`].
    fn parent_dies(&mut self, join_timeout: Duration) -> Result<(), Broken> {
        self.join(join_timeout).map_err(|b| broken(PARENT_DIES, format!("started again: {}", b.evidence)))?;
        self.passed.clear();
        let zero = vec![0.0; self.nu];
        self.answered(1, MODE_APPLY, &zero, self.dt, 0)
            .map_err(|b| broken(PARENT_DIES, format!("started again: {}", b.evidence)))?;
        let pgid = self.pgid();
        let _ = kill(pgid, Signal::SIGKILL);
        let _ = self.child.wait();
        let died = Instant::now();
        let mut status = None;
        loop {
            status = reap(pgid, true).or(status);
            if killpg(pgid, None).is_err() {
                let how = match status {
                    Some(WaitStatus::Exited(_, code)) => format!("exit {code}"),
                    Some(WaitStatus::Signaled(_, signal, _)) => format!("{signal}"),
                    _ => "gone".into(),
                };
                let ms = died.elapsed().as_secs_f64() * 1e3;
                self.pass(format!("{PARENT_DIES} (SIGKILL of its parent: {how} after {ms:.0} ms)"));
                return Ok(());
            }
            if died.elapsed() > PARENT_WAIT {
                return Err(broken(
                    PARENT_DIES,
                    format!("still running {:.1} s after its parent was killed", PARENT_WAIT.as_secs_f64()),
                ));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn pass(&mut self, what: String) {
        self.passed.push(what);
    }

    fn send(&self, cycle: u64, mode: u32, control: &[f64], duration_s: f64, end_ns: u64) {
        let p = self.ports();
        let a = Actuation {
            header: p.executor.header(cycle),
            mode,
            _pad: 0,
            control: Vector::from_slice(control),
            duration_s,
            end_ns,
        };
        let _ = p.actuation.send(a);
    }

    /// Sends one actuation and waits for its answer, checking it.
    fn answered(&mut self, cycle: u64, mode: u32, control: &[f64], dt: f64, end_ns: u64) -> Result<(), Broken> {
        let sent = monotonic_ns();
        self.send(cycle, mode, control, dt, end_ns);
        let due = end_ns.max(sent);
        let limit = due + self.deadline.as_nanos() as u64;
        let what = if mode == MODE_HOLD { "hold" } else { "actuation" };
        loop {
            if let Some(s) = self.poll(RUNS)? {
                let at = monotonic_ns();
                self.answer_ok(&s.header, &s.state, cycle)?;
                if at > limit {
                    return Err(late(cycle, what, at - due, self.deadline));
                }
                if end_ns > 0 && s.header.stamp_ns + EARLY_SLACK_NS < end_ns {
                    let early = (end_ns - s.header.stamp_ns) as f64 / 1e6;
                    return Err(broken(NOT_EARLY, format!("cycle {cycle} answered {early:.1} ms before its end_ns")));
                }
                return Ok(());
            }
            let now = monotonic_ns();
            if now > limit {
                return Err(late(cycle, what, now - due, self.deadline));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    /// One lockstep actuation (zero control) and its checked answer, as the executor waits
    /// for it (asleep on the plant-state listener): nanoseconds from before the send to
    /// after the receipt.
    pub(crate) fn round_trip(&mut self, cycle: u64) -> Result<u64, Broken> {
        self.keep_up(RUNS)?;
        let zero = vec![0.0; self.nu];
        let sent = monotonic_ns();
        self.send(cycle, MODE_APPLY, &zero, self.dt, 0);
        let limit = sent + self.deadline.as_nanos() as u64;
        loop {
            let states = &self.ports().states;
            if let Some(s) = states.receive().ok().flatten() {
                let at = monotonic_ns();
                self.answer_ok(&s.header, &s.state, cycle)?;
                return Ok(at - sent);
            }
            let now = monotonic_ns();
            if now > limit {
                self.keep_up(RUNS)?;
                return Err(late(cycle, "actuation", now - sent, self.deadline));
            }
            let _ = states.listener().timed_wait(|_| {}, Duration::from_nanos(limit - now));
        }
    }

    fn answer_ok(&self, h: &Header, state: &Vector, cycle: u64) -> Result<(), Broken> {
        if h.version != BUS_VERSION || h.sender != Module::Bridge as u32 || h.run_id != self.run_id {
            let why = format!(
                "cycle {cycle}'s answer: version {} (want {BUS_VERSION}), sender {} (want 1), run id {} (want {})",
                h.version, h.sender, h.run_id, self.run_id
            );
            return Err(broken(HEADER, why));
        }
        if h.cycle != cycle {
            return Err(broken(CYCLE, format!("the actuation of cycle {cycle} was answered with cycle {}", h.cycle)));
        }
        if state.dim as usize != self.nx {
            let why = format!("cycle {cycle}: a state of dimension {} (the scene's state has {})", state.dim, self.nx);
            return Err(broken(DIMENSION, why));
        }
        if let Some(i) = state.as_slice().iter().position(|v| !v.is_finite()) {
            return Err(broken(FINITE, format!("cycle {cycle}: state component {i} is {}", state.v[i])));
        }
        Ok(())
    }

    /// [`Harness::keep_up`], then one plant state, if any.
    fn poll(&mut self, running: &'static str) -> Result<Option<PlantState>, Broken> {
        self.keep_up(running)?;
        let states = &self.ports().states;
        states.take_events();
        Ok(states.receive().ok().flatten())
    }

    /// Takes the heartbeats; breaks `running` if the bridge has exited and the heartbeat
    /// rule if it has been silent too long.
    fn keep_up(&mut self, running: &'static str) -> Result<(), Broken> {
        let beats = &self.ports().beats;
        beats.take_events();
        let mut beat = false;
        while let Ok(Some(b)) = beats.receive() {
            beat |= b.header.sender == Module::Bridge as u32;
        }
        if beat {
            self.last_beat = Some(Instant::now());
        }
        if let Some(status) = self.child.try_wait().ok().flatten() {
            return Err(exited(running, status));
        }
        if let Some(t) = self.last_beat.filter(|t| t.elapsed() > HEARTBEAT_GAP) {
            return Err(broken(BEATS, format!("no heartbeat for {:.1} s", t.elapsed().as_secs_f64())));
        }
        Ok(())
    }
}

fn late(cycle: u64, what: &str, by_ns: u64, deadline: Duration) -> Broken {
    broken(
        ON_TIME,
        format!(
            "the {what} of cycle {cycle}: no answer {:.0} ms after its due time (deadline {:.0} ms)",
            by_ns as f64 / 1e6,
            deadline.as_secs_f64() * 1e3
        ),
    )
}

fn exited(rule: &'static str, status: ExitStatus) -> Broken {
    broken(rule, format!("it exited ({status}) before the stop order"))
}
