//! What every module process shares: its arguments, joining the group, heartbeats, the
//! supervisor's stop order, work and hop reports, and sleeping in a `WaitSet`.
use crate::error::{other, Result};
use crate::scenario::Scenario;
use aura_bus::iceoryx2::port::listener::Listener;
use aura_bus::iceoryx2::prelude::*;
use aura_bus::iceoryx2::waitset::WaitSetRunResult;
use aura_bus::{
    monotonic_ns, names, Bus, Group, Heartbeat, Inbox, Limits, Module, Outbox, Report, RunControl, CONTROL_STOP,
};
use aura_model::{Scene, System, SystemVisitor};
use std::cell::Cell;
use std::path::PathBuf;
use std::time::Duration;

/// The environment variable in which the supervisor passes its pid to its children.
pub const SUPERVISOR_PID_ENV: &str = "AURA_SUPERVISOR_PID";

/// The nice value the replanner and the optimiser give themselves.
pub const WORKER_NICE: i32 = 10;

/// How often an idle module says it is alive.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(250);

/// The command line every module process is started with (by the supervisor).
#[derive(Debug, Clone, PartialEq)]
pub struct ServiceArgs {
    /// The run directory: holds the resolved scenario `scenario.toml`.
    pub run_dir: PathBuf,
    pub run_id: u64,
    pub prefix: String,
    pub root: PathBuf,
}

impl ServiceArgs {
    /// As arguments for a child process.
    pub fn to_argv(&self) -> Vec<String> {
        vec![
            "--run-dir".into(),
            self.run_dir.display().to_string(),
            "--run-id".into(),
            self.run_id.to_string(),
            "--prefix".into(),
            self.prefix.clone(),
            "--root".into(),
            self.root.display().to_string(),
        ]
    }

    /// Parses what [`ServiceArgs::to_argv`] wrote (paths may be any bytes; the rest text).
    pub fn parse<A: Into<std::ffi::OsString>>(argv: impl IntoIterator<Item = A>) -> Result<ServiceArgs> {
        let mut it = argv.into_iter().map(Into::into);
        let (mut run_dir, mut run_id, mut prefix, mut root) = (None, None, None, None);
        while let Some(flag) = it.next() {
            let flag = flag.to_string_lossy().into_owned();
            let value = it.next().ok_or_else(|| other(format!("{flag} needs a value")))?;
            let text =
                || value.to_str().map(str::to_string).ok_or_else(|| other(format!("{flag}: not UTF-8: {value:?}")));
            match flag.as_str() {
                "--run-dir" => run_dir = Some(PathBuf::from(&value)),
                "--run-id" => {
                    let v = text()?;
                    run_id = Some(v.parse().map_err(|_| other(format!("--run-id: not a number: {v}")))?)
                }
                "--prefix" => prefix = Some(text()?),
                "--root" => root = Some(PathBuf::from(&value)),
                _ => return Err(other(format!("unknown argument {flag}"))),
            }
        }
        let need = |what: &str| other(format!("missing --{what} (this program is started by aura-supervisor)"));
        Ok(ServiceArgs {
            run_dir: run_dir.ok_or_else(|| need("run-dir"))?,
            run_id: run_id.ok_or_else(|| need("run-id"))?,
            prefix: prefix.ok_or_else(|| need("prefix"))?,
            root: root.ok_or_else(|| need("root"))?,
        })
    }

    pub fn group(&self, scenario: &Scenario) -> Group {
        Group {
            prefix: self.prefix.clone(),
            root: self.root.clone(),
            base_config: scenario.file.iceoryx2_config.clone(),
        }
    }
}

/// A module's membership of the running group.
#[derive(Debug)]
pub struct Ctx {
    pub bus: Bus,
    pub scenario: Scenario,
    pub args: ServiceArgs,
    /// Sizes every received message is checked against.
    pub limits: Limits,
    heartbeat: Outbox<Heartbeat>,
    control: Inbox<RunControl>,
    report: Outbox<Report>,
    last_beat_ns: Cell<u64>,
    pub(crate) refused: Cell<u64>,
}

/// The sizes of a scenario's messages: its system's dimensions and its limits.
pub fn limits_of(scenario: &Scenario) -> Limits {
    let (nx, nu) = crate::supervisor::outputs::dims(&scenario.scene);
    let f = &scenario.file;
    Limits {
        nx,
        nu,
        max_children: f.limits.max_children,
        max_path: f.limits.max_path,
        plans: f.replan.plans,
        samples: f.optimise.samples,
        max_tree_edges: f.limits.max_tree_edges,
        max_cycles: f.max_cycles,
        max_iterations: f.offline.iterations.max(f.replan.iterations).max(f.replan.restart_iterations),
        max_steps: f.optimise.steps as u64,
    }
}

/// Why a module's loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The supervisor said stop.
    Stopped,
    /// SIGINT or SIGTERM.
    Signalled,
}

impl Ctx {
    /// Loads the resolved scenario and joins the group as `module`.
    pub fn open(module: Module, args: ServiceArgs) -> Result<Ctx> {
        let scenario = Scenario::load(args.run_dir.join("scenario.toml"))?;
        let bus = Bus::join(&args.group(&scenario), module, args.run_id)?;
        let heartbeat = bus.outbox(&names::HEARTBEAT)?;
        let control = bus.inbox(&names::RUN_CONTROL)?;
        let report = bus.outbox(&names::REPORT)?;
        let limits = limits_of(&scenario);
        Ok(Ctx {
            bus,
            scenario,
            args,
            limits,
            heartbeat,
            control,
            report,
            last_beat_ns: Cell::new(0),
            refused: Cell::new(0),
        })
    }

    /// Says "alive" unless it was said within a fifth of the heartbeat period: a module
    /// woken at bus speed must not flood the supervisor's heartbeat buffer.
    pub fn keep_alive(&self, cycle: u64) {
        let now = monotonic_ns();
        if now.saturating_sub(self.last_beat_ns.get()) >= HEARTBEAT_PERIOD.as_nanos() as u64 / 5 {
            self.heartbeat(cycle);
        }
    }

    /// Call once every port is created: the supervisor then reports this module up.
    pub fn heartbeat(&self, cycle: u64) {
        self.last_beat_ns.set(monotonic_ns());
        let beat = Heartbeat { header: self.bus.header(cycle), pid: std::process::id(), _pad: 0 };
        if let Err(e) = self.heartbeat.send(beat) {
            tracing::warn!("cannot send a heartbeat: {e}");
        }
    }

    pub fn control_listener(&self) -> &Listener<ipc::Service> {
        self.control.listener()
    }

    /// Whether the supervisor has ordered a stop (consumes its messages).
    pub fn stop_requested(&self) -> bool {
        self.control.take_events();
        let mut stop = false;
        while let Ok(Some(c)) = self.control.receive() {
            if self.admit_valid("a run control", &c.header, &[Module::Supervisor], &c) && c.kind == CONTROL_STOP {
                tracing::info!(cycle = c.header.cycle, stamp_ns = c.header.stamp_ns, "stop ordered");
                stop = true;
            }
        }
        stop
    }

    /// Publishes a report (work done or a hop's latency).
    pub fn report(&self, r: Report) {
        if let Err(e) = self.report.send(r) {
            tracing::warn!("cannot send a report: {e}");
        }
    }

    /// A report of `what` in `cycle` from `start_ns` to `end_ns`.
    pub fn report_span(&self, cycle: u64, what: u32, start_ns: u64, end_ns: u64, budget: u64, unit: u32, done: u64) {
        self.report(Report {
            header: self.bus.header(cycle),
            unit,
            what,
            start_ns,
            end_ns,
            budget,
            done,
            ..Report::default()
        });
    }

    /// A hop report: the input `what` of `cycle`, published at `sent_ns`, taken at `received_ns`.
    pub fn report_hop(&self, cycle: u64, what: u32, sent_ns: u64, received_ns: u64) {
        self.report_span(cycle, what, sent_ns, received_ns, 0, aura_bus::UNIT_NANOSECONDS, 0);
    }
}

/// Sleeps in `waitset` for at most `timeout` (the next heartbeat at the latest); returns
/// `Some(Exit::Signalled)` on SIGINT/SIGTERM/SIGHUP (at once if one came before).
pub fn sleep(waitset: &WaitSet<ipc::Service>, timeout: Duration) -> Result<Option<Exit>> {
    let wait = |t: Duration| {
        waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, t)
            .map_err(|e| other(format!("waitset: {e:?}")))
    };
    if crate::signals::requested().is_some() {
        return Ok(Some(Exit::Signalled));
    }
    let mut r = wait(timeout.min(HEARTBEAT_PERIOD))?;
    if r == WaitSetRunResult::Interrupt {
        // The wait ended with EINTR: a SIGINT/SIGTERM, or any other signal. Linux also
        // interrupts epoll_wait when a stopped process is continued (SIGSTOP or Ctrl-Z, then
        // SIGCONT), with no handler at all: that must not end the module, or the run. A wait
        // of zero tells them apart: it starts by checking for a termination request.
        r = wait(Duration::ZERO)?;
    }
    Ok(match r {
        WaitSetRunResult::TerminationRequest => Some(Exit::Signalled),
        _ if crate::signals::requested().is_some() => Some(Exit::Signalled),
        _ => None,
    })
}

/// A waitset with the heartbeat interval attached: the caller attaches its listeners.
pub fn waitset() -> Result<WaitSet<ipc::Service>> {
    WaitSetBuilder::new().create::<ipc::Service>().map_err(|e| other(format!("cannot create a waitset: {e:?}")))
}

/// A module body written once for every system: the scenario's scene picks the dynamics
/// (state and control dimensions) at run time.
pub trait SystemBody {
    fn run<const NX: usize, const NU: usize, S: System<NX, NU>>(ctx: Ctx, system: &S, scene: &Scene) -> Result<Exit>;
}

/// Runs `B` with the system of the context's scene.
pub fn run_for_scene<B: SystemBody>(ctx: Ctx) -> Result<Exit> {
    struct Visit<B>(Ctx, std::marker::PhantomData<B>);
    impl<B: SystemBody> SystemVisitor for Visit<B> {
        type Output = Result<Exit>;
        fn visit<const NX: usize, const NU: usize, S: System<NX, NU>>(self, system: &S, scene: &Scene) -> Result<Exit> {
            B::run(self.0, system, scene)
        }
    }
    let scene = ctx.scenario.scene.clone();
    scene.visit(Visit::<B>(ctx, std::marker::PhantomData))
}

/// Runs a module's `main`: tracing, arguments, then `body`; the process exit code.
pub fn main_of(module: Module, body: impl FnOnce(Ctx) -> Result<Exit>) -> std::process::ExitCode {
    crate::signals::install();
    crate::telemetry::init();
    // A supervisor that dies without stopping us (SIGKILL) must not leave us running: the
    // kernel sends SIGTERM, which ends the loop cleanly. If it died before this line, our
    // parent is already someone else: stop at once.
    if let Err(e) = nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGTERM) {
        tracing::warn!("cannot ask for the parent-death signal: {e}");
    }
    let supervisor = std::env::var(SUPERVISOR_PID_ENV).ok().and_then(|p| p.parse::<i32>().ok());
    if supervisor.is_some_and(|p| p != nix::unistd::getppid().as_raw()) {
        crate::telemetry::say(format_args!("aura-{}: no supervisor (parent exited)", module.name()));
        return std::process::ExitCode::FAILURE;
    }
    if matches!(module, Module::Replanner | Module::Optimiser) {
        // The anytime workers use every cycle's budget; the latency path (bridge, executor,
        // synchroniser) must be able to preempt them at once. Before any thread exists, so
        // rayon's workers inherit it.
        if let Err(e) = rustix::process::nice(WORKER_NICE) {
            tracing::warn!("cannot lower the priority: {e}");
        }
    }
    let run = || -> Result<Exit> {
        let args = ServiceArgs::parse(std::env::args_os().skip(1))?;
        let ctx = Ctx::open(module, args)?;
        body(ctx)
    };
    let code = match run() {
        Ok(exit) => {
            tracing::info!(module = module.name(), ?exit, "exiting");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!(module = module.name(), "{e}");
            crate::telemetry::say(format_args!("aura-{}: error: {e}", module.name()));
            std::process::ExitCode::FAILURE
        }
    };
    if let Some(line) = crate::telemetry::log_losses() {
        tracing::warn!(module = module.name(), "{line}");
    }
    code
}
