//! The supervisor: starts the group, watches its health (heartbeats, child exits,
//! iceoryx2 dead nodes), restarts a crashed replanner or optimiser with a limit and a
//! back-off, records the run as it goes (every cycle record and report appended to the run
//! directory when it arrives), and on completion or SIGINT/SIGTERM stops everyone
//! (stop → SIGTERM → SIGKILL, to each child's process group), reaps every child and
//! removes the group's files. One run directory per run, locked for the run's life.
mod children;
pub mod journal;
pub mod outputs;
mod progress;
pub mod rebuild;
mod receipts;
pub mod rundir;
mod sweep;

pub use outputs::Outcome;

use crate::scenario::{BridgeSpec, Scenario, Strategy};
use crate::service::{self, ServiceArgs};
use aura_bus::*;
use aura_model::Scene;
use children::{terminate_all, wait_all, Supervised};
use journal::Journal;
use outputs::{Ending, Heard};
use progress::Progress;
use receipts::Receipts;
use std::collections::BTreeMap;
use std::os::unix::fs::DirBuilderExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A gap this long between two turns of the supervisor's loop (50 ms apart) means the
/// supervisor was not running.
const PAUSE_NOTICED: Duration = Duration::from_secs(2);

/// A module without its first heartbeat this long is said to be waited for, and again
/// every `WAIT_NOTE_EVERY`.
const WAIT_NOTE_FIRST: Duration = Duration::from_secs(2);
const WAIT_NOTE_EVERY: Duration = Duration::from_secs(5);

/// The executables of the built-in services, found in [`bin_dir`].
pub fn service_program(module: Module) -> PathBuf {
    let name = match module {
        Module::Bridge => "aura-sim-bridge".to_string(),
        m => format!("aura-{}", m.name()),
    };
    beside_supervisor(&name)
}

/// The program in the synchroniser's slot for a strategy: `aura-mppi` for the MPPI
/// baseline (it takes the synchroniser's role on the bus), `aura-synchroniser` otherwise.
pub fn synchroniser_program(strategy: Strategy) -> PathBuf {
    match strategy {
        Strategy::Mppi => beside_supervisor("aura-mppi"),
        _ => service_program(Module::Synchroniser),
    }
}

/// Whether a strategy runs the replanner and the optimiser (every one but MPPI).
pub fn has_planner(strategy: Strategy) -> bool {
    strategy != Strategy::Mppi
}

/// The environment variable naming the directory of the runtime's binaries (`aura launch
/// --bin-dir` sets it); without it they are beside the supervisor's own executable.
pub const BIN_DIR_ENV: &str = "AURA_BIN_DIR";

/// Where the built-in services' binaries are: `$AURA_BIN_DIR`, else the supervisor's own
/// directory.
pub fn bin_dir() -> PathBuf {
    if let Some(d) = std::env::var_os(BIN_DIR_ENV).filter(|d| !d.is_empty()) {
        let d = PathBuf::from(d);
        return std::path::absolute(&d).unwrap_or(d);
    }
    std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)).unwrap_or_else(|| PathBuf::from("."))
}

fn beside_supervisor(name: &str) -> PathBuf {
    bin_dir().join(name)
}

/// A run id no other run on this host shares.
fn new_run_id() -> u64 {
    let t =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
    t ^ ((std::process::id() as u64) << 40) ^ monotonic_ns().rotate_left(17)
}

/// Runs a scenario to the end; returns how it ended (its exit code tells the caller).
pub fn launch(scenario_path: &Path, out: Option<&Path>) -> Outcome {
    launch_with(scenario_path, out, false)
}

/// As [`launch`]; `replace`: a run directory that already holds a run is emptied of that
/// run's files first (otherwise it is refused, [`Outcome::RunDirRefused`]).
pub fn launch_with(scenario_path: &Path, out: Option<&Path>, replace: bool) -> Outcome {
    // Everything the group creates is the user's alone.
    nix::sys::stat::umask(nix::sys::stat::Mode::from_bits_truncate(0o077));
    let scenario = match Scenario::load(scenario_path) {
        Ok(s) => s,
        Err(e) => return Outcome::BadScenario(e.to_string()),
    };
    crate::telemetry::set_log_cap((scenario.file.supervision.log_cap_mib * (1u64 << 20) as f64) as u64);
    if let Err(why) = crate::signals::shm_room(&scenario) {
        return Outcome::ServiceFailed(why);
    }
    // Groups whose supervisor was killed outright (SIGKILL) left their root directory and
    // management segment (and maybe a bridge's children): those whose supervisor is known
    // dead go at once, unmarked ones once they are old and have no live node.
    let dead = sweep::sweep_dead_groups();
    let swept = Group::sweep_stale(Duration::from_secs(600));
    if !swept.is_empty() || !dead.is_empty() {
        tracing::info!(groups = swept.len() + dead.len(), "removed the leftovers of earlier killed groups");
    }
    let run_id = new_run_id();
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{run_id:016x}", scenario.file.name)));
    // The group's processes get the run directory as text.
    if std::path::absolute(&dir).ok().and_then(|d| d.to_str().map(drop)).is_none() {
        return Outcome::RunDirRefused(format!("{}: the path is not UTF-8", dir.display()));
    }
    // Held (locked) until this function returns.
    let held = match rundir::take(&dir, replace) {
        Ok(h) => h,
        Err(e @ rundir::RunDirError::Io { .. }) => return Outcome::Internal(e.to_string()),
        Err(e) => return Outcome::RunDirRefused(e.to_string()),
    };
    if let Err(e) = prepare_dir(&dir, &scenario) {
        return Outcome::Internal(format!("cannot prepare {}: {e}", dir.display()));
    }
    let dir = std::fs::canonicalize(&dir).unwrap_or(dir);
    let mut group = Group::for_run(run_id);
    group.base_config = scenario.file.iceoryx2_config.clone();
    let outcome = match Supervisor::new(&scenario, &dir, &group, run_id) {
        Ok(mut s) => s.run(),
        Err(e) => Outcome::Internal(e.to_string()),
    };
    let left = group.remove_leftovers();
    if !left.is_empty() {
        tracing::info!(files = left.len(), "removed the group's leftover shared memory");
    }
    drop(held);
    outcome
}

fn prepare_dir(dir: &Path, scenario: &Scenario) -> std::io::Result<()> {
    std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir)?;
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml())?;
    std::fs::write(dir.join("scene.json"), scenario.scene.to_json())?;
    Ok(())
}

struct Supervisor<'a> {
    scenario: &'a Scenario,
    dir: &'a Path,
    group: &'a Group,
    run_id: u64,
    /// Time the supervisor itself did not run (stopped, or starved of the CPU): not held
    /// against the group's heartbeats or the wall-clock limit.
    paused: std::cell::Cell<Duration>,
}

/// The inboxes whose messages go into the run's records.
struct Inboxes {
    reports: Inbox<Report>,
    records: Inbox<CycleRecord>,
    summaries: Inbox<RunSummary>,
    trees: SliceInbox<TreeHeader, TreeSegment>,
    plan_sets: SliceInbox<PlanSetHeader, PlanEntry>,
    /// Receipts for the records (the synchroniser's back-pressure and re-sending).
    acks: Outbox<RecordAck>,
}

/// Everything heard on the bus that goes into the outputs: records and reports go to disk
/// at once (the journal); the rest is small and kept for the end.
struct Recorder<'a> {
    scene: &'a Scene,
    run_id: u64,
    /// The scenario's message sizes, for `aura_bus::validate`.
    limits: Limits,
    journal: Journal,
    /// The first write to the journal that failed: it ends the run.
    journal_error: Option<String>,
    progress: Progress,
    last_observed: Vec<f64>,
    summary: Option<RunSummary>,
    tree: Vec<TreeSegment>,
    tree_received: bool,
    /// Workspace paths of the best plan of the first and of the latest plan set.
    first_plan: Vec<[f64; 3]>,
    first_plan_cost: Option<f64>,
    last_plan: Vec<[f64; 3]>,
    /// Messages refused (malformed, from the wrong sender or another run).
    refused: u64,
    /// The records' `seq`s on disk, and the last receipt sent (through, highest).
    receipts: Receipts,
    acked: (u64, u64),
}

impl Recorder<'_> {
    /// Counts a refused message and logs it with its claimed sender (the first 20, then
    /// every 1000th: a sick sender cannot flood the log).
    fn refuse(&mut self, spec: &names::ServiceSpec, header: &Header, why: &str) {
        self.refused += 1;
        self.progress.refused = self.refused;
        if self.refused <= 20 || self.refused.is_multiple_of(1000) {
            tracing::warn!(refused = self.refused, "{}", refusal(spec, header, why));
        }
    }

    fn journal_failed(&mut self, e: std::io::Error) {
        if self.journal_error.is_none() {
            let why = format!("appending to the records in {}: {e}", self.journal.dir().display());
            tracing::error!("{why}: stopping the group");
            self.journal_error = Some(why);
        }
    }

    /// Why a message of `spec` cannot be used, if it cannot: its header (layout, run), its
    /// sender, then its body against the scenario's sizes (`aura_bus::validate`).
    fn check<T: Validate + HasHeader>(&self, spec: &names::ServiceSpec, m: &T) -> Result<(), String> {
        m.header().check(self.run_id)?;
        m.validate_from(expected_senders(spec), &self.limits)
    }

    /// The messages of `received` that pass [`Recorder::check`]; the rest are refused.
    fn admitted<T: Validate + HasHeader>(&mut self, spec: &names::ServiceSpec, received: Vec<T>) -> Vec<T> {
        let mut kept = Vec::with_capacity(received.len());
        for m in received {
            match self.check(spec, &m) {
                Ok(()) => kept.push(m),
                Err(why) => self.refuse(spec, m.header(), &why),
            }
        }
        kept
    }

    fn check_slice<H: ValidateSlice<E> + HasHeader, E>(
        &self,
        spec: &names::ServiceSpec,
        h: &H,
        records: &[E],
    ) -> Result<(), String> {
        h.header().check(self.run_id)?;
        h.validate_slice_from(expected_senders(spec), records, &self.limits)
    }

    /// Takes everything pending on the recording inboxes; records and reports go to disk.
    fn collect(&mut self, inbox: &Inboxes) -> crate::error::Result<()> {
        inbox.reports.take_events();
        inbox.records.take_events();
        inbox.summaries.take_events();
        inbox.trees.take_events();
        inbox.plan_sets.take_events();
        let reports = self.admitted(&names::REPORT, inbox.reports.drain()?);
        if let Err(e) = self.journal.reports(&reports) {
            self.journal_failed(e);
        }
        let mut records = self.admitted(&names::CYCLE_RECORD, inbox.records.drain()?);
        records.retain(|r| self.receipts.take(u64::from(r.seq)));
        if let Err(e) = self.journal.records(&records) {
            self.journal_failed(e);
        }
        let receipt = (self.receipts.through, self.receipts.highest());
        if receipt != self.acked {
            let ack = RecordAck {
                header: Header::now(Module::Supervisor, self.run_id, 0),
                through: receipt.0,
                highest: receipt.1,
            };
            if inbox.acks.send(ack).is_ok() {
                self.acked = receipt;
            }
        }
        for r in &records {
            let obs = r.observed.as_slice();
            self.progress.cost += outputs::distance(self.scene, &self.last_observed, obs).unwrap_or(0.0);
            self.last_observed = obs.to_vec();
            self.progress.cycle = self.progress.cycle.max(r.header.cycle);
            self.progress.fallbacks += u64::from(r.fallbacks.count_ones());
            self.progress.cycle_done();
        }
        for s in inbox.summaries.drain()? {
            match self.check(&names::SUMMARY, &s) {
                Ok(()) => self.summary = Some(s),
                Err(why) => self.refuse(&names::SUMMARY, &s.header, &why),
            }
        }
        while let Some(t) = inbox.trees.receive()? {
            let h = *t.user_header();
            match self.check_slice(&names::TREE, &h, t.payload()) {
                Ok(()) => {
                    self.tree = t.payload().to_vec();
                    self.tree_received = true;
                }
                Err(why) => self.refuse(&names::TREE, &h.header, &why),
            }
        }
        while let Some(p) = inbox.plan_sets.receive()? {
            let h = *p.user_header();
            if let Err(why) = self.check_slice(&names::PLAN_SET, &h, p.payload()) {
                self.refuse(&names::PLAN_SET, &h.header, &why);
                continue;
            }
            if h.plans == 0 {
                continue;
            }
            let scene = self.scene;
            let path: Vec<[f64; 3]> = p
                .payload()
                .iter()
                .filter(|e| e.plan == 0 && e.role == ROLE_PATH)
                .filter_map(|e| outputs::position(scene, e.state.as_slice()))
                .collect();
            if self.first_plan.is_empty() {
                self.first_plan = path.clone();
                self.first_plan_cost = p.payload().iter().find(|e| e.plan == 0).map(|e| e.cost);
            }
            self.last_plan = path;
        }
        Ok(())
    }

    /// `collect` where an error cannot be returned (between reaps at shutdown).
    fn collect_quietly(&mut self, inbox: &Inboxes) {
        if let Err(e) = self.collect(inbox) {
            tracing::warn!("while stopping: {e}");
        }
    }
}

impl Supervisor<'_> {
    fn new<'a>(
        scenario: &'a Scenario,
        dir: &'a Path,
        group: &'a Group,
        run_id: u64,
    ) -> crate::error::Result<Supervisor<'a>> {
        group.create_root()?;
        if let Err(e) = sweep::mark(group) {
            tracing::warn!("cannot mark the group root as this supervisor's: {e}");
        }
        Ok(Supervisor { scenario, dir, group, run_id, paused: Default::default() })
    }

    fn children(&self) -> Vec<Supervised> {
        let args = ServiceArgs {
            run_dir: self.dir.to_path_buf(),
            run_id: self.run_id,
            prefix: self.group.prefix.clone(),
            root: self.group.root.clone(),
        }
        .to_argv();
        let max = self.scenario.file.supervision.max_restarts;
        let bridge = match &self.scenario.file.bridge {
            BridgeSpec::Command(argv) => {
                // A path is already absolute (resolved against the scenario's directory when
                // it was read); a bare name is looked up on PATH.
                let program = PathBuf::from(&argv[0]);
                let mut a: Vec<String> = argv[1..].to_vec();
                a.extend(args.iter().cloned());
                Supervised::new(Module::Bridge, program, a, 0)
            }
            BridgeSpec::Builtin(_) => Supervised::new(Module::Bridge, service_program(Module::Bridge), args.clone(), 0),
        };
        let strategy = self.scenario.file.strategy;
        let mut kids =
            vec![bridge, Supervised::new(Module::Executor, service_program(Module::Executor), args.clone(), 0)];
        if has_planner(strategy) {
            kids.push(Supervised::new(Module::Replanner, service_program(Module::Replanner), args.clone(), max));
            kids.push(Supervised::new(Module::Optimiser, service_program(Module::Optimiser), args.clone(), max));
        }
        kids.push(Supervised::new(Module::Synchroniser, synchroniser_program(strategy), args, 0));
        kids
    }

    fn run(&mut self) -> Outcome {
        match self.run_inner() {
            Ok(o) => o,
            Err(e) => Outcome::Internal(e.to_string()),
        }
    }

    fn run_inner(&mut self) -> crate::error::Result<Outcome> {
        let f = &self.scenario.file;
        let scene = &self.scenario.scene;
        let bus = Bus::join(self.group, Module::Supervisor, self.run_id)?;
        self.group
            .restrict_permissions()
            .map_err(|e| crate::error::RuntimeError::Io("shared memory permissions".into(), e))?;
        let beats = bus.inbox::<Heartbeat>(&names::HEARTBEAT)?;
        let inbox = Inboxes {
            reports: bus.inbox::<Report>(&names::REPORT)?,
            records: bus.inbox::<CycleRecord>(&names::CYCLE_RECORD)?,
            summaries: bus.inbox::<RunSummary>(&names::SUMMARY)?,
            trees: bus.slice_inbox::<TreeHeader, TreeSegment>(&names::TREE)?,
            plan_sets: bus.slice_inbox::<PlanSetHeader, PlanEntry>(&names::PLAN_SET)?,
            acks: bus.outbox::<RecordAck>(&names::RECORD_ACK)?,
        };
        let health = bus.outbox::<Health>(&names::HEALTH)?;
        let control = bus.outbox::<RunControl>(&names::RUN_CONTROL)?;
        let waitset = service::waitset()?;
        let _g = [
            waitset.attach_notification(beats.listener()),
            waitset.attach_notification(inbox.reports.listener()),
            waitset.attach_notification(inbox.records.listener()),
            waitset.attach_notification(inbox.summaries.listener()),
            waitset.attach_notification(inbox.trees.listener()),
            waitset.attach_notification(inbox.plan_sets.listener()),
        ];
        let _tick = waitset.attach_interval(Duration::from_millis(50));
        let t0 = monotonic_ns();
        let started = Instant::now();
        let (nx, nu) = outputs::dims(scene);
        let journal = Journal::create(self.dir, nx, nu, t0).map_err(|e| {
            crate::error::RuntimeError::Io(format!("creating the records in {}", self.dir.display()), e)
        })?;
        let mut rec = Recorder {
            scene,
            run_id: self.run_id,
            limits: service::limits_of(self.scenario),
            journal,
            journal_error: None,
            progress: Progress::new(),
            last_observed: scene.start.clone(),
            summary: None,
            tree: Vec::new(),
            tree_received: false,
            first_plan: Vec::new(),
            first_plan_cost: None,
            last_plan: Vec::new(),
            refused: 0,
            receipts: Receipts::default(),
            acked: (0, 0),
        };
        let grace = Duration::from_secs_f64(f.supervision.stop_timeout_s);
        let mut kids = self.children();
        // A signal before or during the starts (its handler is installed in main) ends
        // the run here, with its summary.
        let outcome = children::spawn_all(&mut kids, self.dir, self.run_id);
        let outcome = match outcome {
            Some(o) => o,
            None => match self.watch(&bus, &waitset, &beats, &inbox, &health, &mut kids, &mut rec, started) {
                Ok(o) => o,
                Err(e) => Outcome::Internal(e.to_string()),
            },
        };
        // Stop → SIGTERM → SIGKILL, reaping everyone (and draining the inboxes meanwhile).
        let _ = control.send(RunControl { header: bus.header(0), kind: CONTROL_STOP, _pad: 0 });
        if !wait_all(&mut kids, grace, &mut || rec.collect_quietly(&inbox)) {
            terminate_all(&mut kids, grace, &mut || rec.collect_quietly(&inbox));
        }
        for k in &kids {
            k.kill_leftover_groups();
        }
        rec.collect_quietly(&inbox);
        rec.progress.finish();
        let wall = started.elapsed().as_secs_f64();
        let restarts: BTreeMap<String, u32> = kids.iter().map(|k| (k.module.name().to_string(), k.restarts)).collect();
        let Recorder { journal, summary, tree, first_plan, first_plan_cost, last_plan, refused, receipts, .. } = rec;
        // A disk that fills at the end fails the run by name, like one that filled during it.
        let mut outcome = outcome;
        let failed = |outcome: &mut Outcome, what: &str, e: std::io::Error| {
            *outcome = match &*outcome {
                Outcome::RecordsFailed(why) => Outcome::RecordsFailed(format!("{why}; {what} not written")),
                _ => Outcome::RecordsFailed(format!("writing {what} in {}: {e}", self.dir.display())),
            };
        };
        if let Err(e) = journal.finish() {
            failed(&mut outcome, "the sorted records", e);
        }
        // The strategy as the scenario file spells it.
        let strategy = serde_json::to_value(self.scenario.file.strategy)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let heard = Heard {
            tree: &tree,
            first_plan: &first_plan,
            last_plan: &last_plan,
            summary: summary.as_ref(),
            refused: Some(refused),
            first_plan_cost,
            strategy: Some(strategy.as_str()),
            receipts: Some(&receipts),
            paused_s: self.paused.get().as_secs_f64(),
        };
        // A goal reached with a late bridge is no plain success: the outcome says so.
        if outcome == Outcome::Goal {
            if let Some(late) = journal::OnDisk::read(self.dir).ok().and_then(|d| outputs::late_words(&d.answers)) {
                outcome = Outcome::GoalLate(late);
            }
        }
        if let Err(e) = outputs::write_summary(self.dir, scene, &heard, &Ending::of(&outcome), wall, &restarts) {
            failed(&mut outcome, "summary.json or picture.svg", e);
            return Ok(outcome);
        }
        if let Ok(v) = std::fs::read_to_string(self.dir.join("summary.json"))
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|e| e.to_string()))
        {
            crate::telemetry::say(format_args!("aura: {}; {}", outputs::plain_summary(&v), self.dir.display()));
        }
        Ok(outcome)
    }

    /// The run itself: health, records, restarts, until it ends; returns how.
    #[allow(clippy::too_many_arguments)]
    fn watch(
        &self,
        bus: &Bus,
        waitset: &aura_bus::iceoryx2::prelude::WaitSet<aura_bus::iceoryx2::prelude::ipc::Service>,
        beats: &Inbox<Heartbeat>,
        inbox: &Inboxes,
        health: &Outbox<Health>,
        kids: &mut [Supervised],
        rec: &mut Recorder,
        started: Instant,
    ) -> crate::error::Result<Outcome> {
        let f = &self.scenario.file;
        let mut last_sweep = Instant::now();
        let mut finishing: Option<Instant> = None;
        let health_timeout = Duration::from_secs_f64(f.supervision.health_timeout_s);
        let backoff = Duration::from_millis(f.supervision.backoff_ms);
        // The backstop: the whole run, every offline round (wall time), and a margin.
        let offline_wall = f.offline.seconds * self.scenario.wall_per_plant_second().max(1.0);
        let wall_limit =
            Duration::try_from_secs_f64(f.max_wall_s + offline_wall * (f.offline.retries as f64 + 1.0) + 30.0)
                .unwrap_or(Duration::MAX);
        let send_health = |m: Module, state: u32, pid: u32| {
            let _ = health.send(Health { header: bus.header(0), module: m as u32, state, pid, _pad: 0 });
        };
        let mut last_turn = Instant::now();
        let mut next_wait_note = WAIT_NOTE_FIRST;
        loop {
            if service::sleep(waitset, Duration::from_millis(50))?.is_some() {
                tracing::warn!("signal received: stopping the group");
                return Ok(Outcome::Interrupted);
            }
            // The loop turns every 50 ms: a longer gap is the supervisor's own absence.
            let gap = std::mem::replace(&mut last_turn, Instant::now()).elapsed();
            if gap > PAUSE_NOTICED {
                self.paused.set(self.paused.get() + gap);
                tracing::warn!(
                    seconds = gap.as_secs_f64(),
                    "the supervisor did not run for {:.1} s (stopped or starved): that time is not held against the group",
                    gap.as_secs_f64()
                );
                for k in kids.iter_mut() {
                    k.last_seen = Instant::now();
                    k.started = k.started.checked_add(gap).unwrap_or(k.started);
                }
            }
            beats.take_events();
            while let Some(b) = beats.receive()? {
                if let Err(why) = rec.check(&names::HEARTBEAT, &b) {
                    rec.refuse(&names::HEARTBEAT, &b.header, &why);
                    continue;
                }
                // A bridge may be a wrapper around the process that speaks the bus: its pid is
                // not checked (it is never restarted, so no stale heartbeat can mislead).
                let ours = |k: &Supervised| {
                    k.module as u32 == b.header.sender && (k.pid == b.pid || k.module == Module::Bridge)
                };
                if let Some(k) = kids.iter_mut().find(|k| ours(k)) {
                    k.last_seen = Instant::now();
                    if !k.up && k.running() {
                        k.up = true;
                        tracing::info!(module = k.module.name(), pid = k.pid, "up");
                        send_health(k.module, HEALTH_UP, k.pid);
                    }
                }
            }
            rec.collect(inbox)?;
            if let Some(why) = &rec.journal_error {
                return Ok(Outcome::RecordsFailed(why.clone()));
            }
            if rec.summary.is_some() && finishing.is_none() {
                finishing = Some(Instant::now());
            }
            if let Some(since) = finishing {
                // The final tree comes from the replanner: without one there is none to wait for.
                let no_tree = !has_planner(f.strategy);
                if no_tree || rec.tree_received || since.elapsed() > Duration::from_secs(3) {
                    return Ok(Outcome::of_summary(rec.summary.as_ref().expect("finishing")));
                }
                continue;
            }
            let mut failed = None;
            let secs = f.supervision.health_timeout_s;
            // The wait for a first heartbeat is said, with its limit, so a slow or broken
            // start is not silence.
            let waiting: Vec<&str> = kids.iter().filter(|k| k.running() && !k.up).map(|k| k.module.name()).collect();
            let waited = kids.iter().filter(|k| k.running() && !k.up).map(|k| k.started.elapsed()).max();
            match waited {
                Some(w) if w >= next_wait_note => {
                    crate::telemetry::say(format_args!(
                        "aura: waiting for the first heartbeat of {}: {:.0} s of {secs} s (supervision.health_timeout_s)",
                        waiting.join(", "),
                        w.as_secs_f64()
                    ));
                    next_wait_note = w + WAIT_NOTE_EVERY;
                }
                None => next_wait_note = WAIT_NOTE_FIRST,
                _ => {}
            }
            for k in kids.iter_mut() {
                if let Some(status) = k.reap() {
                    tracing::warn!(module = k.module.name(), pid = k.pid, %status, "exited");
                    send_health(k.module, HEALTH_DOWN, k.pid);
                    Group::cleanup_dead_nodes(bus.config());
                    let killed_for = k.killed_for.take();
                    if !k.schedule_restart(backoff) {
                        let words = k.log_words();
                        failed = Some(match killed_for {
                            Some(why) => format!(
                                "{} {why}; it was killed ({status}) and may not be restarted{words}",
                                k.module.name()
                            ),
                            None => format!("{} exited ({status}) and may not be restarted{words}", k.module.name()),
                        });
                    } else {
                        tracing::info!(module = k.module.name(), restart = k.restarts, "restart scheduled");
                    }
                } else if k.running() && k.killed_for.is_none() {
                    // Silent from its start, or silent since its last heartbeat: hung.
                    let why = if !k.up && k.started.elapsed() > health_timeout {
                        Some(format!("sent no heartbeat within {secs} s of its start"))
                    } else if k.up && k.last_seen.elapsed() > health_timeout {
                        Some(format!("sent no heartbeat for {secs} s"))
                    } else {
                        None
                    };
                    if let Some(why) = why {
                        tracing::error!(module = k.module.name(), pid = k.pid, "{why}: killing its process group");
                        k.signal(nix::sys::signal::Signal::SIGKILL);
                        k.killed_for = Some(why);
                    }
                }
                if k.restart_at.is_some_and(|t| Instant::now() >= t) {
                    if let Err(e) = k.spawn(self.dir, self.run_id) {
                        failed = Some(format!("cannot restart {}: {e}", k.module.name()));
                    }
                }
            }
            if let Some(why) = failed {
                return Ok(Outcome::ServiceFailed(why));
            }
            // iceoryx2's own dead-node detection, once a second: catches a member that is
            // not our child (a bridge's helper process) and frees what it held.
            if last_sweep.elapsed() > Duration::from_secs(1) {
                last_sweep = Instant::now();
                let dead = Group::cleanup_dead_nodes(bus.config());
                if dead > 0 {
                    tracing::warn!(dead, "cleaned up dead iceoryx2 nodes");
                }
            }
            if started.elapsed().saturating_sub(self.paused.get()) > wall_limit {
                return Ok(Outcome::NotReached("the supervisor's wall-clock limit".into()));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_malformed_message_from_a_sick_sender_is_refused_and_counted_not_used() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/scenarios/car_two_routes.toml");
        let scenario = Scenario::load(&path).expect("test scenario");
        let dir = std::env::temp_dir().join(format!("aura-supervisor-check-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let scene = &scenario.scene;
        let mut rec = Recorder {
            scene,
            run_id: 7,
            limits: service::limits_of(&scenario),
            journal: Journal::create(&dir, 3, 2, 0).unwrap(),
            journal_error: None,
            progress: Progress::default(),
            last_observed: scene.start.clone(),
            summary: None,
            tree: Vec::new(),
            tree_received: false,
            first_plan: Vec::new(),
            first_plan_cost: None,
            last_plan: Vec::new(),
            refused: 0,
            receipts: Receipts::default(),
            acked: (0, 0),
        };
        let good = CycleRecord {
            header: Header::now(Module::Synchroniser, 7, 1),
            observed: Vector::from_slice(&[0.0, 1.0, 0.0]),
            nominal: Vector::from_slice(&[0.0, 1.0, 0.0]),
            control: Vector::from_slice(&[1.0, 0.0]),
            plan: 0,
            source: SOURCE_PLANNER,
            fallbacks: 0,
            seq: 1,
            last_input_ns: 0,
            decided_ns: 0,
        };
        assert!(rec.check(&names::CYCLE_RECORD, &good).is_ok());
        // A short vector (what `v[0], v[1]` would have read past), a NaN, a foreign sender,
        // another run, a wild dimension.
        let short = CycleRecord { observed: Vector::from_slice(&[0.5]), ..good };
        let mut nan = good;
        nan.control.v[1] = f64::NAN;
        let foreign = CycleRecord { header: Header::now(Module::Replanner, 7, 1), ..good };
        let other_run = CycleRecord { header: Header::now(Module::Synchroniser, 8, 1), ..good };
        let mut wild = good;
        wild.nominal.dim = u32::MAX;
        for bad in [short, nan, foreign, other_run, wild] {
            let why = rec.check(&names::CYCLE_RECORD, &bad).expect_err("refused");
            rec.refuse(&names::CYCLE_RECORD, &bad.header, &why);
        }
        assert_eq!(rec.refused, 5);
        // A plan set whose entries are too short for the scene's states.
        let entry = PlanEntry {
            plan: 0,
            role: ROLE_PATH,
            cost: 1.0,
            state: Vector::from_slice(&[1.0]),
            control: Vector::default(),
            node: 0,
        };
        let header =
            PlanSetHeader { header: Header::now(Module::Replanner, 7, 1), plans: 1, ..PlanSetHeader::default() };
        assert!(rec.check_slice(&names::PLAN_SET, &header, &[entry]).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
