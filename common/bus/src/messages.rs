//! Every payload type on the bus. Fixed-size messages for states and commands; slices
//! (a fixed-size user header + a slice of fixed-size records, the slice length sized from
//! the scenario up front) for plan sets, candidate batches and tree snapshots.
//!
//! Numeric codes (modes, kinds, outcomes) are `u32` fields with the meanings given by the
//! `*_` constants below, so that another language mirrors them without Rust enums.
use crate::header::Header;
use crate::vector::Vector;
use iceoryx2::prelude::ZeroCopySend;

// ---- executor ↔ synchroniser ↔ bridge -------------------------------------------------

/// [`Command::mode`]: hold `control` for one interval.
pub const MODE_APPLY: u32 = 0;
/// [`Command::mode`]: the safe hold: the plant stays where it is (no control applied).
/// The bridge answers it with its state, as the outcome of the cycle.
pub const MODE_HOLD: u32 = 1;
/// [`Actuation::mode`] only: the executor's own hold (no command by the deadline, or a
/// refused state). The plant stops; the bridge does not answer it, so no reply can be
/// taken for the outcome of a cycle.
pub const MODE_SAFE_HOLD: u32 = 2;

/// The synchroniser's command for cycle `header.cycle`: the control to execute, the state
/// it is expected to reach and by when the executor must have the next one.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraCommand")]
pub struct Command {
    pub header: Header,
    pub mode: u32,
    pub _pad: u32,
    pub control: Vector,
    /// The nominal state this control leads to (x_next).
    pub expected: Vector,
    /// Plant time the control is held, seconds (Δt).
    pub duration_s: f64,
    /// CLOCK_MONOTONIC ns by which the next command is due (0 in lockstep: no deadline).
    pub next_deadline_ns: u64,
    /// CLOCK_MONOTONIC ns at which this interval ends on the run's absolute schedule
    /// (realtime; 0 in lockstep, or for "Δt from when the executor takes it").
    pub end_ns: u64,
}

/// What the executor asks the plant (bridge) to do for one interval.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraActuation")]
pub struct Actuation {
    pub header: Header,
    pub mode: u32,
    pub _pad: u32,
    pub control: Vector,
    /// Plant time the control is held, seconds.
    pub duration_s: f64,
    /// CLOCK_MONOTONIC ns at which the interval ends in realtime (0 in lockstep: answer
    /// at once).
    pub end_ns: u64,
}

/// The plant's state as the bridge measured it at the end of cycle `header.cycle`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraPlantState")]
pub struct PlantState {
    pub header: Header,
    pub state: Vector,
}

/// [`Observation::status`]: the state is valid.
pub const OBS_OK: u32 = 0;
/// [`Observation::status`]: the bridge sent an unusable state (NaN, infinite, wrong
/// dimension); `state` holds what it sent, the run must stop.
pub const OBS_REJECTED: u32 = 1;

/// The observed state, checked by the executor, forwarded to the synchroniser.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraObservation")]
pub struct Observation {
    pub header: Header,
    pub status: u32,
    pub _pad: u32,
    pub state: Vector,
    /// When the executor received the bridge's state (for the bridge → executor hop).
    pub bridge_stamp_ns: u64,
    pub received_ns: u64,
}

// ---- synchroniser → replanner and optimiser ---------------------------------------------

/// [`TargetHeader::kind`]: re-root the tree at `root`, continue the search.
pub const TARGET_REROOT: u32 = 0;
/// [`TargetHeader::kind`]: forget the tree, plan afresh from `root` (offline phase,
/// restart plan, or a replanner that lost its tree).
pub const TARGET_RESTART: u32 = 1;
/// [`TargetHeader::kind`]: the run is over: publish the final tree snapshot.
pub const TARGET_FINISH: u32 = 2;

/// The user header of a target message; its slice holds the children of `root` in the
/// tree (what the optimiser steers towards).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraTargetHeader")]
pub struct TargetHeader {
    pub header: Header,
    pub kind: u32,
    /// How many slice entries are children of `root`.
    pub children: u32,
    /// 0: for every module; otherwise the one [`crate::Module`] it is sent again for (a
    /// restarted replanner or optimiser that missed it).
    pub only: u32,
    pub _pad: u32,
    /// The new root: x_next of π*.
    pub root: Vector,
    /// Where the control being executed is predicted to end (the optimiser samples around it).
    pub predicted: Vector,
    /// Budget for this cycle in planner iterations (lockstep), 0 = none.
    pub planner_iterations: u64,
    /// Budget in optimiser steps (lockstep), 0 = none.
    pub optimiser_steps: u64,
    /// CLOCK_MONOTONIC ns by which results are due (realtime), 0 = none.
    pub deadline_ns: u64,
    /// The goal to plan to (a run of several laps goes back and forth); dimension 0: the
    /// scene's goal.
    pub goal: Vector,
    /// The tree node `root` names, as the plan set named it: the tree's epoch and the
    /// node's key ([`NODE_NONE`] for a restart target from a state that is no tree node).
    /// A re-root is made at that node, never at a node found by comparing states.
    pub epoch: u64,
    pub node: u64,
}

/// [`TargetHeader::node`], [`PlanEntry::node`]: no tree node.
pub const NODE_NONE: u64 = u64::MAX;

/// A tree edge into a child: the child's state and the control that reaches it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraEdge")]
pub struct Edge {
    pub state: Vector,
    pub control: Vector,
}

// ---- replanner → synchroniser -------------------------------------------------------------

/// The user header of a plan set: `plans` solutions from the current root, cheapest first.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraPlanSetHeader")]
pub struct PlanSetHeader {
    pub header: Header,
    pub plans: u32,
    /// 1 when the replanner lost its tree and planned afresh (a crash restart).
    pub fresh: u32,
    pub root: Vector,
    /// Iterations spent this cycle.
    pub iterations: u64,
    pub tree_nodes: u64,
    /// When the replanner received the target it answers (the sync → replanner hop).
    pub target_received_ns: u64,
    pub work_start_ns: u64,
    /// The tree the plan set's node keys belong to (a new one after every reset of the
    /// replanner's tree, and unique to the replanner process), and the root's key.
    pub epoch: u64,
    pub root_node: u64,
}

/// [`PlanEntry::role`]: a state of the plan's path (`index` along it).
pub const ROLE_PATH: u32 = 0;
/// [`PlanEntry::role`]: a child of the plan's second state (its x_next), with the edge control.
pub const ROLE_NEXT_CHILD: u32 = 1;

/// One record of a plan set. A plan's path states come in order; `control` of path entry
/// `i` drives state `i` to state `i + 1` (zero on the last).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraPlanEntry")]
pub struct PlanEntry {
    pub plan: u32,
    pub role: u32,
    /// The plan's cost J (the same on every entry of a plan).
    pub cost: f64,
    pub state: Vector,
    pub control: Vector,
    /// The tree node of `state` (its key in the plan set's epoch).
    pub node: u64,
}

// ---- optimiser → synchroniser ---------------------------------------------------------------

/// The user header of a candidate batch: `samples × children` optimised controls.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraCandidateHeader")]
pub struct CandidateHeader {
    pub header: Header,
    pub samples: u32,
    pub children: u32,
    pub steps: u64,
    pub target_received_ns: u64,
    pub work_start_ns: u64,
}

/// One optimised control: from sample state `start` towards target child `child`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraCandidate")]
pub struct Candidate {
    pub sample: u32,
    pub child: u32,
    pub start: Vector,
    pub control: Vector,
    /// Metric distance from Γ(start, control) to the child.
    pub end_error: f64,
}

// ---- replanner → supervisor ---------------------------------------------------------------

/// The user header of a tree snapshot (for the run's picture).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraTreeHeader")]
pub struct TreeHeader {
    pub header: Header,
    pub nodes: u64,
    /// 1 when the tree had more edges than the snapshot holds.
    pub truncated: u32,
    pub _pad: u32,
}

/// One tree edge in workspace coordinates.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraTreeSegment")]
pub struct TreeSegment {
    pub from: [f64; 3],
    pub to: [f64; 3],
}

// ---- telemetry and run control ----------------------------------------------------------------

/// [`Report::unit`]: the budget counts planner iterations or optimiser steps.
pub const UNIT_ITERATIONS: u32 = 0;
/// [`Report::unit`]: the budget is wall time in nanoseconds.
pub const UNIT_NANOSECONDS: u32 = 1;

/// [`Report::what`]: a module's work in a cycle (planning, optimising, simulating).
pub const WHAT_WORK: u32 = 0;
/// [`Report::what`]: the synchroniser's decision: last input received → next command sent.
pub const WHAT_DECISION: u32 = 1;
/// [`Report::what`] of a hop: the message named arrived (start = its publish stamp,
/// end = when the receiver took it).
pub const HOP_COMMAND: u32 = 10;
pub const HOP_ACTUATION: u32 = 11;
pub const HOP_PLANT_STATE: u32 = 12;
pub const HOP_OBSERVATION: u32 = 13;
pub const HOP_TARGET: u32 = 14;
pub const HOP_PLAN_SET: u32 = 15;
pub const HOP_CANDIDATES: u32 = 16;
/// [`Report::what`]: a module refused a message; `done` is its running count of refusals,
/// `flags` the refused message's claimed sender.
pub const WHAT_REFUSED: u32 = 20;
/// [`Report::what`]: the executor took the bridge's answer to an actuation (realtime):
/// `start_ns` = when it was due (the actuation's `end_ns`), `end_ns` = when it came,
/// `budget` = the lateness (ns) past which it counts as late, `flags` [`FLAG_LATE`] if it was.
pub const WHAT_ANSWER: u32 = 21;

/// The name of a [`Report::what`] code (CSV and `aura trace`).
pub fn what_name(what: u32) -> &'static str {
    match what {
        WHAT_WORK => "work",
        WHAT_DECISION => "decision",
        HOP_COMMAND => "hop:command",
        HOP_ACTUATION => "hop:actuation",
        HOP_PLANT_STATE => "hop:plant_state",
        HOP_OBSERVATION => "hop:observation",
        HOP_TARGET => "hop:target",
        HOP_PLAN_SET => "hop:plan_set",
        HOP_CANDIDATES => "hop:candidates",
        WHAT_REFUSED => "refused",
        WHAT_ANSWER => "answer",
        _ => "unknown",
    }
}

/// [`Report::flags`]: the executor held the plant (no command by the deadline, or a
/// rejected state).
pub const FLAG_SAFE_HOLD: u32 = 1;
/// [`Report::flags`] of a [`WHAT_ANSWER`]: the bridge answered later than its due time by
/// more than `budget` ns (`bridge_timing.late` of the interval).
pub const FLAG_LATE: u32 = 2;

/// [`Report::replan`]: not a replanner's work span.
pub const REPLAN_NONE: u32 = 0;
/// [`Report::replan`]: re-rooted at the target and continued the search.
pub const REPLAN_REROOT: u32 = 1;
/// [`Report::replan`]: a restart target at the root it already had: the search continued.
pub const REPLAN_CONTINUE: u32 = 2;
/// [`Report::replan`]: a restart target: planned afresh (offline phase, restart plan).
pub const REPLAN_RESTART: u32 = 3;
/// [`Report::replan`]: a re-root target not in the tree (a restarted process): planned
/// afresh with the offline budget.
pub const REPLAN_FRESH: u32 = 4;

/// The name of a [`Report::replan`] code (CSV and `aura trace`); "" for none.
pub fn replan_name(replan: u32) -> &'static str {
    match replan {
        REPLAN_REROOT => "reroot",
        REPLAN_CONTINUE => "continue",
        REPLAN_RESTART => "restart",
        REPLAN_FRESH => "fresh",
        _ => "",
    }
}

/// One span of one module in one cycle: its work (start, end, budget, what it got done)
/// or a bus hop (publish stamp → receipt).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraReport")]
pub struct Report {
    pub header: Header,
    pub unit: u32,
    pub what: u32,
    pub start_ns: u64,
    pub end_ns: u64,
    pub budget: u64,
    pub done: u64,
    pub flags: u32,
    /// A replanner's work span: how it got its tree (`REPLAN_*`); the split below is
    /// what tells re-rooting cost from search speed.
    pub replan: u32,
    /// Finding the target node and re-rooting there (or restarting the planner).
    pub reroot_ns: u64,
    /// The planner's search for the cycle's budget (`done` iterations).
    pub search_ns: u64,
    pub tree_nodes: u64,
}

/// [`CycleRecord::source`]: what produced the executed control. An optimised candidate of
/// the local optimiser's batch (and nothing else).
pub const SOURCE_OPTIMISED: u32 = 0;
/// The planner's own edge control (of a plan set, a restart plan, or π* followed on).
pub const SOURCE_PLANNER: u32 = 1;
/// No control: the plant held while a blocking plan is made.
pub const SOURCE_HOLD: u32 = 2;
/// A recovery control computed from the observed state itself after the plan's control and
/// every candidate collided from there (the synchroniser's repair; strategies with the
/// optimiser only).
pub const SOURCE_REPAIR: u32 = 3;
/// The final approach: every plan ends in the goal region and the robot is just outside;
/// a descent from the observed state into the region (strategies with the optimiser only).
pub const SOURCE_APPROACH: u32 = 4;
/// The MPPI baseline's own control (`strategy = "mppi"`: no planner, no optimiser).
pub const SOURCE_MPPI: u32 = 5;

/// Every [`CycleRecord::source`] with its name (CSV readers, validation, docs).
pub const SOURCES: [(u32, &str); 6] = [
    (SOURCE_OPTIMISED, "optimised"),
    (SOURCE_PLANNER, "planner"),
    (SOURCE_HOLD, "hold"),
    (SOURCE_REPAIR, "repair"),
    (SOURCE_APPROACH, "approach"),
    (SOURCE_MPPI, "mppi"),
];

/// Bits of [`CycleRecord::fallbacks`].
pub const FALLBACK_LATE_OPTIMISER: u32 = 1;
pub const FALLBACK_LATE_REPLANNER: u32 = 2;
pub const FALLBACK_RESTART_PLAN: u32 = 4;
pub const FALLBACK_SAFE_HOLD: u32 = 8;

/// The synchroniser's record of one cycle: what was observed, what was expected, which
/// control goes next and why.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraCycleRecord")]
pub struct CycleRecord {
    pub header: Header,
    /// The observed state at the end of the cycle.
    pub observed: Vector,
    /// The nominal state the executed control was expected to reach.
    pub nominal: Vector,
    /// The control that was executed this cycle.
    pub control: Vector,
    /// Index of π* in the plan set the executed control came from.
    pub plan: u32,
    pub source: u32,
    pub fallbacks: u32,
    /// The record's number in the run (1, 2, …, no gaps): how the supervisor finds a record
    /// lost on the way, and what it acknowledges ([`RecordAck`]).
    pub seq: u32,
    /// The last input's arrival and the next command's publication (the decision latency).
    pub last_input_ns: u64,
    pub decided_ns: u64,
}

/// The replanner's, the optimiser's, ... sign of life.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraHeartbeat")]
pub struct Heartbeat {
    pub header: Header,
    pub pid: u32,
    pub _pad: u32,
}

/// [`Health::state`]
pub const HEALTH_UP: u32 = 0;
pub const HEALTH_DOWN: u32 = 1;

/// The supervisor's word on a module: up (its ports are connected) or down (it died).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraHealth")]
pub struct Health {
    pub header: Header,
    pub module: u32,
    pub state: u32,
    pub pid: u32,
    pub _pad: u32,
}

/// [`RunControl::kind`]: stop now (the supervisor shuts the group down).
pub const CONTROL_STOP: u32 = 0;

/// The supervisor's orders to every module.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraRunControl")]
pub struct RunControl {
    pub header: Header,
    pub kind: u32,
    pub _pad: u32,
}

/// The supervisor's receipt for the cycle records: every record with `seq` up to
/// `through` is on disk; `highest` is the largest `seq` it has seen (a record below it
/// and not acknowledged was lost on the way, and is sent again).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraRecordAck")]
pub struct RecordAck {
    pub header: Header,
    pub through: u64,
    pub highest: u64,
}

/// [`RunSummary::outcome`]
pub const OUTCOME_GOAL: u32 = 0;
pub const OUTCOME_CYCLE_LIMIT: u32 = 1;
pub const OUTCOME_TIME_LIMIT: u32 = 2;
pub const OUTCOME_BRIDGE_FAULT: u32 = 3;
pub const OUTCOME_NO_PLAN: u32 = 4;

/// The synchroniser's account of a finished run.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraRunSummary")]
pub struct RunSummary {
    pub header: Header,
    pub outcome: u32,
    /// Cycle records sent in the run (the last record's `seq`).
    pub records: u32,
    pub cycles: u64,
    pub offline_s: f64,
    pub execution_s: f64,
    pub blocking_replan_s: f64,
    /// J of the executed path: the sum of metric distances between consecutive observed states.
    pub cost: f64,
    pub mean_tracking_error: f64,
    pub late_optimiser: u64,
    pub late_replanner: u64,
    pub restart_plans: u64,
    pub safe_holds: u64,
    /// The reason for a bridge fault (the rejected component as text), NUL-padded.
    pub detail: [u8; 96],
}

impl RunSummary {
    pub fn detail_text(&self) -> String {
        let end = self.detail.iter().position(|&b| b == 0).unwrap_or(self.detail.len());
        String::from_utf8_lossy(&self.detail[..end]).into_owned()
    }

    pub fn set_detail(&mut self, text: &str) {
        self.detail = [0; 96];
        let bytes = text.as_bytes();
        let n = bytes.len().min(95);
        self.detail[..n].copy_from_slice(&bytes[..n]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    /// The type names are what another language's bridge must match: pin them.
    #[test]
    #[allow(unsafe_code)]
    fn type_names_are_explicit() {
        // SAFETY: type_name only returns the string given in #[type_name].
        let names = unsafe {
            [Command::type_name(), PlantState::type_name(), Actuation::type_name(), Observation::type_name()]
        };
        assert_eq!(names, ["AuraCommand", "AuraPlantState", "AuraActuation", "AuraObservation"]);
    }

    /// Field offsets of what a bridge in another language mirrors (ctypes, C): a change here
    /// must bump BUS_VERSION and the mirror.
    #[test]
    fn bridge_facing_offsets_are_pinned() {
        use std::mem::offset_of;
        assert_eq!(
            [
                offset_of!(Header, version),
                offset_of!(Header, sender),
                offset_of!(Header, run_id),
                offset_of!(Header, cycle),
                offset_of!(Header, stamp_ns)
            ],
            [0, 4, 8, 16, 24]
        );
        assert_eq!([offset_of!(crate::Vector, dim), offset_of!(crate::Vector, v)], [0, 8]);
        assert_eq!(
            [
                offset_of!(Actuation, mode),
                offset_of!(Actuation, control),
                offset_of!(Actuation, duration_s),
                offset_of!(Actuation, end_ns)
            ],
            [32, 40, 112, 120]
        );
        assert_eq!(offset_of!(PlantState, state), 32);
        assert_eq!([offset_of!(Heartbeat, pid), std::mem::size_of::<Heartbeat>()], [32, 40]);
        assert_eq!([offset_of!(RunControl, kind), std::mem::size_of::<RunControl>()], [32, 40]);
    }

    /// Sizes a mirror must reproduce (no hidden padding).
    #[test]
    fn layouts_have_no_hidden_padding() {
        use std::mem::size_of;
        assert_eq!(size_of::<Header>(), 32);
        assert_eq!(size_of::<crate::Vector>(), 8 + 8 * crate::MAX_DIM);
        assert_eq!(size_of::<PlantState>(), 32 + 72);
        assert_eq!(size_of::<Actuation>(), 32 + 8 + 72 + 16);
        assert_eq!(size_of::<Observation>(), 32 + 8 + 72 + 16);
        assert_eq!(size_of::<Report>(), 32 + 8 + 32 + 8 + 24);
    }
}
