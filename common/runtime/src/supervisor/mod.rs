//! The supervisor: starts the group, watches its health (heartbeats, child exits,
//! iceoryx2 dead nodes), restarts a crashed replanner or optimiser with a limit and a
//! back-off, records the run, and on completion or SIGINT/SIGTERM stops everyone
//! (stop → SIGTERM → SIGKILL), reaps every child and removes the group's files.
mod children;
pub mod outputs;

pub use outputs::Outcome;

use crate::scenario::{BridgeSpec, Scenario};
use crate::service::{self, ServiceArgs};
use aura_bus::*;
use children::{terminate_all, wait_all, Supervised};
use outputs::Recorder;
use std::collections::BTreeMap;
use std::os::unix::fs::DirBuilderExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The executables of the built-in services, found beside the supervisor's own.
pub fn service_program(module: Module) -> PathBuf {
    let name = match module {
        Module::Bridge => "aura-sim-bridge".to_string(),
        m => format!("aura-{}", m.name()),
    };
    let dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."));
    dir.join(name)
}

/// A run id no other run on this host shares.
fn new_run_id() -> u64 {
    let t =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
    t ^ ((std::process::id() as u64) << 40) ^ monotonic_ns().rotate_left(17)
}

/// Runs a scenario to the end; returns how it ended (its exit code tells the caller).
pub fn launch(scenario_path: &Path, out: Option<&Path>) -> Outcome {
    // Everything the group creates is the user's alone.
    nix::sys::stat::umask(nix::sys::stat::Mode::from_bits_truncate(0o077));
    let scenario = match Scenario::load(scenario_path) {
        Ok(s) => s,
        Err(e) => return Outcome::BadScenario(e.to_string()),
    };
    // Groups whose supervisor was killed outright (SIGKILL) left their root directory and
    // management segment: remove those of this user that are old and have no live node.
    let swept = Group::sweep_stale(Duration::from_secs(600));
    if !swept.is_empty() {
        tracing::info!(groups = swept.len(), "removed the leftovers of earlier killed groups");
    }
    let run_id = new_run_id();
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-{run_id:016x}", scenario.file.name)));
    match prepare_dir(&dir, &scenario) {
        Ok(()) => {}
        Err(e) => return Outcome::Internal(format!("cannot prepare {}: {e}", dir.display())),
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
    outcome
}

fn prepare_dir(dir: &Path, scenario: &Scenario) -> std::io::Result<()> {
    std::fs::DirBuilder::new().recursive(true).mode(0o700).create(dir)?;
    std::fs::write(dir.join("scenario.toml"), scenario.to_toml())?;
    std::fs::write(dir.join("scene.json"), scenario.scene.to_json())?;
    let _ = std::fs::remove_file(dir.join("processes.csv"));
    Ok(())
}

struct Supervisor<'a> {
    scenario: &'a Scenario,
    dir: &'a Path,
    group: &'a Group,
    run_id: u64,
}

impl Supervisor<'_> {
    fn new<'a>(
        scenario: &'a Scenario,
        dir: &'a Path,
        group: &'a Group,
        run_id: u64,
    ) -> crate::error::Result<Supervisor<'a>> {
        group.create_root()?;
        Ok(Supervisor { scenario, dir, group, run_id })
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
                let base = self.scenario.source.parent().unwrap_or(Path::new("."));
                let program = if argv[0].contains('/') { base.join(&argv[0]) } else { PathBuf::from(&argv[0]) };
                let mut a: Vec<String> = argv[1..].to_vec();
                a.extend(args.iter().cloned());
                Supervised::new(Module::Bridge, program, a, 0)
            }
            BridgeSpec::Builtin(_) => Supervised::new(Module::Bridge, service_program(Module::Bridge), args.clone(), 0),
        };
        vec![
            bridge,
            Supervised::new(Module::Executor, service_program(Module::Executor), args.clone(), 0),
            Supervised::new(Module::Replanner, service_program(Module::Replanner), args.clone(), max),
            Supervised::new(Module::Optimiser, service_program(Module::Optimiser), args.clone(), max),
            Supervised::new(Module::Synchroniser, service_program(Module::Synchroniser), args, 0),
        ]
    }

    fn run(&mut self) -> Outcome {
        match self.run_inner() {
            Ok(o) => o,
            Err(e) => Outcome::Internal(e.to_string()),
        }
    }

    fn run_inner(&mut self) -> crate::error::Result<Outcome> {
        let f = &self.scenario.file;
        let bus = Bus::join(self.group, Module::Supervisor, self.run_id)?;
        self.group
            .restrict_permissions()
            .map_err(|e| crate::error::RuntimeError::Io("shared memory permissions".into(), e))?;
        let beats = bus.inbox::<Heartbeat>(&names::HEARTBEAT)?;
        let reports = bus.inbox::<Report>(&names::REPORT)?;
        let records = bus.inbox::<CycleRecord>(&names::CYCLE_RECORD)?;
        let summaries = bus.inbox::<RunSummary>(&names::SUMMARY)?;
        let trees = bus.slice_inbox::<TreeHeader, TreeSegment>(&names::TREE)?;
        let plan_sets = bus.slice_inbox::<PlanSetHeader, PlanEntry>(&names::PLAN_SET)?;
        let health = bus.outbox::<Health>(&names::HEALTH)?;
        let control = bus.outbox::<RunControl>(&names::RUN_CONTROL)?;
        let waitset = service::waitset()?;
        let _g = [
            waitset.attach_notification(beats.listener()),
            waitset.attach_notification(reports.listener()),
            waitset.attach_notification(records.listener()),
            waitset.attach_notification(summaries.listener()),
            waitset.attach_notification(trees.listener()),
            waitset.attach_notification(plan_sets.listener()),
        ];
        let _tick = waitset.attach_interval(Duration::from_millis(50));
        // The SIGINT/SIGTERM handler is installed on the first wait: before any child exists.
        if service::sleep(&waitset, Duration::ZERO)?.is_some() {
            return Ok(Outcome::Interrupted);
        }
        let t0 = monotonic_ns();
        let started = Instant::now();
        let mut kids = self.children();
        for k in kids.iter_mut() {
            if let Err(e) = k.spawn(self.dir) {
                let why = format!("cannot start {} ({}): {e}", k.module.name(), k.program.display());
                terminate_all(&mut kids, Duration::from_secs_f64(f.supervision.stop_timeout_s));
                return Ok(Outcome::ServiceFailed(why));
            }
        }
        let mut rec = Recorder::default();
        let mut last_sweep = Instant::now();
        let mut finishing: Option<Instant> = None;
        let health_timeout = Duration::from_secs_f64(f.supervision.health_timeout_s);
        let backoff = Duration::from_millis(f.supervision.backoff_ms);
        let wall_limit =
            Duration::from_secs_f64(f.max_wall_s + f.offline.seconds * (f.offline.retries as f64 + 1.0) + 30.0);
        let nx = self.scenario.scene.start.len();
        let send_health = |m: Module, state: u32, pid: u32| {
            let _ = health.send(Health { header: bus.header(0), module: m as u32, state, pid, _pad: 0 });
        };
        let outcome = loop {
            if service::sleep(&waitset, Duration::from_millis(50))?.is_some() {
                tracing::warn!("signal received: stopping the group");
                break Outcome::Interrupted;
            }
            beats.take_events();
            while let Some(b) = beats.receive()? {
                if b.header.check(self.run_id).is_err() {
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
            collect(&reports, &records, &summaries, &trees, &plan_sets, &mut rec, self.run_id, nx)?;
            if rec.summary.is_some() && finishing.is_none() {
                finishing = Some(Instant::now());
            }
            if let Some(since) = finishing {
                if rec.tree_received || since.elapsed() > Duration::from_secs(3) {
                    break Outcome::of_summary(rec.summary.as_ref().expect("finishing"));
                }
                continue;
            }
            let mut failed = None;
            for k in kids.iter_mut() {
                if let Some(status) = k.reap() {
                    tracing::warn!(module = k.module.name(), pid = k.pid, %status, "exited");
                    send_health(k.module, HEALTH_DOWN, k.pid);
                    Group::cleanup_dead_nodes(bus.config());
                    if !k.schedule_restart(backoff) {
                        failed = Some(format!("{} exited ({status}) and may not be restarted", k.module.name()));
                    } else {
                        tracing::info!(module = k.module.name(), restart = k.restarts, "restart scheduled");
                    }
                } else if k.up && k.last_seen.elapsed() > health_timeout {
                    tracing::error!(module = k.module.name(), "no heartbeat for {health_timeout:?}: killing it");
                    k.signal(nix::sys::signal::Signal::SIGKILL);
                }
                if k.restart_at.is_some_and(|t| Instant::now() >= t) {
                    if let Err(e) = k.spawn(self.dir) {
                        failed = Some(format!("cannot restart {}: {e}", k.module.name()));
                    }
                }
            }
            if let Some(why) = failed {
                break Outcome::ServiceFailed(why);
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
            if started.elapsed() > wall_limit {
                break Outcome::NotReached("the supervisor's wall-clock limit".into());
            }
        };
        // Stop → SIGTERM → SIGKILL, reaping everyone.
        let _ = control.send(RunControl { header: bus.header(0), kind: CONTROL_STOP, _pad: 0 });
        let grace = Duration::from_secs_f64(f.supervision.stop_timeout_s);
        if !wait_all(&mut kids, grace) {
            terminate_all(&mut kids, grace);
        }
        collect(&reports, &records, &summaries, &trees, &plan_sets, &mut rec, self.run_id, nx)?;
        let wall = started.elapsed().as_secs_f64();
        let restarts: BTreeMap<&'static str, u32> = kids.iter().map(|k| (k.module.name(), k.restarts)).collect();
        outputs::write_all(self.dir, &self.scenario.scene, &rec, &outcome, wall, &restarts, t0)
            .map_err(|e| crate::error::RuntimeError::Io(format!("writing outputs to {}", self.dir.display()), e))?;
        Ok(outcome)
    }
}

/// Takes everything pending on the recording inboxes.
#[allow(clippy::too_many_arguments)]
fn collect(
    reports: &Inbox<Report>,
    records: &Inbox<CycleRecord>,
    summaries: &Inbox<RunSummary>,
    trees: &SliceInbox<TreeHeader, TreeSegment>,
    plan_sets: &SliceInbox<PlanSetHeader, PlanEntry>,
    rec: &mut Recorder,
    run_id: u64,
    nx: usize,
) -> crate::error::Result<()> {
    reports.take_events();
    records.take_events();
    summaries.take_events();
    trees.take_events();
    plan_sets.take_events();
    for r in reports.drain()? {
        if r.header.check(run_id).is_ok() {
            rec.reports.push(r);
        }
    }
    for r in records.drain()? {
        if r.header.check(run_id).is_ok() {
            rec.records.insert(r.header.cycle, r);
        }
    }
    for s in summaries.drain()? {
        if s.header.check(run_id).is_ok() {
            rec.summary = Some(s);
        }
    }
    while let Some(t) = trees.receive()? {
        if t.user_header().header.check(run_id).is_ok() {
            rec.tree = t.payload().to_vec();
            rec.tree_received = true;
        }
    }
    while let Some(p) = plan_sets.receive()? {
        if p.user_header().header.check(run_id).is_err() || p.user_header().plans == 0 {
            continue;
        }
        let path: Vec<[f64; 3]> = p
            .payload()
            .iter()
            .filter(|e| e.plan == 0 && e.role == ROLE_PATH)
            .map(|e| {
                let v = e.state.as_slice();
                [v[0], v[1], if nx >= 6 { v[2] } else { 0.0 }]
            })
            .collect();
        if rec.first_plan.is_empty() {
            rec.first_plan = path.clone();
        }
        rec.last_plan = path;
    }
    Ok(())
}
