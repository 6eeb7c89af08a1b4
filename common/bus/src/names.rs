//! Every service name, with the quality of service it is created with. Creator and openers
//! all use these specs, so a service's settings live in one place.

/// A publish-subscribe service (and the event service of the same name that wakes its
/// subscribers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSpec {
    pub name: &'static str,
    /// Samples a subscriber can hold before the oldest is overwritten.
    pub buffer: usize,
    /// Samples delivered to a subscriber that connects late.
    pub history: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
}

const fn small(name: &'static str, buffer: usize) -> ServiceSpec {
    ServiceSpec { name, buffer, history: 0, max_publishers: 4, max_subscribers: 4 }
}

/// Slices are large: few ports and short buffers keep the preallocated memory small.
const fn large(name: &'static str) -> ServiceSpec {
    ServiceSpec { name, buffer: 2, history: 0, max_publishers: 2, max_subscribers: 2 }
}

/// synchroniser → executor: the control for the next interval.
pub const COMMAND: ServiceSpec = small("aura/command", 4);
/// executor → bridge: what the plant does for one interval.
pub const ACTUATION: ServiceSpec = small("aura/actuation", 4);
/// bridge → executor: the measured state.
pub const PLANT_STATE: ServiceSpec = small("aura/plant_state", 4);
/// executor → synchroniser: the checked observation.
pub const OBSERVATION: ServiceSpec = small("aura/observation", 4);
/// synchroniser → replanner, optimiser: the new root, its children, the prediction.
pub const TARGET: ServiceSpec = ServiceSpec { max_subscribers: 4, ..large("aura/target") };
/// replanner → synchroniser: the plan set.
pub const PLAN_SET: ServiceSpec = large("aura/plan_set");
/// optimiser → synchroniser: the candidate controls.
pub const CANDIDATES: ServiceSpec = large("aura/candidates");
/// replanner → supervisor: the final tree.
pub const TREE: ServiceSpec = large("aura/tree");
/// every module → supervisor: per-cycle work reports (a dozen a cycle; room for a supervisor
/// descheduled for a second or two of fast lockstep cycles).
pub const REPORT: ServiceSpec = ServiceSpec { max_publishers: 12, ..small("aura/report", 2048) };
/// synchroniser → supervisor: one record per cycle.
pub const CYCLE_RECORD: ServiceSpec = small("aura/cycle_record", 512);
/// supervisor → synchroniser: which cycle records are on disk (back-pressure in lockstep,
/// re-sending in realtime).
pub const RECORD_ACK: ServiceSpec = small("aura/record_ack", 8);
/// synchroniser → supervisor: the run's end and its figures.
pub const SUMMARY: ServiceSpec = small("aura/summary", 4);
/// every module → supervisor: sign of life.
pub const HEARTBEAT: ServiceSpec = ServiceSpec { max_publishers: 12, ..small("aura/heartbeat", 64) };
/// supervisor → every module: up / down news.
pub const HEALTH: ServiceSpec = ServiceSpec { max_subscribers: 12, history: 8, ..small("aura/health", 32) };
/// supervisor → every module: stop.
pub const RUN_CONTROL: ServiceSpec = ServiceSpec { max_subscribers: 12, history: 1, ..small("aura/run_control", 4) };

/// Every service, for listings and tests.
pub const ALL: [ServiceSpec; 15] = [
    COMMAND,
    ACTUATION,
    PLANT_STATE,
    OBSERVATION,
    TARGET,
    PLAN_SET,
    CANDIDATES,
    TREE,
    REPORT,
    CYCLE_RECORD,
    RECORD_ACK,
    SUMMARY,
    HEARTBEAT,
    HEALTH,
    RUN_CONTROL,
];
