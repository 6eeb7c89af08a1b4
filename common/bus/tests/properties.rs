//! Properties of the bus's checks over generated messages (proptest; a fixed seed and a
//! fixed number of cases, so every run tries the same messages):
//!
//! 1. every `Validate` / `ValidateSlice` impl returns, never panics, for arbitrary fields
//!    (any bit pattern of every number, any dimension, any count of records) and limits;
//! 2. a message built valid passes, and still passes and is unchanged after a trip through
//!    the bus (iceoryx2 shared memory: what a receiver actually reads);
//! 3. a valid message with any one field spoiled beyond its stated rule (the Validate impls'
//!    doc comments, docs/runtime.md's table) is refused, with a reason naming that field.
use aura_bus::validate::{MAX_DURATION_S, MAX_LAG_NS, MEMBERS, PID_MAX};
use aura_bus::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
use std::fmt::Debug;

/// Cases per property and message type: all of them run in a few seconds.
const CASES: u32 = 256;
const RUN: u64 = 77;

/// The limits valid messages are built for (small, so that counts reach their bounds).
const L: Limits = Limits {
    nx: 3,
    nu: 2,
    max_children: 5,
    max_path: 6,
    plans: 3,
    samples: 4,
    max_tree_edges: 24,
    max_cycles: 100,
    max_iterations: 20_000,
    max_steps: 25,
};

/// Runs `test` on `cases` values of `strategy` from a fixed seed; panics with the smallest
/// failing value.
fn check<S: Strategy>(cases: u32, strategy: S, test: impl Fn(S::Value) -> Result<(), TestCaseError>) {
    let config = Config { cases, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    if let Err(e) = runner.run(&strategy, test) {
        panic!("{e}");
    }
}

// ---- arbitrary fields ------------------------------------------------------------------------

fn any_f64() -> impl Strategy<Value = f64> {
    let special = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, f64::MAX, f64::MIN, 5e-324, 1e300];
    prop_oneof![any::<u64>().prop_map(f64::from_bits), prop::sample::select(special.to_vec()), -10.0..10.0f64]
}

fn any_u32() -> impl Strategy<Value = u32> {
    prop_oneof![any::<u32>(), 0..32u32, Just(u32::MAX)]
}

fn any_u64() -> impl Strategy<Value = u64> {
    prop_oneof![any::<u64>(), 0..1000u64, Just(u64::MAX)]
}

fn any_vector() -> impl Strategy<Value = Vector> {
    (prop_oneof![0..=10u32, any::<u32>()], any::<u32>(), prop::array::uniform8(any_f64()))
        .prop_map(|(dim, _pad, v)| Vector { dim, _pad, v })
}

fn any_header() -> impl Strategy<Value = Header> {
    (prop_oneof![Just(BUS_VERSION), any::<u32>()], prop_oneof![0..8u32, any::<u32>()], any_u64(), any_u64(), any_u64())
        .prop_map(|(version, sender, run_id, cycle, stamp_ns)| Header { version, sender, run_id, cycle, stamp_ns })
}

/// Limits as a scenario may give them (dimensions past MAX_DIM too, zero counts).
fn any_limits() -> impl Strategy<Value = Limits> {
    (0..=10usize, 0..=10usize, 0..=70usize, 0..=600usize, 0..=12usize, 0..=64usize, 0..=5000usize, any_u64(), any_u64())
        .prop_map(|(nx, nu, max_children, max_path, plans, samples, max_tree_edges, max_cycles, max_iterations)| {
            Limits {
                nx,
                nu,
                max_children,
                max_path,
                plans,
                samples,
                max_tree_edges,
                max_cycles,
                max_iterations,
                max_steps: max_iterations / 3,
            }
        })
}

fn any_command() -> impl Strategy<Value = Command> {
    (any_header(), any_u32(), any_vector(), any_vector(), any_f64(), any_u64(), any_u64()).prop_map(
        |(header, mode, control, expected, duration_s, next_deadline_ns, end_ns)| Command {
            header,
            mode,
            _pad: 0,
            control,
            expected,
            duration_s,
            next_deadline_ns,
            end_ns,
        },
    )
}

fn any_actuation() -> impl Strategy<Value = Actuation> {
    (any_header(), any_u32(), any_vector(), any_f64(), any_u64()).prop_map(
        |(header, mode, control, duration_s, end_ns)| Actuation { header, mode, _pad: 0, control, duration_s, end_ns },
    )
}

fn any_plant_state() -> impl Strategy<Value = PlantState> {
    (any_header(), any_vector()).prop_map(|(header, state)| PlantState { header, state })
}

fn any_observation() -> impl Strategy<Value = Observation> {
    (any_header(), any_u32(), any_vector(), any_u64(), any_u64()).prop_map(
        |(header, status, state, bridge_stamp_ns, received_ns)| Observation {
            header,
            status,
            _pad: 0,
            state,
            bridge_stamp_ns,
            received_ns,
        },
    )
}

fn any_report() -> impl Strategy<Value = Report> {
    let times = (any_u64(), any_u64(), any_u64(), any_u64(), any_u64(), any_u64(), any_u64());
    (any_header(), any_u32(), any_u32(), any_u32(), any_u32(), times).prop_map(
        |(header, unit, what, flags, replan, (start_ns, end_ns, budget, done, reroot_ns, search_ns, tree_nodes))| {
            Report {
                header,
                unit,
                what,
                start_ns,
                end_ns,
                budget,
                done,
                flags,
                replan,
                reroot_ns,
                search_ns,
                tree_nodes,
            }
        },
    )
}

fn any_cycle_record() -> impl Strategy<Value = CycleRecord> {
    (any_header(), any_vector(), any_vector(), any_vector(), any_u32(), any_u32(), any_u32(), any_u64()).prop_map(
        |(header, observed, nominal, control, plan, source, fallbacks, t)| CycleRecord {
            header,
            observed,
            nominal,
            control,
            plan,
            source,
            fallbacks,
            seq: t as u32,
            last_input_ns: t,
            decided_ns: t.rotate_left(7),
        },
    )
}

fn any_summary() -> impl Strategy<Value = RunSummary> {
    let counts = (any_u64(), any_u64(), any_u64(), any_u64(), any_u64());
    let figures = (any_f64(), any_f64(), any_f64(), any_f64(), any_f64());
    (any_header(), any_u32(), counts, figures, prop::array::uniform32(any::<u8>()), any::<bool>()).prop_map(
        |(header, outcome, (cycles, lo, lr, rp, sh), (offline_s, execution_s, blocking, cost, mte), bytes, nul)| {
            let mut detail = [b'x'; 96];
            detail[..32].copy_from_slice(&bytes);
            if nul {
                detail[95] = 0;
            }
            RunSummary {
                header,
                outcome,
                records: lo as u32,
                cycles,
                offline_s,
                execution_s,
                blocking_replan_s: blocking,
                cost,
                mean_tracking_error: mte,
                late_optimiser: lo,
                late_replanner: lr,
                restart_plans: rp,
                safe_holds: sh,
                detail,
            }
        },
    )
}

fn any_heartbeat() -> impl Strategy<Value = Heartbeat> {
    (any_header(), any_u32()).prop_map(|(header, pid)| Heartbeat { header, pid, _pad: 0 })
}

fn any_health() -> impl Strategy<Value = Health> {
    (any_header(), any_u32(), any_u32(), any_u32()).prop_map(|(header, module, state, pid)| Health {
        header,
        module,
        state,
        pid,
        _pad: 0,
    })
}

fn any_run_control() -> impl Strategy<Value = RunControl> {
    (any_header(), any_u32()).prop_map(|(header, kind)| RunControl { header, kind, _pad: 0 })
}

fn any_target() -> impl Strategy<Value = (TargetHeader, Vec<Edge>)> {
    let budgets = (any_u64(), any_u64(), any_u64(), any_u64(), any_u64());
    let head = (any_header(), any_u32(), any_u32(), any_u32(), any_vector(), any_vector(), any_vector(), budgets);
    let edge = (any_vector(), any_vector()).prop_map(|(state, control)| Edge { state, control });
    (head, prop::collection::vec(edge, 0..80)).prop_map(
        |((header, kind, children, only, root, predicted, goal, (it, st, deadline_ns, epoch, node)), edges)| {
            let h = TargetHeader {
                header,
                kind,
                children,
                only,
                _pad: 0,
                root,
                predicted,
                planner_iterations: it,
                optimiser_steps: st,
                deadline_ns,
                goal,
                epoch,
                node,
            };
            (h, edges)
        },
    )
}

fn any_plan_set() -> impl Strategy<Value = (PlanSetHeader, Vec<PlanEntry>)> {
    let times = (any_u64(), any_u64(), any_u64(), any_u64(), any_u64(), any_u64());
    let head = (any_header(), prop_oneof![0..16u32, any::<u32>()], any_u32(), any_vector(), times);
    let entry = (prop_oneof![0..16u32, any::<u32>()], any_u32(), any_f64(), any_vector(), any_vector(), any_u64())
        .prop_map(|(plan, role, cost, state, control, node)| PlanEntry { plan, role, cost, state, control, node });
    (head, prop::collection::vec(entry, 0..200)).prop_map(|((header, plans, fresh, root, t), entries)| {
        let h = PlanSetHeader {
            header,
            plans,
            fresh,
            root,
            iterations: t.0,
            tree_nodes: t.1,
            target_received_ns: t.2,
            work_start_ns: t.3,
            epoch: t.4,
            root_node: t.5,
        };
        (h, entries)
    })
}

fn any_candidates() -> impl Strategy<Value = (CandidateHeader, Vec<Candidate>)> {
    let head = (any_header(), any_u32(), any_u32(), any_u64(), any_u64(), any_u64());
    let index = || prop_oneof![0..8u32, any::<u32>()];
    let record = (index(), index(), any_vector(), any_vector(), any_f64())
        .prop_map(|(sample, child, start, control, end_error)| Candidate { sample, child, start, control, end_error });
    (head, prop::collection::vec(record, 0..120)).prop_map(|((header, samples, children, steps, a, b), records)| {
        (CandidateHeader { header, samples, children, steps, target_received_ns: a, work_start_ns: b }, records)
    })
}

fn any_tree() -> impl Strategy<Value = (TreeHeader, Vec<TreeSegment>)> {
    let segment = (prop::array::uniform3(any_f64()), prop::array::uniform3(any_f64()))
        .prop_map(|(from, to)| TreeSegment { from, to });
    ((any_header(), any_u64(), any_u32()), prop::collection::vec(segment, 0..80))
        .prop_map(|((header, nodes, truncated), r)| (TreeHeader { header, nodes, truncated, _pad: 0 }, r))
}

/// Every check of a message on every service, and the refusal line a receiver logs.
fn returns<T: Validate + HasHeader>(m: &T, l: &Limits) -> Result<(), TestCaseError> {
    let _ = m.validate(l);
    for spec in names::ALL {
        if let Err(why) = m.validate_from(expected_senders(&spec), l) {
            let _ = refusal(&spec, m.header(), &why);
        }
    }
    Ok(())
}

fn returns_slice<H: ValidateSlice<E> + HasHeader, E>(m: &(H, Vec<E>), l: &Limits) -> Result<(), TestCaseError> {
    let _ = m.0.validate_slice(&m.1, l);
    for spec in names::ALL {
        if let Err(why) = m.0.validate_slice_from(expected_senders(&spec), &m.1, l) {
            let _ = refusal(&spec, m.0.header(), &why);
        }
    }
    Ok(())
}

#[test]
fn every_validator_returns_on_arbitrary_fields() {
    // Under the limits valid messages are built for (so that some get far), and any limits.
    let limits = prop_oneof![Just(L), any_limits()];
    check(CASES, (limits.clone(), any_command()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_actuation()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_plant_state()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_observation()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_report()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_cycle_record()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_summary()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_heartbeat()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_health()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_run_control()), |(l, m)| returns(&m, &l));
    check(CASES, (limits.clone(), any_target()), |(l, m)| returns_slice(&m, &l));
    check(CASES, (limits.clone(), any_plan_set()), |(l, m)| returns_slice(&m, &l));
    check(CASES, (limits.clone(), any_candidates()), |(l, m)| returns_slice(&m, &l));
    check(CASES, (limits, any_tree()), |(l, m)| returns_slice(&m, &l));
}

/// What a receiver reads out of a message before trusting it: a vector's numbers (a wild
/// dimension is clipped), a summary's detail text, the header's own check.
#[test]
fn the_readers_of_untrusted_fields_return_on_arbitrary_fields() {
    check(CASES, (any_vector(), 0..=12usize), |(v, dim)| {
        prop_assert!(v.as_slice().len() <= MAX_DIM);
        let _ = v.check(dim);
        Ok(())
    });
    check(CASES, any_summary(), |s| {
        prop_assert!(s.detail_text().len() <= 3 * 96, "lossy UTF-8 of 96 bytes");
        Ok(())
    });
    check(CASES, (any_header(), any_u64()), |(h, run)| {
        prop_assert_eq!(h.check(run).is_ok(), h.version == BUS_VERSION && h.run_id == run);
        prop_assert_eq!(sender_name(&h).is_empty(), false);
        Ok(())
    });
}

// ---- valid messages --------------------------------------------------------------------------

/// A stamp far from both ends of the clock, so that every window around it is representable.
fn stamp() -> impl Strategy<Value = u64> {
    (2 * MAX_LAG_NS)..(1u64 << 62)
}

fn header(sender: Module, cycles: std::ops::RangeInclusive<u64>) -> impl Strategy<Value = Header> {
    (cycles, stamp()).prop_map(move |(cycle, stamp_ns)| Header {
        version: BUS_VERSION,
        sender: sender as u32,
        run_id: RUN,
        cycle,
        stamp_ns,
    })
}

fn any_cycle() -> std::ops::RangeInclusive<u64> {
    0..=L.max_cycles + 1
}

fn good_vector(dim: usize) -> impl Strategy<Value = Vector> {
    prop::collection::vec(-50.0..50.0f64, dim).prop_map(|xs| Vector::from_slice(&xs))
}

/// `t` nanoseconds from `stamp` (negative: before it), saturating.
fn offset(stamp: u64, t: i64) -> u64 {
    stamp.saturating_add_signed(t)
}

/// A command as the synchroniser or MPPI sends it: lockstep (no times), or realtime (an
/// apply ends its interval at or before the next command's deadline; a hold has a deadline).
fn valid_command() -> impl Strategy<Value = Command> {
    let lag = -(MAX_LAG_NS as i64);
    let half_span = (MAX_SPAN_NS / 2) as i64;
    let times = (any::<bool>(), lag..half_span, 0..half_span);
    (header(Module::Synchroniser, any_cycle()), any::<bool>(), good_vector(L.nu), good_vector(L.nx), 1e-3..10.0, times)
        .prop_map(|(header, hold, control, expected, dt, (realtime, end, after))| {
            let mode = if hold { MODE_HOLD } else { MODE_APPLY };
            let end_ns = if realtime && !hold { offset(header.stamp_ns, end) } else { 0 };
            let next_deadline_ns = if realtime { offset(header.stamp_ns, end.saturating_add(after)) } else { 0 };
            let duration_s = if hold { 0.0 } else { dt };
            Command { header, mode, _pad: 0, control, expected, duration_s, next_deadline_ns, end_ns }
        })
}

/// An actuation as the executor sends it: applied, held (maybe without a control) or its
/// own safe hold; an end anywhere up to MAX_SPAN_NS after the stamp (0 on a safe hold).
fn valid_actuation() -> impl Strategy<Value = Actuation> {
    let modes = prop::sample::select(vec![MODE_APPLY, MODE_HOLD, MODE_SAFE_HOLD]);
    (header(Module::Executor, any_cycle()), modes, good_vector(L.nu), any::<bool>(), 1e-3..10.0, any::<u64>()).prop_map(
        |(header, mode, control, none, dt, end)| {
            let control = if mode != MODE_APPLY && none { Vector::default() } else { control };
            let duration_s = if mode == MODE_APPLY { dt } else { 0.0 };
            let end_ns = if mode == MODE_SAFE_HOLD { 0 } else { end % header.stamp_ns.saturating_add(MAX_SPAN_NS) };
            Actuation { header, mode, _pad: 0, control, duration_s, end_ns }
        },
    )
}

fn valid_plant_state() -> impl Strategy<Value = PlantState> {
    (header(Module::Bridge, any_cycle()), good_vector(L.nx)).prop_map(|(header, state)| PlantState { header, state })
}

fn valid_observation() -> impl Strategy<Value = Observation> {
    (header(Module::Executor, any_cycle()), any::<bool>(), good_vector(L.nx), any_vector(), any::<u64>()).prop_map(
        |(header, ok, good, sent, t)| {
            // A rejected state is whatever the bridge sent.
            let (status, state) = if ok { (OBS_OK, good) } else { (OBS_REJECTED, sent) };
            Observation { header, status, _pad: 0, state, bridge_stamp_ns: t, received_ns: t.rotate_left(3) }
        },
    )
}

/// A report: work from anyone (a replanner's with its kind, an executor's maybe a safe
/// hold), a decision from the synchroniser, a hop from its receiver, a refusal from anyone.
fn valid_report() -> impl Strategy<Value = Report> {
    let whats = [WHAT_WORK, WHAT_DECISION, 10, 11, 12, 13, 14, 15, 16, WHAT_REFUSED];
    (prop::sample::select(whats.to_vec()), 0..5usize, 0..5u32, any::<u32>(), any_cycle(), stamp(), any::<[u64; 4]>())
        .prop_map(|(what, who, replan, flags, cycle, stamp_ns, t)| {
            let receivers: &[Module] = match what {
                WHAT_DECISION => &[Module::Synchroniser],
                HOP_COMMAND | HOP_PLANT_STATE => &[Module::Executor],
                HOP_ACTUATION => &[Module::Bridge],
                HOP_OBSERVATION | HOP_PLAN_SET | HOP_CANDIDATES => &[Module::Synchroniser],
                HOP_TARGET => &[Module::Replanner, Module::Optimiser],
                _ => &MEMBERS,
            };
            let sender = receivers[who % receivers.len()];
            let replan = if what == WHAT_WORK && sender == Module::Replanner { replan } else { REPLAN_NONE };
            let flags = match what {
                WHAT_REFUSED => flags,
                _ if sender == Module::Executor => flags & FLAG_SAFE_HOLD,
                _ => 0,
            };
            let header = Header { version: BUS_VERSION, sender: sender as u32, run_id: RUN, cycle, stamp_ns };
            let unit = if what == WHAT_WORK && t[0].is_multiple_of(2) { UNIT_ITERATIONS } else { UNIT_NANOSECONDS };
            Report {
                header,
                unit,
                what,
                start_ns: t[1],
                end_ns: t[2],
                budget: t[3],
                done: t[0],
                flags,
                replan,
                ..Report::default()
            }
        })
}

fn valid_cycle_record() -> impl Strategy<Value = CycleRecord> {
    let sources: Vec<u32> = SOURCES.iter().map(|(s, _)| *s).collect();
    (
        header(Module::Synchroniser, 1..=L.max_cycles + 1),
        good_vector(L.nx),
        good_vector(L.nx),
        good_vector(L.nu),
        0..L.plans as u32,
        prop::sample::select(sources),
        0..16u32,
    )
        .prop_map(|(header, observed, nominal, control, plan, source, fallbacks)| CycleRecord {
            header,
            observed,
            nominal,
            control,
            plan,
            source,
            fallbacks,
            seq: header.cycle as u32,
            last_input_ns: header.stamp_ns,
            decided_ns: 0,
        })
}

fn valid_summary() -> impl Strategy<Value = RunSummary> {
    let counts = prop::array::uniform5(0..=L.max_cycles + 1);
    let figures = prop::array::uniform5(0.0..1e6f64);
    (header(Module::Synchroniser, any_cycle()), 0..=4u32, counts, figures, "[a-z ]{0,95}").prop_map(
        |(header, outcome, c, f, text)| {
            let mut s = RunSummary {
                header,
                outcome,
                records: c[0] as u32,
                cycles: c[0],
                offline_s: f[0],
                execution_s: f[1],
                blocking_replan_s: f[2],
                cost: f[3],
                mean_tracking_error: f[4],
                late_optimiser: c[1],
                late_replanner: c[2],
                restart_plans: c[3],
                safe_holds: c[4],
                detail: [0; 96],
            };
            s.set_detail(&text);
            s
        },
    )
}

fn valid_heartbeat() -> impl Strategy<Value = Heartbeat> {
    (0..5usize, any_cycle(), stamp(), 1..=PID_MAX).prop_map(|(who, cycle, stamp_ns, pid)| {
        let sender = MEMBERS[who] as u32;
        Heartbeat { header: Header { version: BUS_VERSION, sender, run_id: RUN, cycle, stamp_ns }, pid, _pad: 0 }
    })
}

fn valid_health() -> impl Strategy<Value = Health> {
    (header(Module::Supervisor, any_cycle()), 1..=5u32, 0..=1u32, any::<u32>())
        .prop_map(|(header, module, state, pid)| Health { header, module, state, pid, _pad: 0 })
}

fn valid_run_control() -> impl Strategy<Value = RunControl> {
    header(Module::Supervisor, any_cycle()).prop_map(|header| RunControl { header, kind: CONTROL_STOP, _pad: 0 })
}

fn good_edge() -> impl Strategy<Value = Edge> {
    (good_vector(L.nx), good_vector(L.nu)).prop_map(|(state, control)| Edge { state, control })
}

/// A target: re-root, restart or finish; lockstep (counts) or realtime (a deadline, which
/// may lie before the stamp: a target sent again); records past `children` are not read.
fn valid_target() -> impl Strategy<Value = (TargetHeader, Vec<Edge>)> {
    let kinds = prop::sample::select(vec![TARGET_REROOT, TARGET_RESTART, TARGET_FINISH]);
    let only = prop::sample::select(vec![0, Module::Replanner as u32, Module::Optimiser as u32]);
    let budgets = (any::<bool>(), 0..=L.max_iterations, 0..=L.max_steps, 1..u64::MAX);
    let states = (good_vector(L.nx), good_vector(L.nx), prop_oneof![Just(Vector::default()), good_vector(L.nx)]);
    let edges = prop::collection::vec(good_edge(), 0..=L.max_children);
    (header(Module::Synchroniser, any_cycle()), kinds, only, budgets, states, edges, any::<[u64; 3]>()).prop_map(
        |(header, kind, only, (realtime, iterations, steps, deadline), (root, predicted, goal), edges, r)| {
            let realtime = realtime && kind != TARGET_FINISH;
            let deadline_ns = if realtime { deadline % header.stamp_ns.saturating_add(MAX_SPAN_NS) + 1 } else { 0 };
            let children = (r[0] % (edges.len() as u64 + 1)) as u32;
            let h = TargetHeader {
                header,
                kind,
                children,
                only,
                _pad: 0,
                root,
                predicted,
                planner_iterations: if realtime { 0 } else { iterations },
                optimiser_steps: if realtime { 0 } else { steps },
                deadline_ns,
                goal,
                epoch: r[1],
                node: r[2],
            };
            (h, edges)
        },
    )
}

/// One plan of a plan set: its path states (controls on all but maybe the last) and the
/// children of its next state.
fn valid_plan(plan: u32) -> impl Strategy<Value = Vec<PlanEntry>> {
    let path = prop::collection::vec((good_vector(L.nx), good_vector(L.nu), any::<u64>()), 1..=L.max_path);
    let children = prop::collection::vec((good_vector(L.nx), good_vector(L.nu), any::<u64>()), 0..=L.max_children);
    (path, children, 0.0..1e3f64, any::<bool>()).prop_map(move |(path, children, cost, last_none)| {
        let n = path.len();
        let mut out: Vec<PlanEntry> = path
            .into_iter()
            .enumerate()
            .map(|(i, (state, control, node))| {
                let control = if i + 1 == n && last_none { Vector::default() } else { control };
                PlanEntry { plan, role: ROLE_PATH, cost, state, control, node }
            })
            .collect();
        out.extend(children.into_iter().map(|(state, control, node)| PlanEntry {
            plan,
            role: ROLE_NEXT_CHILD,
            cost,
            state,
            control,
            node,
        }));
        out
    })
}

fn valid_plan_set() -> impl Strategy<Value = (PlanSetHeader, Vec<PlanEntry>)> {
    let plans = (0..=L.plans as u32).prop_flat_map(|n| {
        (0..n).map(valid_plan).collect::<Vec<_>>().prop_map(|ps| ps.into_iter().flatten().collect::<Vec<_>>())
    });
    (header(Module::Replanner, any_cycle()), plans, good_vector(L.nx), 0..=1u32, any::<[u64; 6]>()).prop_map(
        |(header, entries, root, fresh, t)| {
            let plans = entries.iter().map(|e| e.plan + 1).max().unwrap_or(0);
            let h = PlanSetHeader {
                header,
                plans,
                fresh,
                root,
                iterations: t[0],
                tree_nodes: t[1],
                target_received_ns: t[2],
                work_start_ns: t[3],
                epoch: t[4],
                root_node: t[5],
            };
            (h, entries)
        },
    )
}

fn valid_candidates() -> impl Strategy<Value = (CandidateHeader, Vec<Candidate>)> {
    let shape = (0..=L.samples as u32, 0..=L.max_children as u32);
    (header(Module::Optimiser, any_cycle()), shape, 0..=L.max_steps).prop_flat_map(|(header, (s, c), steps)| {
        let record = (
            0..s.max(1),
            0..c.max(1),
            good_vector(L.nx),
            good_vector(L.nu),
            prop_oneof![0.0..5.0f64, Just(f64::INFINITY)],
        )
            .prop_map(|(sample, child, start, control, end_error)| Candidate {
                sample,
                child,
                start,
                control,
                end_error,
            });
        let n = if s == 0 || c == 0 { 0 } else { (s * c) as usize };
        prop::collection::vec(record, 0..=n).prop_map(move |records| {
            (
                CandidateHeader { header, samples: s, children: c, steps, target_received_ns: 0, work_start_ns: 0 },
                records,
            )
        })
    })
}

fn valid_tree() -> impl Strategy<Value = (TreeHeader, Vec<TreeSegment>)> {
    let point = || prop::array::uniform3(-1e3..1e3f64);
    let segment = (point(), point()).prop_map(|(from, to)| TreeSegment { from, to });
    (header(Module::Replanner, any_cycle()), prop::collection::vec(segment, 0..=L.max_tree_edges), 0..1000u64, 0..=1u32)
        .prop_map(|(header, r, more, truncated)| {
            let nodes = if r.is_empty() { more } else { r.len() as u64 + 1 + more };
            (TreeHeader { header, nodes, truncated, _pad: 0 }, r)
        })
}

/// The same bits (NaN included, which `==` would not call equal).
fn same<T: Debug>(a: &T, b: &T) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn fixed_round_trip<T, S>(bus: &Bus, spec: &names::ServiceSpec, strategy: S)
where
    T: Validate + HasHeader + Debug + Copy + aura_bus::iceoryx2::prelude::ZeroCopySend + 'static,
    S: Strategy<Value = T>,
{
    let rx = bus.inbox::<T>(spec).unwrap();
    let tx = bus.outbox::<T>(spec).unwrap();
    let senders = expected_senders(spec);
    check(CASES, strategy, |m| {
        prop_assert_eq!(m.validate_from(senders, &L), Ok(()), "built valid: {:?}", m);
        tx.send(m).unwrap();
        let got = rx.receive().unwrap().expect("the message");
        prop_assert!(same(&got, &m), "{:?} came back as {:?}", m, got);
        prop_assert_eq!(got.validate_from(senders, &L), Ok(()));
        Ok(())
    });
}

fn slice_round_trip<H, E, S>(bus: &Bus, spec: &names::ServiceSpec, max_len: usize, strategy: S)
where
    H: ValidateSlice<E> + HasHeader + Debug + Copy + Default + aura_bus::iceoryx2::prelude::ZeroCopySend + 'static,
    E: Debug + Copy + aura_bus::iceoryx2::prelude::ZeroCopySend + 'static,
    S: Strategy<Value = (H, Vec<E>)>,
{
    let rx = bus.slice_inbox::<H, E>(spec).unwrap();
    let tx = bus.slice_outbox::<H, E>(spec, max_len).unwrap();
    let senders = expected_senders(spec);
    check(CASES, strategy, |(h, r)| {
        prop_assert_eq!(h.validate_slice_from(senders, &r, &L), Ok(()), "built valid: {:?} {:?}", h, r);
        prop_assert_eq!(tx.send(h, &r).unwrap(), r.len());
        let got = rx.receive().unwrap().expect("the message");
        prop_assert!(same(got.user_header(), &h) && same(&got.payload(), &r.as_slice()));
        prop_assert_eq!(got.user_header().validate_slice_from(senders, got.payload(), &L), Ok(()));
        Ok(())
    });
}

#[test]
fn valid_messages_stay_valid_through_the_bus() {
    let g = Group::for_run((std::process::id() as u64) << 16 | 0xB05);
    g.create_root().unwrap();
    {
        let bus = Bus::join(&g, Module::Executor, RUN).unwrap();
        fixed_round_trip(&bus, &names::COMMAND, valid_command());
        fixed_round_trip(&bus, &names::ACTUATION, valid_actuation());
        fixed_round_trip(&bus, &names::PLANT_STATE, valid_plant_state());
        fixed_round_trip(&bus, &names::OBSERVATION, valid_observation());
        fixed_round_trip(&bus, &names::REPORT, valid_report());
        fixed_round_trip(&bus, &names::CYCLE_RECORD, valid_cycle_record());
        fixed_round_trip(&bus, &names::SUMMARY, valid_summary());
        fixed_round_trip(&bus, &names::HEARTBEAT, valid_heartbeat());
        fixed_round_trip(&bus, &names::HEALTH, valid_health());
        fixed_round_trip(&bus, &names::RUN_CONTROL, valid_run_control());
        slice_round_trip(&bus, &names::TARGET, L.max_children, valid_target());
        slice_round_trip(&bus, &names::PLAN_SET, L.plans * (L.max_path + L.max_children), valid_plan_set());
        slice_round_trip(&bus, &names::CANDIDATES, L.samples * L.max_children, valid_candidates());
        slice_round_trip(&bus, &names::TREE, L.max_tree_edges, valid_tree());
    }
    g.remove_leftovers();
}

// ---- one field spoiled -------------------------------------------------------------------------

/// Spoils one field of a message beyond its rule (`r`: a random number to pick the bad
/// value with) and returns what the reason must name, or `None` where the message has no
/// such field to spoil (an empty slice, a finish target's root).
type Spoil<M> = fn(&mut M, u64) -> Option<String>;

fn spoiled<M: Clone + Debug>(
    strategy: impl Strategy<Value = M>,
    spoils: &[Spoil<M>],
    refusal: impl Fn(&M) -> Result<(), String>,
) {
    check(CASES * 2, (strategy, 0..spoils.len(), any::<u64>()), |(m, i, r)| {
        let mut bad = m.clone();
        let Some(needle) = spoils[i](&mut bad, r) else { return Ok(()) };
        match refusal(&bad) {
            Ok(()) => Err(TestCaseError::fail(format!("spoiled `{needle}` but accepted: {bad:?}"))),
            Err(why) if why.contains(&needle) => Ok(()),
            Err(why) => Err(TestCaseError::fail(format!("spoiled `{needle}`, refused for `{why}`"))),
        }
    });
}

fn spoiled_fixed<T: Validate + HasHeader + Clone + Debug>(
    spec: &names::ServiceSpec,
    strategy: impl Strategy<Value = T>,
    spoils: &[Spoil<T>],
) {
    spoiled(strategy, spoils, |m| m.validate_from(expected_senders(spec), &L));
}

fn spoiled_slice<H: ValidateSlice<E> + HasHeader + Clone + Debug, E: Clone + Debug>(
    spec: &names::ServiceSpec,
    strategy: impl Strategy<Value = (H, Vec<E>)>,
    spoils: &[Spoil<(H, Vec<E>)>],
) {
    spoiled(strategy, spoils, |(h, r)| h.validate_slice_from(expected_senders(spec), r, &L));
}

/// A cycle beyond the run's last one + 1.
fn bad_cycle(h: &mut Header, r: u64) -> Option<String> {
    h.cycle = L.max_cycles + 2 + r % (u64::MAX - L.max_cycles - 2);
    Some(format!("header.cycle = {}", h.cycle))
}

/// A sender the service's messages never come from (or no module at all).
fn bad_sender(h: &mut Header, spec: &names::ServiceSpec, r: u64) -> Option<String> {
    let expected = expected_senders(spec);
    let others: Vec<u32> = (0..8).filter(|m| !expected.iter().any(|e| *e as u32 == *m)).collect();
    h.sender = if r.is_multiple_of(4) { 6 + (r >> 2) as u32 } else { others[(r >> 2) as usize % others.len()] };
    Some(format!("header.sender = {}", h.sender))
}

/// A vector with the wrong dimension or a number that is not finite.
fn bad_vector(v: &mut Vector, field: &str, dim: usize, r: u64) -> Option<String> {
    match r % 3 {
        0 if dim > 0 => {
            v.v[(r >> 2) as usize % dim] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(r >> 8) as usize % 3]
        }
        1 => v.dim = dim as u32 + 1 + (r >> 2) as u32 % 1000,
        _ => v.dim = if dim == 0 { 1 } else { (r >> 2) as u32 % dim as u32 },
    }
    Some(format!("{field}: "))
}

/// A code outside `known`.
fn unknown(field: &str, value: &mut u32, known: &[u32], r: u64) -> Option<String> {
    let mut v = r as u32;
    while known.contains(&v) {
        v = v.wrapping_add(7);
    }
    *value = v;
    Some(format!("{field} = {v}"))
}

/// A time beyond MAX_SPAN_NS after `stamp`, or (`lag`) more than MAX_LAG_NS before it.
fn bad_time(field: &str, t: &mut u64, stamp: u64, lag: bool, r: u64) -> Option<String> {
    *t = if lag && r.is_multiple_of(2) {
        (stamp - MAX_LAG_NS - 1).saturating_sub(r >> 1 & 0xFFFF_FFFF).max(1)
    } else {
        stamp + MAX_SPAN_NS + 1 + (r >> 1) % (u64::MAX - stamp - MAX_SPAN_NS - 1)
    };
    Some(format!("{field} = {t}"))
}

fn bad_duration(field: &str, x: &mut f64, r: u64) -> Option<String> {
    *x = [f64::NAN, -1.0, MAX_DURATION_S * 2.0, f64::INFINITY, -1e-9][r as usize % 5];
    Some(format!("{field} = "))
}

#[test]
fn a_command_with_one_field_spoiled_is_refused_naming_it() {
    spoiled_fixed(
        &names::COMMAND,
        valid_command(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::COMMAND, r),
            |m, r| unknown("mode", &mut m.mode, &[MODE_APPLY, MODE_HOLD], r),
            |m, r| bad_vector(&mut m.control, "control", L.nu, r),
            |m, r| bad_vector(&mut m.expected, "expected", L.nx, r),
            |m, r| {
                bad_duration("duration_s", &mut m.duration_s, r).filter(|_| m.duration_s != 0.0 || m.mode != MODE_HOLD)
            },
            |m, r| bad_time("next_deadline_ns", &mut m.next_deadline_ns, m.header.stamp_ns, true, r),
            |m, r| bad_time("end_ns", &mut m.end_ns, m.header.stamp_ns, true, r),
            // An interval end after the next deadline.
            |m, r| {
                (m.end_ns != 0 && m.next_deadline_ns < m.header.stamp_ns + MAX_SPAN_NS).then(|| {
                    m.end_ns = m.next_deadline_ns + 1 + r % (m.header.stamp_ns + MAX_SPAN_NS - m.next_deadline_ns);
                    format!("end_ns = {}: after next_deadline_ns", m.end_ns)
                })
            },
            // An interval end on a hold, or without a deadline.
            |m, _| {
                (m.mode == MODE_HOLD && m.next_deadline_ns != 0).then(|| {
                    m.end_ns = m.next_deadline_ns;
                    format!("end_ns = {} on a hold", m.end_ns)
                })
            },
            |m, _| {
                (m.end_ns != 0).then(|| {
                    m.next_deadline_ns = 0;
                    format!("end_ns = {} without next_deadline_ns", m.end_ns)
                })
            },
        ],
    );
}

#[test]
fn an_actuation_with_one_field_spoiled_is_refused_naming_it() {
    spoiled_fixed(
        &names::ACTUATION,
        valid_actuation(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::ACTUATION, r),
            |m, r| unknown("mode", &mut m.mode, &[MODE_APPLY, MODE_HOLD, MODE_SAFE_HOLD], r),
            |m, r| (m.mode == MODE_APPLY).then(|| bad_vector(&mut m.control, "control", L.nu, r)).flatten(),
            |m, r| (m.mode == MODE_APPLY).then(|| bad_duration("duration_s", &mut m.duration_s, r)).flatten(),
            |m, r| bad_time("end_ns", &mut m.end_ns, m.header.stamp_ns, false, r),
            |m, r| {
                (m.mode == MODE_SAFE_HOLD).then(|| {
                    m.end_ns = 1 + r % m.header.stamp_ns;
                    format!("end_ns = {} on a safe hold", m.end_ns)
                })
            },
        ],
    );
}

#[test]
fn plant_states_observations_and_records_with_one_field_spoiled_are_refused_naming_it() {
    spoiled_fixed(
        &names::PLANT_STATE,
        valid_plant_state(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::PLANT_STATE, r),
            |m, r| bad_vector(&mut m.state, "state", L.nx, r),
        ],
    );
    spoiled_fixed(
        &names::OBSERVATION,
        valid_observation(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::OBSERVATION, r),
            |m, r| unknown("status", &mut m.status, &[OBS_OK, OBS_REJECTED], r),
            |m, r| (m.status == OBS_OK).then(|| bad_vector(&mut m.state, "state", L.nx, r)).flatten(),
        ],
    );
    spoiled_fixed(
        &names::CYCLE_RECORD,
        valid_cycle_record(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, _| {
                m.header.cycle = 0;
                Some("header.cycle = 0".into())
            },
            |m, r| bad_sender(&mut m.header, &names::CYCLE_RECORD, r),
            |m, r| bad_vector(&mut m.observed, "observed", L.nx, r),
            |m, r| bad_vector(&mut m.nominal, "nominal", L.nx, r),
            |m, r| bad_vector(&mut m.control, "control", L.nu, r),
            |m, r| {
                m.plan = L.plans as u32 + (r as u32 % 1000);
                Some(format!("plan = {}", m.plan))
            },
            |m, r| unknown("source", &mut m.source, &SOURCES.map(|(s, _)| s), r),
            |m, r| {
                m.fallbacks |= 16 << (r % 28);
                Some(format!("fallbacks = {:#x}", m.fallbacks))
            },
        ],
    );
}

#[test]
fn reports_summaries_and_supervisor_messages_with_one_field_spoiled_are_refused_naming_it() {
    spoiled_fixed(
        &names::REPORT,
        valid_report(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| {
                m.header.sender = [Module::Supervisor as u32, 6, u32::MAX][r as usize % 3];
                Some(format!("header.sender = {}", m.header.sender))
            },
            |m, r| unknown("unit", &mut m.unit, &[UNIT_ITERATIONS, UNIT_NANOSECONDS], r),
            |m, r| unknown("what", &mut m.what, &[0, 1, 10, 11, 12, 13, 14, 15, 16, WHAT_REFUSED], r),
            |m, r| unknown("replan", &mut m.replan, &[0, 1, 2, 3, 4], r),
            |m, r| {
                (m.what != WHAT_REFUSED).then(|| {
                    m.flags |= 2 << (r % 30);
                    format!("flags = {:#x}", m.flags)
                })
            },
        ],
    );
    spoiled_fixed(
        &names::SUMMARY,
        valid_summary(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::SUMMARY, r),
            |m, r| unknown("outcome", &mut m.outcome, &[0, 1, 2, 3, 4], r),
            |m, r| {
                let big = L.max_cycles + 2 + r % 1_000_000;
                let (field, n) = match r % 5 {
                    0 => ("cycles", &mut m.cycles),
                    1 => ("late_optimiser", &mut m.late_optimiser),
                    2 => ("late_replanner", &mut m.late_replanner),
                    3 => ("restart_plans", &mut m.restart_plans),
                    _ => ("safe_holds", &mut m.safe_holds),
                };
                *n = big;
                Some(format!("{field} = {big}"))
            },
            |m, r| {
                let bad = [f64::NAN, f64::INFINITY, -1.0][r as usize % 3];
                let (field, x) = match (r >> 2) % 5 {
                    0 => ("offline_s", &mut m.offline_s),
                    1 => ("execution_s", &mut m.execution_s),
                    2 => ("blocking_replan_s", &mut m.blocking_replan_s),
                    3 => ("cost", &mut m.cost),
                    _ => ("mean_tracking_error", &mut m.mean_tracking_error),
                };
                *x = bad;
                Some(format!("{field} = "))
            },
            |m, r| {
                m.detail = [b'a' + (r % 26) as u8; 96];
                Some("detail: ".into())
            },
        ],
    );
    spoiled_fixed(
        &names::HEARTBEAT,
        valid_heartbeat(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| {
                m.pid = if r.is_multiple_of(2) { 0 } else { PID_MAX + 1 + (r >> 1) as u32 % 1000 };
                Some(format!("pid = {}", m.pid))
            },
        ],
    );
    spoiled_fixed(
        &names::HEALTH,
        valid_health(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::HEALTH, r),
            |m, r| unknown("module", &mut m.module, &[1, 2, 3, 4, 5], r),
            |m, r| unknown("state", &mut m.state, &[HEALTH_UP, HEALTH_DOWN], r),
        ],
    );
    spoiled_fixed(
        &names::RUN_CONTROL,
        valid_run_control(),
        &[
            |m, r| bad_cycle(&mut m.header, r),
            |m, r| bad_sender(&mut m.header, &names::RUN_CONTROL, r),
            |m, r| unknown("kind", &mut m.kind, &[CONTROL_STOP], r),
        ],
    );
}

#[test]
fn a_target_with_one_field_spoiled_is_refused_naming_it() {
    spoiled_slice(
        &names::TARGET,
        valid_target(),
        &[
            |(h, _), r| bad_cycle(&mut h.header, r),
            |(h, _), r| bad_sender(&mut h.header, &names::TARGET, r),
            |(h, _), r| unknown("kind", &mut h.kind, &[TARGET_REROOT, TARGET_RESTART, TARGET_FINISH], r),
            |(h, _), r| unknown("only", &mut h.only, &[0, 3, 4], r),
            |(h, e), r| {
                h.children = e.len() as u32 + 1 + r as u32 % 1000;
                Some(format!("children = {}", h.children))
            },
            |(h, e), r| {
                let g = Edge { state: Vector::from_slice(&[1.0; 3]), control: Vector::from_slice(&[0.0; 2]) };
                e.resize(L.max_children + 1 + r as usize % 4, g);
                h.children = e.len() as u32;
                Some(format!("records = {}", e.len()))
            },
            |(h, _), r| {
                (h.deadline_ns == 0).then(|| {
                    h.planner_iterations = L.max_iterations + 1 + r % 1_000_000;
                    format!("planner_iterations = {}", h.planner_iterations)
                })
            },
            |(h, _), r| {
                (h.deadline_ns == 0).then(|| {
                    h.optimiser_steps = L.max_steps + 1 + r % 1_000_000;
                    format!("optimiser_steps = {}", h.optimiser_steps)
                })
            },
            |(h, _), r| (h.kind != TARGET_FINISH).then(|| bad_vector(&mut h.root, "root", L.nx, r)).flatten(),
            |(h, _), r| (h.kind != TARGET_FINISH).then(|| bad_vector(&mut h.predicted, "predicted", L.nx, r)).flatten(),
            |(h, _), r| {
                (h.kind != TARGET_FINISH).then(|| {
                    h.goal.dim = [L.nx as u32 + 1, 1, u32::MAX][r as usize % 3];
                    "goal: ".to_string()
                })
            },
            |(h, _), r| bad_time("deadline_ns", &mut h.deadline_ns, h.header.stamp_ns, false, r),
            // A realtime target with a count budget too, or a finish with a deadline.
            |(h, _), r| {
                (h.deadline_ns != 0).then(|| {
                    h.planner_iterations = 1 + r % L.max_iterations;
                    format!("planner_iterations = {}", h.planner_iterations)
                })
            },
            |(h, e), _| {
                (h.deadline_ns != 0).then(|| {
                    (h.kind, h.children) = (TARGET_FINISH, 0);
                    e.clear();
                    format!("deadline_ns = {} on a finish target", h.deadline_ns)
                })
            },
            |(h, e), r| {
                (h.children > 0).then(|| {
                    let i = r as usize % h.children as usize;
                    if r.is_multiple_of(2) {
                        bad_vector(&mut e[i].state, &format!("records[{i}].state"), L.nx, r >> 1)
                    } else {
                        bad_vector(&mut e[i].control, &format!("records[{i}].control"), L.nu, r >> 1)
                    }
                })?
            },
        ],
    );
}

#[test]
fn a_plan_set_with_one_field_spoiled_is_refused_naming_it() {
    spoiled_slice(
        &names::PLAN_SET,
        valid_plan_set(),
        &[
            |(h, _), r| bad_cycle(&mut h.header, r),
            |(h, _), r| bad_sender(&mut h.header, &names::PLAN_SET, r),
            |(h, _), r| {
                h.plans = L.plans as u32 + 1 + r as u32 % 1000;
                Some(format!("plans = {}", h.plans))
            },
            |(h, _), r| unknown("fresh", &mut h.fresh, &[0, 1], r),
            |(h, _), r| bad_vector(&mut h.root, "root", L.nx, r),
            |(h, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].plan = h.plans + (r >> 8) as u32 % 1000;
                Some(format!("records[{i}].plan = {}", e[i].plan))
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                unknown(&format!("records[{i}].role"), &mut e[i].role, &[ROLE_PATH, ROLE_NEXT_CHILD], r >> 8)
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].cost = [f64::NAN, f64::INFINITY, -1.0, f64::NEG_INFINITY][(r >> 8) as usize % 4];
                Some(format!("records[{i}].cost = "))
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                bad_vector(&mut e[i].state, &format!("records[{i}].state"), L.nx, r >> 8)
            },
            // A control that is not nu finite numbers (a path's last state may carry none).
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].control = Vector::from_slice(&[f64::NAN; 2]);
                Some(format!("records[{i}].control: "))
            },
        ],
    );
}

#[test]
fn candidates_and_trees_with_one_field_spoiled_are_refused_naming_it() {
    spoiled_slice(
        &names::CANDIDATES,
        valid_candidates(),
        &[
            |(h, _), r| bad_cycle(&mut h.header, r),
            |(h, _), r| bad_sender(&mut h.header, &names::CANDIDATES, r),
            |(h, _), r| {
                h.samples = L.samples as u32 + 1 + r as u32 % 1000;
                Some(format!("samples = {}", h.samples))
            },
            |(h, _), r| {
                h.children = L.max_children as u32 + 1 + r as u32 % 1000;
                Some(format!("children = {}", h.children))
            },
            |(h, _), r| {
                h.steps = L.max_steps + 1 + r % 1000;
                Some(format!("steps = {}", h.steps))
            },
            |(h, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].sample = h.samples + (r >> 8) as u32 % 1000;
                Some(format!("records[{i}].sample = {}", e[i].sample))
            },
            |(h, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].child = h.children + (r >> 8) as u32 % 1000;
                Some(format!("records[{i}].child = {}", e[i].child))
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                bad_vector(&mut e[i].start, &format!("records[{i}].start"), L.nx, r >> 8)
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                bad_vector(&mut e[i].control, &format!("records[{i}].control"), L.nu, r >> 8)
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                e[i].end_error = [f64::NAN, -1.0, f64::NEG_INFINITY][(r >> 8) as usize % 3];
                Some(format!("records[{i}].end_error = "))
            },
        ],
    );
    spoiled_slice(
        &names::TREE,
        valid_tree(),
        &[
            |(h, _), r| bad_cycle(&mut h.header, r),
            |(h, _), r| bad_sender(&mut h.header, &names::TREE, r),
            |(h, _), r| unknown("truncated", &mut h.truncated, &[0, 1], r),
            |(h, e), r| {
                (!e.is_empty()).then(|| {
                    h.nodes = r % (e.len() as u64 + 1);
                    format!("nodes = {}", h.nodes)
                })
            },
            |(h, e), r| {
                h.nodes = u64::MAX;
                e.resize(L.max_tree_edges + 1 + r as usize % 4, TreeSegment { from: [0.0; 3], to: [1.0; 3] });
                Some(format!("records = {}", e.len()))
            },
            |(_, e), r| {
                let i = (!e.is_empty()).then(|| r as usize % e.len())?;
                let j = (r >> 8) as usize % 3;
                let end = if r >> 16 & 1 == 0 { &mut e[i].from } else { &mut e[i].to };
                end[j] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(r >> 20) as usize % 3];
                Some(format!("records[{i}].{}[{j}]", if r >> 16 & 1 == 0 { "from" } else { "to" }))
            },
        ],
    );
}
