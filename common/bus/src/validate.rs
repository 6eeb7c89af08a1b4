//! Checks of every message that comes from another process, before any of it is used:
//! dimensions, finite numbers, counts against the scenario's limits, and the times a
//! receiver acts on (a command's deadline and interval end, an actuation's end, a target's
//! deadline: each 0 for none or within a window of the message's own stamp, see each impl).
//! A receiver refuses a message that fails (counting and logging it with its sender)
//! instead of misreading it. The other `*_ns` fields (hop and work stamps, durations) are
//! telemetry: recorded as sent, never acted on, not checked.
//!
//! Order at the receiver: [`Header::check`] (layout version and run id) first, then the
//! checks here. [`Validate::validate`] / [`ValidateSlice::validate_slice`] check the body
//! and the header's cycle; [`Validate::validate_from`] / [`ValidateSlice::validate_slice_from`]
//! also check that the header's sender is the module the receiver expects (see
//! [`expected_senders`] for each service):
//!
//! ```
//! # use aura_bus::*;
//! # let limits = Limits { nx: 3, nu: 2, max_children: 64, max_path: 512, plans: 8, samples: 32,
//! #     max_tree_edges: 40_000, max_cycles: 150, max_iterations: 20_000, max_steps: 25 };
//! # let run_id = 7;
//! # let c = Command { header: Header::now(Module::Synchroniser, run_id, 1), mode: MODE_APPLY, _pad: 0,
//! #     control: Vector::from_slice(&[0.5, 0.0]), expected: Vector::from_slice(&[1.0, 0.0, 0.0]),
//! #     duration_s: 1.0, next_deadline_ns: 0, end_ns: 0 };
//! let ok = c.header.check(run_id)
//!     .and_then(|()| c.validate_from(expected_senders(&names::COMMAND), &limits));
//! if let Err(why) = &ok {
//!     // count it, log it, never panic:
//!     eprintln!("{}", refusal(&names::COMMAND, &c.header, why));
//! }
//! # assert!(ok.is_ok());
//! ```
use crate::clock::MAX_SPAN_NS;
use crate::header::{Header, Module};
use crate::messages::*;
use crate::names::{self, ServiceSpec};
use crate::vector::Vector;

/// What a receiver knows about sizes: the scene's dimensions and the scenario's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// State dimension of the scene's system.
    pub nx: usize,
    /// Control dimension of the scene's system.
    pub nu: usize,
    /// Most children of a root in a target.
    pub max_children: usize,
    /// Most states of one plan in a plan set.
    pub max_path: usize,
    /// Most plans in a plan set.
    pub plans: usize,
    /// Most samples in a candidate batch.
    pub samples: usize,
    /// Most edges in a tree snapshot.
    pub max_tree_edges: usize,
    /// The scenario's `max_cycles`: no message belongs to a cycle beyond `max_cycles + 1`
    /// (the executor's deadline hold is stamped one cycle after the last command).
    pub max_cycles: u64,
    /// Most planner iterations a target may ask for: the largest of the scenario's
    /// `offline.iterations`, `replan.iterations` and `replan.restart_iterations`.
    pub max_iterations: u64,
    /// Most optimiser steps a target may ask for, and a candidate batch may report: the
    /// scenario's `optimise.steps`.
    pub max_steps: u64,
}

/// A fixed-size message that can be checked on its own.
pub trait Validate {
    /// Why this message cannot be used, if it cannot.
    fn validate(&self, limits: &Limits) -> Result<(), String>;

    /// [`Validate::validate`], after checking that the sender is one of `expected`
    /// (usually [`expected_senders`] of the service it came on).
    fn validate_from(&self, expected: &[Module], limits: &Limits) -> Result<(), String>
    where
        Self: HasHeader,
    {
        check_sender(self.header(), expected)?;
        self.validate(limits)
    }
}

/// The user header of a slice message, checked together with its records.
pub trait ValidateSlice<E> {
    /// Why this header and these records cannot be used, if they cannot.
    fn validate_slice(&self, records: &[E], limits: &Limits) -> Result<(), String>;

    /// [`ValidateSlice::validate_slice`], after checking that the sender is one of
    /// `expected` (usually [`expected_senders`] of the service it came on).
    fn validate_slice_from(&self, expected: &[Module], records: &[E], limits: &Limits) -> Result<(), String>
    where
        Self: HasHeader,
    {
        check_sender(self.header(), expected)?;
        self.validate_slice(records, limits)
    }
}

/// A message (or a slice message's user header) that starts with a [`Header`].
pub trait HasHeader {
    fn header(&self) -> &Header;
}

macro_rules! has_header {
    ($($t:ty),*) => {$(
        impl HasHeader for $t {
            fn header(&self) -> &Header {
                &self.header
            }
        }
    )*};
}
has_header!(
    Command,
    Actuation,
    PlantState,
    Observation,
    TargetHeader,
    PlanSetHeader,
    CandidateHeader,
    TreeHeader,
    Report,
    CycleRecord,
    RecordAck,
    RunSummary,
    Heartbeat,
    Health,
    RunControl
);

/// Every module but the supervisor: who sends reports and heartbeats.
pub const MEMBERS: [Module; 5] =
    [Module::Bridge, Module::Executor, Module::Replanner, Module::Optimiser, Module::Synchroniser];

/// The modules whose messages a receiver of `spec` accepts (empty for a service this crate
/// does not know).
pub fn expected_senders(spec: &ServiceSpec) -> &'static [Module] {
    const SYNC: &[Module] = &[Module::Synchroniser];
    const EXEC: &[Module] = &[Module::Executor];
    const BRIDGE: &[Module] = &[Module::Bridge];
    const REPLANNER: &[Module] = &[Module::Replanner];
    const OPTIMISER: &[Module] = &[Module::Optimiser];
    const SUPERVISOR: &[Module] = &[Module::Supervisor];
    match spec.name {
        n if n == names::COMMAND.name => SYNC,
        n if n == names::ACTUATION.name => EXEC,
        n if n == names::PLANT_STATE.name => BRIDGE,
        n if n == names::OBSERVATION.name => EXEC,
        n if n == names::TARGET.name => SYNC,
        n if n == names::PLAN_SET.name => REPLANNER,
        n if n == names::CANDIDATES.name => OPTIMISER,
        n if n == names::TREE.name => REPLANNER,
        n if n == names::REPORT.name => &MEMBERS,
        n if n == names::CYCLE_RECORD.name => SYNC,
        n if n == names::RECORD_ACK.name => SUPERVISOR,
        n if n == names::SUMMARY.name => SYNC,
        n if n == names::HEARTBEAT.name => &MEMBERS,
        n if n == names::HEALTH.name => SUPERVISOR,
        n if n == names::RUN_CONTROL.name => SUPERVISOR,
        _ => &[],
    }
}

/// Whether `header.sender` is a module and one of `expected`; the reason if not.
pub fn check_sender(header: &Header, expected: &[Module]) -> Result<(), String> {
    let Some(m) = Module::from_u32(header.sender) else {
        return Err(format!("header.sender = {}: not a module number (0..=5)", header.sender));
    };
    if expected.contains(&m) {
        return Ok(());
    }
    let names: Vec<&str> = expected.iter().map(|m| m.name()).collect();
    Err(format!("header.sender = {} ({m}): this message comes only from {}", header.sender, names.join(" or ")))
}

/// The sender of a message as a log field: its module's name, or the number it claims.
pub fn sender_name(header: &Header) -> String {
    match Module::from_u32(header.sender) {
        Some(m) => m.name().to_string(),
        None => format!("sender {}", header.sender),
    }
}

/// The line a receiver logs for a refused message: service, sender, cycle, reason.
pub fn refusal(spec: &ServiceSpec, header: &Header, why: &str) -> String {
    format!("refused a message on {} from {} (cycle {}): {why}", spec.name, sender_name(header), header.cycle)
}

/// The largest process id Linux hands out (PID_MAX_LIMIT).
pub const PID_MAX: u32 = 4_194_304;

/// The longest a control may be held, seconds (scene durations are refused beyond it).
pub const MAX_DURATION_S: f64 = 1e6;

/// How far a time may precede the stamp of a message whose sender computed it just before
/// stamping (a command's deadline and interval end: the synchroniser and MPPI take the
/// clock, build the command, then stamp it). A sender descheduled in between on a loaded
/// machine stays far inside it; a sender stopped for longer has missed its slot anyway.
pub const MAX_LAG_NS: u64 = 10_000_000_000;

// ---- the rules, one helper each --------------------------------------------------------

fn cycle(header: &Header, limits: &Limits) -> Result<(), String> {
    if header.cycle > limits.max_cycles.saturating_add(1) {
        return Err(format!("header.cycle = {}: beyond the cycle limit {} + 1", header.cycle, limits.max_cycles));
    }
    Ok(())
}

fn vector(field: &str, v: &Vector, dim: usize) -> Result<(), String> {
    v.check(dim).map_err(|why| format!("{field}: {why}"))
}

fn finite(field: &str, x: f64) -> Result<(), String> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(format!("{field} = {x}: not a finite number"))
    }
}

fn non_negative(field: &str, x: f64) -> Result<(), String> {
    finite(field, x)?;
    if x < 0.0 {
        return Err(format!("{field} = {x}: negative"));
    }
    Ok(())
}

/// A distance: zero or more, +∞ allowed (unreachable), never NaN.
fn distance(field: &str, x: f64) -> Result<(), String> {
    if x.is_nan() || x < 0.0 {
        return Err(format!("{field} = {x}: not a distance (>= 0 or +inf)"));
    }
    Ok(())
}

/// A plant duration: `zero_ok` for a hold, positive otherwise, at most [`MAX_DURATION_S`].
fn duration(field: &str, x: f64, zero_ok: bool) -> Result<(), String> {
    finite(field, x)?;
    if x < 0.0 || (x == 0.0 && !zero_ok) || x > MAX_DURATION_S {
        let want = if zero_ok { "0 or more" } else { "positive" };
        return Err(format!("{field} = {x}: a duration must be {want} and at most {MAX_DURATION_S} s"));
    }
    Ok(())
}

fn one_of(field: &str, value: u32, known: &[(u32, &str)]) -> Result<(), String> {
    if known.iter().any(|(v, _)| *v == value) {
        return Ok(());
    }
    let list: Vec<String> = known.iter().map(|(v, n)| format!("{n} ({v})")).collect();
    Err(format!("{field} = {value}: not one of {}", list.join(", ")))
}

fn flag(field: &str, value: u32) -> Result<(), String> {
    one_of(field, value, &[(0, "0"), (1, "1")])
}

fn bits(field: &str, value: u32, known: u32) -> Result<(), String> {
    if value & !known != 0 {
        return Err(format!("{field} = {value:#x}: unknown bits {:#x}", value & !known));
    }
    Ok(())
}

fn at_most(field: &str, value: u64, max: u64, what: &str) -> Result<(), String> {
    if value > max {
        return Err(format!("{field} = {value}: more than {what} ({max})"));
    }
    Ok(())
}

/// An absolute CLOCK_MONOTONIC time of a message stamped `stamp`: 0 (none), or at most
/// [`MAX_SPAN_NS`] after the stamp (every deadline the runtime makes is `now + span` with a
/// span clamped to it) and, with `lag`, at most that long before the stamp.
fn time(field: &str, t: u64, stamp: u64, lag: Option<u64>) -> Result<(), String> {
    if t == 0 {
        return Ok(());
    }
    if t > stamp.saturating_add(MAX_SPAN_NS) {
        return Err(format!(
            "{field} = {t}: {} ns after header.stamp_ns = {stamp}, more than MAX_SPAN_NS ({MAX_SPAN_NS})",
            t - stamp
        ));
    }
    match lag {
        Some(lag) if t < stamp.saturating_sub(lag) => Err(format!(
            "{field} = {t}: {} ns before header.stamp_ns = {stamp}, more than MAX_LAG_NS ({lag})",
            stamp - t
        )),
        _ => Ok(()),
    }
}

const MODES: [(u32, &str); 2] = [(MODE_APPLY, "MODE_APPLY"), (MODE_HOLD, "MODE_HOLD")];

// ---- fixed messages ----------------------------------------------------------------------

impl Validate for Command {
    /// mode apply or hold; control of nu and expected of nx finite numbers; the duration
    /// positive (zero allowed on a hold). Times, each 0 (none: lockstep) or within
    /// [stamp − [`MAX_LAG_NS`], stamp + [`MAX_SPAN_NS`]] (the synchroniser and MPPI compute
    /// them from the clock just before stamping): `next_deadline_ns`, and `end_ns`, which
    /// only an applied control carries (a hold is answered at once), and only with a
    /// deadline not before it (the next command is due after this interval ends; realtime
    /// sets both, lockstep neither).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of("mode", self.mode, &MODES)?;
        vector("control", &self.control, limits.nu)?;
        vector("expected", &self.expected, limits.nx)?;
        duration("duration_s", self.duration_s, self.mode == MODE_HOLD)?;
        self.check_times()
    }
}

impl Command {
    fn check_times(&self) -> Result<(), String> {
        let stamp = self.header.stamp_ns;
        time("next_deadline_ns", self.next_deadline_ns, stamp, Some(MAX_LAG_NS))?;
        time("end_ns", self.end_ns, stamp, Some(MAX_LAG_NS))?;
        let (end, deadline) = (self.end_ns, self.next_deadline_ns);
        if end == 0 {
            return Ok(());
        }
        if self.mode != MODE_APPLY {
            return Err(format!("end_ns = {end} on a hold (mode = {}): a hold is answered at once", self.mode));
        }
        if deadline == 0 {
            return Err(format!("end_ns = {end} without next_deadline_ns: realtime sets both, lockstep neither"));
        }
        if end > deadline {
            return Err(format!(
                "end_ns = {end}: after next_deadline_ns = {deadline} (the next command is due after this interval ends)"
            ));
        }
        Ok(())
    }
}

impl Validate for Actuation {
    /// mode apply, hold or safe hold; an applied control has nu finite numbers (a hold's
    /// control is not used: none, or nu finite numbers); the duration as for a command
    /// (zero allowed on either hold). `end_ns` 0 (answer at once) or at most
    /// [`MAX_SPAN_NS`] after the stamp, and 0 on a safe hold (never answered); it may lie
    /// before the stamp (the executor keeps a late command's schedule: answered at once).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of(
            "mode",
            self.mode,
            &[(MODE_APPLY, "MODE_APPLY"), (MODE_HOLD, "MODE_HOLD"), (MODE_SAFE_HOLD, "MODE_SAFE_HOLD")],
        )?;
        let hold = self.mode != MODE_APPLY;
        if hold && self.control.dim == 0 {
            // The executor's own hold carries no control.
        } else {
            vector("control", &self.control, limits.nu)?;
        }
        duration("duration_s", self.duration_s, hold)?;
        time("end_ns", self.end_ns, self.header.stamp_ns, None)?;
        if self.mode == MODE_SAFE_HOLD && self.end_ns != 0 {
            return Err(format!("end_ns = {} on a safe hold: it is never answered", self.end_ns));
        }
        Ok(())
    }
}

impl Validate for PlantState {
    /// The state has nx finite numbers.
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        vector("state", &self.state, limits.nx)
    }
}

impl Validate for Observation {
    /// status ok or rejected; an ok state has nx finite numbers (a rejected one holds what
    /// the bridge sent, whatever it is: it is only reported).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of("status", self.status, &[(OBS_OK, "OBS_OK"), (OBS_REJECTED, "OBS_REJECTED")])?;
        if self.status == OBS_OK {
            vector("state", &self.state, limits.nx)?;
        }
        Ok(())
    }
}

/// Which module receives the message a hop report names (`None`: not a hop).
fn hop_receivers(what: u32) -> Option<&'static [Module]> {
    Some(match what {
        HOP_COMMAND | HOP_PLANT_STATE => &[Module::Executor],
        HOP_ACTUATION => &[Module::Bridge],
        HOP_OBSERVATION | HOP_PLAN_SET | HOP_CANDIDATES => &[Module::Synchroniser],
        HOP_TARGET => &[Module::Replanner, Module::Optimiser],
        _ => return None,
    })
}

impl Validate for Report {
    /// unit, what, replan and flags known; a hop reported by the module that receives
    /// that message, a decision by the synchroniser, a replan kind only on a replanner's
    /// work, the safe-hold flag only from the executor; a refusal count (`WHAT_REFUSED`,
    /// whose `flags` is the refused message's claimed sender) from any module.
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of("unit", self.unit, &[(UNIT_ITERATIONS, "UNIT_ITERATIONS"), (UNIT_NANOSECONDS, "UNIT_NANOSECONDS")])?;
        let sender = Module::from_u32(self.header.sender);
        let by = |who: &[Module], what: &str| -> Result<(), String> {
            match sender {
                Some(m) if who.contains(&m) => Ok(()),
                _ => Err(format!(
                    "{what} reported by header.sender = {} ({}), not by {}",
                    self.header.sender,
                    sender_name(&self.header),
                    who.iter().map(|m| m.name()).collect::<Vec<_>>().join(" or ")
                )),
            }
        };
        match self.what {
            WHAT_WORK => {}
            WHAT_DECISION => by(&[Module::Synchroniser], "what = 1 (decision)")?,
            // `flags` is the refused message's claimed sender: any number.
            WHAT_REFUSED => return one_of("replan", self.replan, &[(REPLAN_NONE, "REPLAN_NONE")]),
            WHAT_ANSWER => by(&[Module::Executor], "what = 21 (answer)")?,
            w => match hop_receivers(w) {
                Some(receivers) => by(receivers, &format!("what = {w} ({})", what_name(w)))?,
                None => return Err(format!("what = {w}: not a known report kind (0, 1, 10..=16, 20, 21)")),
            },
        }
        one_of(
            "replan",
            self.replan,
            &[
                (REPLAN_NONE, "REPLAN_NONE"),
                (REPLAN_REROOT, "REPLAN_REROOT"),
                (REPLAN_CONTINUE, "REPLAN_CONTINUE"),
                (REPLAN_RESTART, "REPLAN_RESTART"),
                (REPLAN_FRESH, "REPLAN_FRESH"),
            ],
        )?;
        if self.replan != REPLAN_NONE {
            if self.what != WHAT_WORK {
                return Err(format!("replan = {} on a report of what = {} (only on work)", self.replan, self.what));
            }
            by(&[Module::Replanner], &format!("replan = {}", self.replan))?;
        }
        bits("flags", self.flags, FLAG_SAFE_HOLD | FLAG_LATE)?;
        if self.flags & FLAG_SAFE_HOLD != 0 {
            by(&[Module::Executor], "flags = 1 (safe hold)")?;
        }
        if self.flags & FLAG_LATE != 0 && self.what != WHAT_ANSWER {
            return Err(format!(
                "flags = {:#x}: the late bit (2) on a report of what = {}, only on an answer (21)",
                self.flags, self.what
            ));
        }
        Ok(())
    }
}

impl Validate for CycleRecord {
    /// A control cycle (1 or more); observed and nominal of nx, control of nu finite
    /// numbers; plan an index into a plan set; source and fallbacks known.
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        if self.header.cycle == 0 {
            return Err("header.cycle = 0: the offline phase has no cycle record".into());
        }
        vector("observed", &self.observed, limits.nx)?;
        vector("nominal", &self.nominal, limits.nx)?;
        vector("control", &self.control, limits.nu)?;
        if self.plan as usize >= limits.plans.max(1) {
            return Err(format!("plan = {}: not an index into a plan set of at most {}", self.plan, limits.plans));
        }
        one_of("source", self.source, &SOURCES)?;
        if self.seq == 0 || u64::from(self.seq) > self.header.cycle {
            return Err(format!(
                "seq = {}: records are numbered from 1, at most one a cycle (header.cycle = {})",
                self.seq, self.header.cycle
            ));
        }
        bits(
            "fallbacks",
            self.fallbacks,
            FALLBACK_LATE_OPTIMISER | FALLBACK_LATE_REPLANNER | FALLBACK_RESTART_PLAN | FALLBACK_SAFE_HOLD,
        )
    }
}

impl Validate for RunSummary {
    /// outcome known; cycles and every count within the cycle limit; times, cost and
    /// tracking error finite and not negative; the detail NUL-terminated.
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of(
            "outcome",
            self.outcome,
            &[
                (OUTCOME_GOAL, "OUTCOME_GOAL"),
                (OUTCOME_CYCLE_LIMIT, "OUTCOME_CYCLE_LIMIT"),
                (OUTCOME_TIME_LIMIT, "OUTCOME_TIME_LIMIT"),
                (OUTCOME_BRIDGE_FAULT, "OUTCOME_BRIDGE_FAULT"),
                (OUTCOME_NO_PLAN, "OUTCOME_NO_PLAN"),
            ],
        )?;
        let max = limits.max_cycles.saturating_add(1);
        for (field, n) in [
            ("cycles", self.cycles),
            ("records", u64::from(self.records)),
            ("late_optimiser", self.late_optimiser),
            ("late_replanner", self.late_replanner),
            ("restart_plans", self.restart_plans),
            ("safe_holds", self.safe_holds),
        ] {
            at_most(field, n, max, "the cycle limit + 1")?;
        }
        for (field, x) in [
            ("offline_s", self.offline_s),
            ("execution_s", self.execution_s),
            ("blocking_replan_s", self.blocking_replan_s),
            ("cost", self.cost),
            ("mean_tracking_error", self.mean_tracking_error),
        ] {
            non_negative(field, x)?;
        }
        if !self.detail.contains(&0) {
            return Err("detail: 96 bytes without a terminating NUL".into());
        }
        Ok(())
    }
}

impl Validate for RecordAck {
    /// through at most highest, both within the cycle limit (one record a cycle at most).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        at_most("highest", self.highest, limits.max_cycles.saturating_add(1), "the cycle limit + 1")?;
        at_most("through", self.through, self.highest, "highest")
    }
}

impl Validate for Heartbeat {
    /// pid a process id (1..=PID_MAX).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        if self.pid == 0 || self.pid > PID_MAX {
            return Err(format!("pid = {}: not a process id (1..={PID_MAX})", self.pid));
        }
        Ok(())
    }
}

impl Validate for Health {
    /// module a module other than the supervisor; state up or down.
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        match Module::from_u32(self.module) {
            Some(Module::Supervisor) | None => {
                return Err(format!("module = {}: not a supervised module (1..=5)", self.module));
            }
            Some(_) => {}
        }
        one_of("state", self.state, &[(HEALTH_UP, "HEALTH_UP"), (HEALTH_DOWN, "HEALTH_DOWN")])
    }
}

impl Validate for RunControl {
    /// kind a known order (stop).
    fn validate(&self, limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of("kind", self.kind, &[(CONTROL_STOP, "CONTROL_STOP")])
    }
}

// ---- slice messages ----------------------------------------------------------------------

impl ValidateSlice<Edge> for TargetHeader {
    /// kind known; `only` every module, the replanner or the optimiser; children within the
    /// records and `max_children`; budgets within the scenario's; root and predicted of nx
    /// finite numbers, the goal none (the scene's) or nx (a finish target carries none);
    /// each child edge a state of nx and a control of nu finite numbers. `deadline_ns` 0
    /// (none: lockstep, or a finish) or at most [`MAX_SPAN_NS`] after the stamp (it may lie
    /// before it: a target sent again to a restarted module keeps its cycle's deadline);
    /// a target with a deadline carries no iteration or step budget (realtime budgets are
    /// deadlines, lockstep ones counts), and a finish target no deadline.
    fn validate_slice(&self, records: &[Edge], limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        one_of(
            "kind",
            self.kind,
            &[(TARGET_REROOT, "TARGET_REROOT"), (TARGET_RESTART, "TARGET_RESTART"), (TARGET_FINISH, "TARGET_FINISH")],
        )?;
        one_of(
            "only",
            self.only,
            &[(0, "every module"), (Module::Replanner as u32, "replanner"), (Module::Optimiser as u32, "optimiser")],
        )?;
        at_most("records", records.len() as u64, limits.max_children as u64, "max_children")?;
        at_most("children", self.children as u64, records.len() as u64, "the records received")?;
        at_most("planner_iterations", self.planner_iterations, limits.max_iterations, "the largest planner budget")?;
        at_most("optimiser_steps", self.optimiser_steps, limits.max_steps, "optimise.steps")?;
        self.check_deadline()?;
        if self.kind != TARGET_FINISH {
            vector("root", &self.root, limits.nx)?;
            vector("predicted", &self.predicted, limits.nx)?;
            if self.goal.dim != 0 {
                vector("goal", &self.goal, limits.nx)?;
            }
        }
        for (i, e) in records.iter().take(self.children as usize).enumerate() {
            vector(&format!("records[{i}].state"), &e.state, limits.nx)?;
            vector(&format!("records[{i}].control"), &e.control, limits.nu)?;
        }
        Ok(())
    }
}

impl TargetHeader {
    fn check_deadline(&self) -> Result<(), String> {
        let d = self.deadline_ns;
        time("deadline_ns", d, self.header.stamp_ns, None)?;
        if d == 0 {
            return Ok(());
        }
        if self.kind == TARGET_FINISH {
            return Err(format!("deadline_ns = {d} on a finish target: there is nothing to plan"));
        }
        if self.planner_iterations != 0 || self.optimiser_steps != 0 {
            return Err(format!(
                "deadline_ns = {d} with planner_iterations = {} and optimiser_steps = {}: a realtime budget is a \
                 deadline, a lockstep one counts (one or the other)",
                self.planner_iterations, self.optimiser_steps
            ));
        }
        Ok(())
    }
}

impl ValidateSlice<PlanEntry> for PlanSetHeader {
    /// plans within `limits.plans`, fresh 0 or 1, root of nx finite numbers; every record
    /// of a declared plan with a known role, a cost finite and not negative (the same on
    /// every record of a plan), a state of nx finite numbers and a control of nu (none on
    /// a plan's last path state); every declared plan with 1..=max_path path states and
    /// at most max_children next children.
    fn validate_slice(&self, records: &[PlanEntry], limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        at_most("plans", self.plans as u64, limits.plans as u64, "replan.plans")?;
        flag("fresh", self.fresh)?;
        vector("root", &self.root, limits.nx)?;
        let plans = self.plans as usize;
        let cap = plans * (limits.max_path + limits.max_children);
        at_most("records", records.len() as u64, cap as u64, "plans × (max_path + max_children)")?;
        // Per plan: path states, next children, the last path record, the cost.
        let mut path = vec![0usize; plans];
        let mut children = vec![0usize; plans];
        let mut last_path = vec![usize::MAX; plans];
        let mut cost: Vec<Option<f64>> = vec![None; plans];
        for (i, e) in records.iter().enumerate() {
            let p = e.plan as usize;
            if p >= plans {
                return Err(format!("records[{i}].plan = {}: not below plans = {}", e.plan, self.plans));
            }
            one_of(
                &format!("records[{i}].role"),
                e.role,
                &[(ROLE_PATH, "ROLE_PATH"), (ROLE_NEXT_CHILD, "ROLE_NEXT_CHILD")],
            )?;
            non_negative(&format!("records[{i}].cost"), e.cost)?;
            match cost[p] {
                Some(c) if c != e.cost => {
                    return Err(format!("records[{i}].cost = {}: plan {p} has cost {c} on an earlier record", e.cost));
                }
                _ => cost[p] = Some(e.cost),
            }
            vector(&format!("records[{i}].state"), &e.state, limits.nx)?;
            if e.role == ROLE_PATH {
                path[p] += 1;
                last_path[p] = i;
            } else {
                children[p] += 1;
                vector(&format!("records[{i}].control"), &e.control, limits.nu)?;
            }
        }
        for p in 0..plans {
            if path[p] == 0 {
                return Err(format!("plans = {}: plan {p} has no path state", self.plans));
            }
            at_most(&format!("plan {p}: path states"), path[p] as u64, limits.max_path as u64, "max_path")?;
            at_most(
                &format!("plan {p}: next children"),
                children[p] as u64,
                limits.max_children as u64,
                "max_children",
            )?;
        }
        // Path controls: nu numbers, or none on a plan's last path state.
        for (i, e) in records.iter().enumerate() {
            if e.role == ROLE_PATH && !(e.control.dim == 0 && last_path[e.plan as usize] == i) {
                vector(&format!("records[{i}].control"), &e.control, limits.nu)?;
            }
        }
        Ok(())
    }
}

impl ValidateSlice<Candidate> for CandidateHeader {
    /// samples within `limits.samples`, children within `max_children`, steps within
    /// `max_steps`; at most samples × children records, each with sample and child in
    /// range, a start of nx and a control of nu finite numbers, an end error that is a
    /// distance (0 or more, +inf allowed).
    fn validate_slice(&self, records: &[Candidate], limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        at_most("samples", self.samples as u64, limits.samples as u64, "optimise.samples")?;
        at_most("children", self.children as u64, limits.max_children as u64, "max_children")?;
        at_most("steps", self.steps, limits.max_steps, "optimise.steps")?;
        let cap = self.samples as u64 * self.children as u64;
        at_most("records", records.len() as u64, cap, "samples × children")?;
        for (i, r) in records.iter().enumerate() {
            if r.sample >= self.samples {
                return Err(format!("records[{i}].sample = {}: not below samples = {}", r.sample, self.samples));
            }
            if r.child >= self.children {
                return Err(format!("records[{i}].child = {}: not below children = {}", r.child, self.children));
            }
            vector(&format!("records[{i}].start"), &r.start, limits.nx)?;
            vector(&format!("records[{i}].control"), &r.control, limits.nu)?;
            distance(&format!("records[{i}].end_error"), r.end_error)?;
        }
        Ok(())
    }
}

impl ValidateSlice<TreeSegment> for TreeHeader {
    /// At most `max_tree_edges` records, and fewer than the tree's nodes (a tree of n nodes
    /// has n − 1 edges); truncated 0 or 1; every coordinate finite.
    fn validate_slice(&self, records: &[TreeSegment], limits: &Limits) -> Result<(), String> {
        cycle(&self.header, limits)?;
        flag("truncated", self.truncated)?;
        at_most("records", records.len() as u64, limits.max_tree_edges as u64, "max_tree_edges")?;
        if !records.is_empty() && records.len() as u64 >= self.nodes {
            return Err(format!("nodes = {}: fewer than the {} edges sent + 1", self.nodes, records.len()));
        }
        for (i, s) in records.iter().enumerate() {
            for (end, p) in [("from", &s.from), ("to", &s.to)] {
                if let Some(j) = p.iter().position(|x| !x.is_finite()) {
                    return Err(format!("records[{i}].{end}[{j}] = {}: not a finite number", p[j]));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUN: u64 = 42;

    fn limits() -> Limits {
        Limits {
            nx: 3,
            nu: 2,
            max_children: 4,
            max_path: 5,
            plans: 2,
            samples: 3,
            max_tree_edges: 10,
            max_cycles: 100,
            max_iterations: 20_000,
            max_steps: 25,
        }
    }

    fn h(m: Module, cycle: u64) -> Header {
        Header::now(m, RUN, cycle)
    }
    fn x() -> Vector {
        Vector::from_slice(&[1.0, 2.0, 0.5])
    }
    fn u() -> Vector {
        Vector::from_slice(&[0.5, -0.1])
    }
    fn nan_at(mut v: Vector, i: usize) -> Vector {
        v.v[i] = f64::NAN;
        v
    }

    /// `good` passes; each of `bad` is refused with a reason that contains its needle.
    /// (a needle the reason must contain, how to spoil the good message)
    type Spoil<'a, T> = (&'a str, fn(&mut T));
    type SpoilSlice<'a, H, E> = (&'a str, fn(&mut H, &mut Vec<E>));

    fn refuses<T: Validate + Copy>(good: T, bad: &[Spoil<T>]) {
        let l = limits();
        assert_eq!(good.validate(&l), Ok(()));
        for (needle, spoil) in bad {
            let mut m = good;
            spoil(&mut m);
            let why = m.validate(&l).expect_err(needle);
            assert!(why.contains(needle), "`{why}` does not name `{needle}`");
        }
    }

    fn refuses_slice<H: ValidateSlice<E> + Copy, E: Copy>(good: (H, Vec<E>), bad: &[SpoilSlice<H, E>]) {
        let l = limits();
        assert_eq!(good.0.validate_slice(&good.1, &l), Ok(()));
        for (needle, spoil) in bad {
            let (mut hd, mut rs) = (good.0, good.1.clone());
            spoil(&mut hd, &mut rs);
            let why = hd.validate_slice(&rs, &l).expect_err(needle);
            assert!(why.contains(needle), "`{why}` does not name `{needle}`");
        }
    }

    fn command() -> Command {
        Command {
            header: h(Module::Synchroniser, 3),
            mode: MODE_APPLY,
            _pad: 0,
            control: u(),
            expected: x(),
            duration_s: 1.0,
            next_deadline_ns: 0,
            end_ns: 0,
        }
    }

    #[test]
    fn command_rules() {
        refuses(
            command(),
            &[
                ("mode = 2", |c| c.mode = 2),
                ("control: expected 2 numbers, got dimension 3", |c| c.control = x()),
                ("control: component 1 is NaN", |c| c.control = nan_at(u(), 1)),
                ("expected: component 0 is inf", |c| c.expected.v[0] = f64::INFINITY),
                ("expected: expected 3 numbers, got dimension 9", |c| c.expected.dim = 9),
                ("duration_s = 0", |c| c.duration_s = 0.0),
                ("duration_s = -1", |c| c.duration_s = -1.0),
                ("duration_s = NaN", |c| c.duration_s = f64::NAN),
                ("duration_s = 10000000", |c| c.duration_s = 1e7),
                ("header.cycle = 102", |c| c.header.cycle = 102),
            ],
        );
        // A hold has no duration; the cycle after the last is still a cycle.
        let hold = Command { mode: MODE_HOLD, duration_s: 0.0, header: h(Module::Synchroniser, 101), ..command() };
        assert_eq!(hold.validate(&limits()), Ok(()));
    }

    /// A fixed stamp, far from the clock's start, so that "before the stamp" is representable.
    const STAMP: u64 = 1_000 * 1_000_000_000;

    /// A realtime command as the synchroniser sends it: the interval ends at the slot's end,
    /// the next command is due an interval after that.
    fn realtime_command() -> Command {
        let header = Header { stamp_ns: STAMP, ..h(Module::Synchroniser, 3) };
        Command { header, end_ns: STAMP + 100_000_000, next_deadline_ns: STAMP + 200_000_000, ..command() }
    }

    #[test]
    fn command_time_rules() {
        refuses(
            realtime_command(),
            &[
                ("next_deadline_ns = 18446744073709551615", |c| c.next_deadline_ns = u64::MAX),
                ("more than MAX_SPAN_NS", |c| c.next_deadline_ns = STAMP + MAX_SPAN_NS + 1),
                ("next_deadline_ns = 1: 999999999999 ns before header.stamp_ns", |c| c.next_deadline_ns = 1),
                ("more than MAX_LAG_NS", |c| c.next_deadline_ns = STAMP - MAX_LAG_NS - 1),
                ("end_ns = 1: 999999999999 ns before", |c| c.end_ns = 1),
                ("end_ns = 18446744073709551615", |c| c.end_ns = u64::MAX),
                ("end_ns = 1000300000000: after next_deadline_ns = 1000200000000", |c| c.end_ns += 200_000_000),
                ("end_ns = 1000100000000 without next_deadline_ns", |c| c.next_deadline_ns = 0),
                ("end_ns = 1000100000000 on a hold (mode = 1)", |c| {
                    c.mode = MODE_HOLD;
                    c.duration_s = 0.0
                }),
            ],
        );
        let c = realtime_command();
        // The edges of the window, a deadline alone (a realtime hold), an end at the deadline.
        let ok = [
            Command { next_deadline_ns: STAMP + MAX_SPAN_NS, ..c },
            Command { end_ns: STAMP - MAX_LAG_NS, next_deadline_ns: STAMP - MAX_LAG_NS, ..c },
            Command { mode: MODE_HOLD, duration_s: 0.0, end_ns: 0, ..c },
            Command { end_ns: c.next_deadline_ns, ..c },
        ];
        for c in ok {
            assert_eq!(c.validate(&limits()), Ok(()), "{c:?}");
        }
        // A stamp near the clock's ends saturates instead of wrapping.
        let early = Command { header: Header { stamp_ns: 5, ..c.header }, end_ns: 1, next_deadline_ns: 2, ..c };
        assert_eq!(early.validate(&limits()), Ok(()));
        let late = Command { header: Header { stamp_ns: u64::MAX, ..c.header }, end_ns: 0, ..c };
        assert!(late.validate(&limits()).unwrap_err().contains("next_deadline_ns = 1000200000000"));
    }

    #[test]
    fn actuation_rules() {
        let good = Actuation {
            header: h(Module::Executor, 3),
            mode: MODE_APPLY,
            _pad: 0,
            control: u(),
            duration_s: 1.0,
            end_ns: 0,
        };
        refuses(
            good,
            &[
                ("mode = 7", |a| a.mode = 7),
                ("control: expected 2 numbers, got dimension 0", |a| a.control = Vector::default()),
                ("control: component 0 is NaN", |a| a.control = nan_at(u(), 0)),
                ("duration_s = inf", |a| a.duration_s = f64::INFINITY),
                ("duration_s = 0", |a| a.duration_s = 0.0),
            ],
        );
        // The executor's own hold: no control, no duration.
        let hold = Actuation { mode: MODE_HOLD, control: Vector::default(), duration_s: 0.0, ..good };
        assert_eq!(hold.validate(&limits()), Ok(()));
        let safe = Actuation { mode: MODE_SAFE_HOLD, ..hold };
        assert_eq!(safe.validate(&limits()), Ok(()));
        assert!(Actuation { mode: 3, ..hold }.validate(&limits()).unwrap_err().contains("mode = 3"));
        let bad_hold = Actuation { control: nan_at(u(), 1), ..hold };
        assert!(bad_hold.validate(&limits()).unwrap_err().contains("control: component 1 is NaN"));
    }

    #[test]
    fn actuation_time_rules() {
        let header = Header { stamp_ns: STAMP, ..h(Module::Executor, 3) };
        let good =
            Actuation { header, mode: MODE_APPLY, _pad: 0, control: u(), duration_s: 1.0, end_ns: STAMP + 100_000_000 };
        refuses(
            good,
            &[
                ("end_ns = 18446744073709551615", |a| a.end_ns = u64::MAX),
                ("more than MAX_SPAN_NS", |a| a.end_ns = STAMP + MAX_SPAN_NS + 1),
                ("end_ns = 7 on a safe hold", |a| {
                    a.mode = MODE_SAFE_HOLD;
                    a.end_ns = 7
                }),
            ],
        );
        // A late command's slot ended before the executor stamped the actuation: answered
        // at once. A hold from a realtime command ends when it was received.
        for ok in [Actuation { end_ns: 1, ..good }, Actuation { mode: MODE_HOLD, duration_s: 0.0, ..good }] {
            assert_eq!(ok.validate(&limits()), Ok(()), "{ok:?}");
        }
    }

    #[test]
    fn plant_state_rules() {
        refuses(
            PlantState { header: h(Module::Bridge, 3), state: x() },
            &[
                ("state: expected 3 numbers, got dimension 2", |p| p.state.dim = 2),
                ("state: expected 3 numbers, got dimension 4000000000", |p| p.state.dim = 4_000_000_000),
                ("state: component 2 is NaN", |p| p.state = nan_at(x(), 2)),
                ("header.cycle = 18446744073709551615", |p| p.header.cycle = u64::MAX),
            ],
        );
    }

    #[test]
    fn observation_rules() {
        let good = Observation {
            header: h(Module::Executor, 3),
            status: OBS_OK,
            _pad: 0,
            state: x(),
            bridge_stamp_ns: 1,
            received_ns: 2,
        };
        refuses(
            good,
            &[
                ("status = 2", |o| o.status = 2),
                ("state: component 1 is NaN", |o| o.state = nan_at(x(), 1)),
                ("state: expected 3 numbers, got dimension 1", |o| o.state.dim = 1),
            ],
        );
        // A rejected observation carries whatever the bridge sent.
        let rejected = Observation { status: OBS_REJECTED, state: nan_at(x(), 1), ..good };
        assert_eq!(rejected.validate(&limits()), Ok(()));
    }

    #[test]
    fn report_rules() {
        let good = Report {
            header: h(Module::Replanner, 3),
            unit: UNIT_ITERATIONS,
            what: WHAT_WORK,
            replan: REPLAN_REROOT,
            ..Report::default()
        };
        refuses(
            good,
            &[
                ("unit = 2", |r| r.unit = 2),
                ("what = 5", |r| r.what = 5),
                ("what = 17", |r| r.what = 17),
                ("what = 22", |r| r.what = 22),
                ("what = 21 (answer) reported by header.sender = 3", |r| {
                    r.what = WHAT_ANSWER;
                    r.replan = 0
                }),
                ("flags = 0x2: the late bit (2) on a report of what = 0", |r| {
                    r.replan = 0;
                    r.flags = FLAG_LATE
                }),
                ("replan = 5", |r| r.replan = 5),
                ("replan = 1 on a report of what = 14", |r| r.what = HOP_TARGET),
                ("flags = 0x4", |r| r.flags = 4),
                ("flags = 1 (safe hold) reported by header.sender = 3 (replanner)", |r| r.flags = FLAG_SAFE_HOLD),
                ("replan = 1 reported by header.sender = 4 (optimiser)", |r| {
                    r.header.sender = Module::Optimiser as u32
                }),
                ("what = 1 (decision) reported by header.sender = 3", |r| {
                    r.what = WHAT_DECISION;
                    r.replan = 0
                }),
                ("what = 10 (hop:command) reported by header.sender = 3", |r| {
                    r.what = HOP_COMMAND;
                    r.replan = 0
                }),
            ],
        );
        let hop = |m: Module, what| Report { header: h(m, 1), unit: UNIT_NANOSECONDS, what, ..Report::default() };
        for (m, what) in [
            (Module::Executor, HOP_COMMAND),
            (Module::Bridge, HOP_ACTUATION),
            (Module::Executor, HOP_PLANT_STATE),
            (Module::Synchroniser, HOP_OBSERVATION),
            (Module::Replanner, HOP_TARGET),
            (Module::Optimiser, HOP_TARGET),
            (Module::Synchroniser, HOP_PLAN_SET),
            (Module::Synchroniser, HOP_CANDIDATES),
            (Module::Synchroniser, WHAT_DECISION),
        ] {
            assert_eq!(hop(m, what).validate(&limits()), Ok(()), "{m} {what}");
        }
        let hold = Report { flags: FLAG_SAFE_HOLD, ..hop(Module::Executor, WHAT_WORK) };
        assert_eq!(hold.validate(&limits()), Ok(()));
        let late = Report { flags: FLAG_LATE, budget: 10_000_000, ..hop(Module::Executor, WHAT_ANSWER) };
        assert_eq!(late.validate(&limits()), Ok(()));
        // A refusal count names the refused message's claimed sender in `flags`.
        let refused = Report { header: h(Module::Optimiser, 0), what: WHAT_REFUSED, done: 7, flags: 99, ..hold };
        assert_eq!(refused.validate(&limits()), Ok(()));
        let odd = Report { replan: REPLAN_REROOT, ..refused };
        assert!(odd.validate(&limits()).unwrap_err().contains("replan = 1"));
    }

    #[test]
    fn cycle_record_rules() {
        let good = CycleRecord {
            header: h(Module::Synchroniser, 4),
            observed: x(),
            nominal: x(),
            control: u(),
            plan: 1,
            source: SOURCE_OPTIMISED,
            fallbacks: FALLBACK_LATE_OPTIMISER | FALLBACK_SAFE_HOLD,
            seq: 3,
            last_input_ns: 0,
            decided_ns: 0,
        };
        refuses(
            good,
            &[
                ("header.cycle = 0", |r| r.header.cycle = 0),
                ("header.cycle = 500", |r| r.header.cycle = 500),
                ("observed: component 0 is NaN", |r| r.observed = nan_at(x(), 0)),
                ("nominal: expected 3 numbers, got dimension 2", |r| r.nominal.dim = 2),
                ("control: component 1 is NaN", |r| r.control = nan_at(u(), 1)),
                ("plan = 2", |r| r.plan = 2),
                ("source = 6", |r| r.source = 6),
                ("fallbacks = 0x10", |r| r.fallbacks = 16),
                ("seq = 0", |r| r.seq = 0),
                ("seq = 5: records are numbered from 1, at most one a cycle", |r| r.seq = 5),
            ],
        );
    }

    #[test]
    fn run_summary_rules() {
        let mut good = RunSummary {
            header: h(Module::Synchroniser, 20),
            outcome: OUTCOME_GOAL,
            records: 19,
            cycles: 20,
            offline_s: 1.0,
            execution_s: 2.0,
            blocking_replan_s: 0.0,
            cost: 12.5,
            mean_tracking_error: 0.01,
            late_optimiser: 0,
            late_replanner: 1,
            restart_plans: 2,
            safe_holds: 0,
            detail: [0; 96],
        };
        good.set_detail("the bridge sent an unusable state: component 1 is NaN");
        refuses(
            good,
            &[
                ("outcome = 5", |s| s.outcome = 5),
                ("cycles = 1000", |s| s.cycles = 1000),
                ("records = 1000", |s| s.records = 1000),
                ("late_optimiser = 102", |s| s.late_optimiser = 102),
                ("restart_plans = 18446744073709551615", |s| s.restart_plans = u64::MAX),
                ("offline_s = NaN", |s| s.offline_s = f64::NAN),
                ("execution_s = -1", |s| s.execution_s = -1.0),
                ("cost = inf", |s| s.cost = f64::INFINITY),
                ("mean_tracking_error = NaN", |s| s.mean_tracking_error = f64::NAN),
                ("detail: 96 bytes without a terminating NUL", |s| s.detail = [b'x'; 96]),
            ],
        );
    }

    #[test]
    fn heartbeat_health_run_control() {
        refuses(
            Heartbeat { header: h(Module::Bridge, 0), pid: 1234, _pad: 0 },
            &[("pid = 0", |b| b.pid = 0), ("pid = 4294967295", |b| b.pid = u32::MAX)],
        );
        refuses(
            Health {
                header: h(Module::Supervisor, 0),
                module: Module::Replanner as u32,
                state: HEALTH_DOWN,
                pid: 9,
                _pad: 0,
            },
            &[("module = 0", |x| x.module = 0), ("module = 6", |x| x.module = 6), ("state = 2", |x| x.state = 2)],
        );
        refuses(
            RunControl { header: h(Module::Supervisor, 0), kind: CONTROL_STOP, _pad: 0 },
            &[("kind = 1", |c| c.kind = 1), ("header.cycle = 4096", |c| c.header.cycle = 4096)],
        );
        refuses(
            RecordAck { header: h(Module::Supervisor, 0), through: 3, highest: 7 },
            &[("through = 8: more than highest", |a| a.through = 8), ("highest = 5000", |a| a.highest = 5000)],
        );
    }

    #[test]
    fn senders_are_checked_against_what_the_receiver_expects() {
        let l = limits();
        let c = command();
        assert_eq!(c.validate_from(expected_senders(&names::COMMAND), &l), Ok(()));
        let forged = Command { header: h(Module::Bridge, 3), ..c };
        let why = forged.validate_from(expected_senders(&names::COMMAND), &l).unwrap_err();
        assert!(why.contains("header.sender = 1 (bridge): this message comes only from synchroniser"), "{why}");
        let unknown = Command { header: Header { sender: 77, ..c.header }, ..c };
        assert!(unknown.validate_from(&[Module::Synchroniser], &l).unwrap_err().contains("header.sender = 77"));
        // A good sender with a bad body is still refused.
        let bad = Command { mode: 9, ..c };
        assert!(bad.validate_from(&[Module::Synchroniser], &l).unwrap_err().contains("mode = 9"));
        // Reports and heartbeats: any member, never the supervisor.
        let beat = Heartbeat { header: h(Module::Supervisor, 0), pid: 5, _pad: 0 };
        assert!(beat.validate_from(expected_senders(&names::HEARTBEAT), &l).is_err());
        for m in MEMBERS {
            let beat = Heartbeat { header: h(m, 0), ..beat };
            assert_eq!(beat.validate_from(expected_senders(&names::HEARTBEAT), &l), Ok(()));
        }
        // Slices too.
        let t = target();
        assert_eq!(t.0.validate_slice_from(expected_senders(&names::TARGET), &t.1, &l), Ok(()));
        let forged = TargetHeader { header: h(Module::Optimiser, 2), ..t.0 };
        assert!(forged.validate_slice_from(expected_senders(&names::TARGET), &t.1, &l).is_err());
        // Every service has its senders.
        for spec in names::ALL {
            assert!(!expected_senders(&spec).is_empty(), "{}", spec.name);
        }
        let expect = |spec: &ServiceSpec, m: Module| assert_eq!(expected_senders(spec), &[m], "{}", spec.name);
        expect(&names::ACTUATION, Module::Executor);
        expect(&names::PLANT_STATE, Module::Bridge);
        expect(&names::OBSERVATION, Module::Executor);
        expect(&names::PLAN_SET, Module::Replanner);
        expect(&names::TREE, Module::Replanner);
        expect(&names::CANDIDATES, Module::Optimiser);
        expect(&names::CYCLE_RECORD, Module::Synchroniser);
        expect(&names::SUMMARY, Module::Synchroniser);
        expect(&names::HEALTH, Module::Supervisor);
        expect(&names::RUN_CONTROL, Module::Supervisor);
        let line = refusal(&names::COMMAND, &forged.header, "why");
        assert_eq!(line, "refused a message on aura/command from optimiser (cycle 2): why");
    }

    fn edge() -> Edge {
        Edge { state: x(), control: u() }
    }

    fn target() -> (TargetHeader, Vec<Edge>) {
        let hd = TargetHeader {
            header: h(Module::Synchroniser, 2),
            kind: TARGET_REROOT,
            children: 2,
            only: 0,
            _pad: 0,
            root: x(),
            predicted: x(),
            planner_iterations: 300,
            optimiser_steps: 25,
            deadline_ns: 0,
            goal: Vector::default(),
            epoch: 1 << 32,
            node: 7,
        };
        (hd, vec![edge(), edge()])
    }

    #[test]
    fn target_rules() {
        refuses_slice(
            target(),
            &[
                ("kind = 3", |t, _| t.kind = 3),
                ("only = 1", |t, _| t.only = 1),
                ("children = 3: more than the records received (2)", |t, _| t.children = 3),
                ("children = 4294967295", |t, _| t.children = u32::MAX),
                ("records = 5: more than max_children (4)", |t, r| {
                    r.extend([edge(); 3]);
                    t.children = 5
                }),
                ("planner_iterations = 20001", |t, _| t.planner_iterations = 20_001),
                ("optimiser_steps = 26", |t, _| t.optimiser_steps = 26),
                ("root: component 2 is NaN", |t, _| t.root = nan_at(x(), 2)),
                ("predicted: expected 3 numbers, got dimension 0", |t, _| t.predicted = Vector::default()),
                ("records[1].state: component 0 is NaN", |_, r| r[1].state = nan_at(x(), 0)),
                ("records[0].control: expected 2 numbers, got dimension 3", |_, r| r[0].control = x()),
                ("header.cycle = 200", |t, _| t.header.cycle = 200),
            ],
        );
        // A finish target carries nothing; records beyond `children` are not read.
        let finish =
            TargetHeader { header: h(Module::Synchroniser, 9), kind: TARGET_FINISH, ..TargetHeader::default() };
        assert_eq!(finish.validate_slice(&[], &limits()), Ok(()));
        let (t, mut r) = target();
        r.push(Edge { state: nan_at(x(), 0), control: u() });
        assert_eq!(t.validate_slice(&r, &limits()), Ok(()));
        let again = TargetHeader { only: Module::Optimiser as u32, ..t };
        assert_eq!(again.validate_slice(&r, &limits()), Ok(()));
    }

    /// A realtime target: the budget is the deadline, no counts.
    fn realtime_target() -> (TargetHeader, Vec<Edge>) {
        let (t, r) = target();
        let header = Header { stamp_ns: STAMP, ..t.header };
        (TargetHeader { header, planner_iterations: 0, optimiser_steps: 0, deadline_ns: STAMP + 80_000_000, ..t }, r)
    }

    #[test]
    fn target_time_rules() {
        refuses_slice(
            realtime_target(),
            &[
                ("deadline_ns = 18446744073709551615", |t, _| t.deadline_ns = u64::MAX),
                ("more than MAX_SPAN_NS", |t, _| t.deadline_ns = STAMP + MAX_SPAN_NS + 1),
                ("deadline_ns = 1000080000000 with planner_iterations = 300", |t, _| t.planner_iterations = 300),
                ("and optimiser_steps = 25", |t, _| t.optimiser_steps = 25),
                ("deadline_ns = 1000080000000 on a finish target", |t, r| {
                    t.kind = TARGET_FINISH;
                    r.clear();
                    t.children = 0
                }),
            ],
        );
        // A target sent again after its cycle's deadline keeps that deadline.
        let (t, r) = realtime_target();
        let resent = TargetHeader { only: Module::Replanner as u32, deadline_ns: 1, ..t };
        assert_eq!(resent.validate_slice(&r, &limits()), Ok(()));
    }

    fn entry(plan: u32, role: u32, control: Vector) -> PlanEntry {
        PlanEntry { plan, role, cost: 3.0 + plan as f64, state: x(), control, node: 0 }
    }

    fn plan_set() -> (PlanSetHeader, Vec<PlanEntry>) {
        let hd = PlanSetHeader { header: h(Module::Replanner, 2), plans: 2, fresh: 0, root: x(), ..Default::default() };
        let rs = vec![
            entry(0, ROLE_PATH, u()),
            entry(0, ROLE_PATH, Vector::default()),
            entry(0, ROLE_NEXT_CHILD, u()),
            entry(1, ROLE_PATH, u()),
            entry(1, ROLE_PATH, u()),
            entry(1, ROLE_PATH, Vector::default()),
        ];
        (hd, rs)
    }

    #[test]
    fn plan_set_rules() {
        refuses_slice(
            plan_set(),
            &[
                ("plans = 3: more than replan.plans (2)", |h, _| h.plans = 3),
                ("fresh = 2", |h, _| h.fresh = 2),
                ("root: component 0 is NaN", |h, _| h.root = nan_at(x(), 0)),
                ("records[3].plan = 1: not below plans = 1", |h, _| h.plans = 1),
                ("records = 6: more than plans × (max_path + max_children) (0)", |h, _| h.plans = 0),
                ("records[2].role = 2", |_, r| r[2].role = 2),
                ("records[1].cost = NaN", |_, r| r[1].cost = f64::NAN),
                ("records[0].cost = inf", |_, r| r.iter_mut().for_each(|e| e.cost = f64::INFINITY)),
                ("records[3].cost = -1", |_, r| r.iter_mut().filter(|e| e.plan == 1).for_each(|e| e.cost = -1.0)),
                ("records[4].cost = 9: plan 1 has cost 4", |_, r| r[4].cost = 9.0),
                ("records[3].state: expected 3 numbers, got dimension 7", |_, r| r[3].state.dim = 7),
                ("records[2].control: component 1 is NaN", |_, r| r[2].control = nan_at(u(), 1)),
                ("records[0].control: expected 2 numbers, got dimension 0", |_, r| r[0].control = Vector::default()),
                ("records[5].control: expected 2 numbers, got dimension 3", |_, r| r[5].control = x()),
                ("plan 1 has no path state", |_, r| r.truncate(3)),
                ("plan 1: path states = 6: more than max_path (5)", |_, r| {
                    let e = r[4];
                    r.splice(4..4, [e; 3]);
                }),
                ("plan 0: next children = 5: more than max_children (4)", |_, r| {
                    let e = r[2];
                    r.splice(2..2, [e; 4]);
                }),
                ("records = 19: more than plans × (max_path + max_children) (18)", |_, r| {
                    let e = r[2];
                    r.extend([e; 13]);
                }),
            ],
        );
        // No plans: an empty answer.
        let none = PlanSetHeader { plans: 0, ..plan_set().0 };
        assert_eq!(none.validate_slice(&[], &limits()), Ok(()));
    }

    fn candidates() -> (CandidateHeader, Vec<Candidate>) {
        let hd = CandidateHeader {
            header: h(Module::Optimiser, 2),
            samples: 2,
            children: 2,
            steps: 25,
            ..Default::default()
        };
        let rs = (0..4)
            .map(|i| Candidate { sample: i / 2, child: i % 2, start: x(), control: u(), end_error: 0.1 * i as f64 })
            .collect();
        (hd, rs)
    }

    #[test]
    fn candidates_rules() {
        refuses_slice(
            candidates(),
            &[
                ("samples = 4: more than optimise.samples (3)", |h, _| h.samples = 4),
                ("samples = 4294967295", |h, _| h.samples = u32::MAX),
                ("children = 5: more than max_children (4)", |h, _| h.children = 5),
                ("steps = 26", |h, _| h.steps = 26),
                ("records = 4: more than samples × children (2)", |h, _| h.samples = 1),
                ("records = 4: more than samples × children (0)", |h, _| h.children = 0),
                ("records[0].sample = 2: not below samples = 2", |_, r| r[0].sample = 2),
                ("records[3].child = 7: not below children = 2", |_, r| r[3].child = 7),
                ("records[1].start: component 0 is NaN", |_, r| r[1].start = nan_at(x(), 0)),
                ("records[2].control: expected 2 numbers, got dimension 1", |_, r| r[2].control.dim = 1),
                ("records[0].end_error = NaN", |_, r| r[0].end_error = f64::NAN),
                ("records[0].end_error = -0.5", |_, r| r[0].end_error = -0.5),
            ],
        );
        // An unreachable child (+inf error) is meaningful; an empty batch is an answer.
        let (hd, mut rs) = candidates();
        rs[1].end_error = f64::INFINITY;
        assert_eq!(hd.validate_slice(&rs, &limits()), Ok(()));
        let empty = CandidateHeader { samples: 0, steps: 0, ..hd };
        assert_eq!(empty.validate_slice(&[], &limits()), Ok(()));
    }

    #[test]
    fn tree_rules() {
        let seg = TreeSegment { from: [0.0, 1.0, 0.0], to: [1.0, 1.0, 0.0] };
        let hd = TreeHeader { header: h(Module::Replanner, 9), nodes: 4, truncated: 0, _pad: 0 };
        refuses_slice(
            (hd, vec![seg; 3]),
            &[
                ("truncated = 2", |h, _| h.truncated = 2),
                ("nodes = 3: fewer than the 3 edges sent + 1", |h, _| h.nodes = 3),
                ("records = 11: more than max_tree_edges (10)", |h, r| {
                    h.nodes = 100;
                    let e = r[0];
                    r.extend([e; 8])
                }),
                ("records[2].to[1] = NaN", |_, r| r[2].to[1] = f64::NAN),
                ("records[0].from[0] = -inf", |_, r| r[0].from[0] = f64::NEG_INFINITY),
            ],
        );
        let truncated = TreeHeader { nodes: 1000, truncated: 1, ..hd };
        assert_eq!(truncated.validate_slice(&[seg; 10], &limits()), Ok(()));
        assert_eq!(TreeHeader { nodes: 0, ..hd }.validate_slice(&[], &limits()), Ok(()));
    }
}
