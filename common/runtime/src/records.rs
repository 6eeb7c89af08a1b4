//! The cycle records' way to the supervisor, with nothing lost to a slow one. Each record
//! is numbered (`seq` 1, 2, …) and kept until the supervisor acknowledges it
//! ([`RecordAck`]). In lockstep the group waits while [`WINDOW`] records are
//! unacknowledged (back-pressure: the supervisor's inboxes never overflow); in realtime the
//! cycle never waits, and a record the supervisor reports lost (below the highest it has
//! seen) is sent again. The run's summary goes out only once every record is acknowledged,
//! so the records on disk are complete when the supervisor hears the end.
use crate::error::Result;
use crate::service::Ctx;
use aura_bus::*;
use std::cell::RefCell;
use std::collections::VecDeque;

/// Unacknowledged records a lockstep group runs ahead of its supervisor. The reports of
/// that many cycles (a dozen each) fit the supervisor's report inbox too.
pub const WINDOW: usize = 64;
/// A record sent again is sent at most this often (wall time).
const RESEND_NS: u64 = 250_000_000;
/// Records kept for a supervisor that does not answer at all (realtime); beyond it the
/// oldest are given up, and the supervisor reports them missing.
const KEEP: usize = 1 << 16;

#[derive(Debug, Default)]
struct Books {
    /// The last `seq` given out.
    sent: u32,
    /// Sent, not yet acknowledged, with the time each was last sent.
    pending: VecDeque<(CycleRecord, u64)>,
    /// The supervisor's last word.
    through: u64,
    highest: u64,
    /// The summary, held until every record is acknowledged.
    summary: Option<RunSummary>,
    summary_sent: bool,
    resent: u64,
    given_up: u64,
    /// Lockstep: since when the group waits for room.
    held_since: Option<u64>,
}

impl Books {
    /// Numbers `r`, keeps it; the record to publish.
    fn number(&mut self, mut r: CycleRecord, now: u64) -> CycleRecord {
        self.sent = self.sent.saturating_add(1);
        r.seq = self.sent;
        if self.pending.len() >= KEEP {
            self.pending.pop_front();
            self.given_up += 1;
        }
        self.pending.push_back((r, now));
        r
    }

    fn acknowledge(&mut self, ack: &RecordAck) {
        self.through = self.through.max(ack.through);
        self.highest = self.highest.max(ack.highest);
        while self.pending.front().is_some_and(|(r, _)| u64::from(r.seq) <= self.through) {
            self.pending.pop_front();
        }
    }

    /// The records to send again now: those the supervisor has passed by (lost on the
    /// way), and once the run is over, every unacknowledged one; each at most every
    /// [`RESEND_NS`], at most [`WINDOW`] at a time.
    fn due(&mut self, now: u64) -> Vec<CycleRecord> {
        let ending = self.summary.is_some();
        let mut out = Vec::new();
        for (r, at) in self.pending.iter_mut() {
            if out.len() >= WINDOW {
                break;
            }
            let lost = u64::from(r.seq) <= self.highest;
            if (lost || ending) && now.saturating_sub(*at) >= RESEND_NS {
                *at = now;
                out.push(*r);
            }
        }
        self.resent += out.len() as u64;
        out
    }
}

/// The synchroniser's (or MPPI's) record and summary outboxes, and the supervisor's receipts.
pub struct RecordLink {
    records: Outbox<CycleRecord>,
    summary: Outbox<RunSummary>,
    acks: Inbox<RecordAck>,
    books: RefCell<Books>,
}

impl std::fmt::Debug for RecordLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordLink").field("books", &self.books).finish_non_exhaustive()
    }
}

impl RecordLink {
    pub fn open(ctx: &Ctx) -> Result<RecordLink> {
        Ok(RecordLink {
            records: ctx.bus.outbox(&names::CYCLE_RECORD)?,
            summary: ctx.bus.outbox(&names::SUMMARY)?,
            acks: ctx.bus.inbox(&names::RECORD_ACK)?,
            books: RefCell::default(),
        })
    }

    /// Wakes the module when the supervisor acknowledges.
    pub fn listener(&self) -> &aura_bus::iceoryx2::port::listener::Listener<aura_bus::iceoryx2::prelude::ipc::Service> {
        self.acks.listener()
    }

    /// Numbers and sends a cycle record.
    pub fn send(&self, r: CycleRecord) -> Result<()> {
        let r = self.books.borrow_mut().number(r, monotonic_ns());
        Ok(self.records.send(r)?)
    }

    /// Holds the run's summary until every record is acknowledged (see [`RecordLink::pump`]).
    pub fn finish(&self, mut s: RunSummary) {
        let mut b = self.books.borrow_mut();
        s.records = b.sent;
        b.summary = Some(s);
    }

    /// Whether a lockstep group may conclude `cycle` and start the next: fewer than
    /// [`WINDOW`] records wait for the supervisor. The start of a wait is logged once.
    pub fn has_room(&self, cycle: u64) -> bool {
        let mut b = self.books.borrow_mut();
        if b.pending.len() < WINDOW {
            return true;
        }
        if b.held_since.is_none() {
            tracing::warn!(cycle, "the supervisor is behind on the records: waiting");
            b.held_since = Some(monotonic_ns());
        }
        false
    }

    /// How long the group waited for room since the last call (0 if it did not): time
    /// that is not the run's, so its wall limit starts that much later.
    pub fn take_wait_ns(&self, cycle: u64) -> u64 {
        let Some(t) = self.books.borrow_mut().held_since.take() else { return 0 };
        let waited = monotonic_ns().saturating_sub(t);
        tracing::info!(cycle, waited_s = waited as f64 * 1e-9, "the records are taken: going on");
        waited
    }

    /// Takes the supervisor's receipts, sends again what is due and, once nothing is
    /// pending, the held summary. Returns when to be called again (0: only on a receipt).
    pub fn pump(&self, ctx: &Ctx) -> Result<u64> {
        self.acks.take_events();
        while let Some(a) = self.acks.receive()? {
            if ctx.admit_valid("a record receipt", &a.header, &[Module::Supervisor], &a) {
                self.books.borrow_mut().acknowledge(&a);
            }
        }
        let now = monotonic_ns();
        let again = self.books.borrow_mut().due(now);
        for r in again {
            self.records.send(r)?;
        }
        let mut b = self.books.borrow_mut();
        if b.pending.is_empty() {
            if let Some(s) = b.summary.filter(|_| !b.summary_sent) {
                if b.resent > 0 || b.given_up > 0 {
                    tracing::warn!(resent = b.resent, given_up = b.given_up, "cycle records sent again");
                }
                self.summary.send(s)?;
                b.summary_sent = true;
            }
            return Ok(0);
        }
        Ok(now + RESEND_NS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(cycle: u64) -> CycleRecord {
        CycleRecord {
            header: Header::now(Module::Synchroniser, 1, cycle),
            observed: Vector::default(),
            nominal: Vector::default(),
            control: Vector::default(),
            plan: 0,
            source: SOURCE_PLANNER,
            fallbacks: 0,
            seq: 0,
            last_input_ns: 0,
            decided_ns: 0,
        }
    }

    fn ack(through: u64, highest: u64) -> RecordAck {
        RecordAck { header: Header::now(Module::Supervisor, 1, 0), through, highest }
    }

    #[test]
    fn records_are_numbered_from_one_and_kept_until_acknowledged() {
        let mut b = Books::default();
        let seqs: Vec<u32> = (1..=5).map(|k| b.number(record(k), 0).seq).collect();
        assert_eq!(seqs, [1, 2, 3, 4, 5]);
        b.acknowledge(&ack(3, 3));
        assert_eq!(b.pending.iter().map(|(r, _)| r.seq).collect::<Vec<_>>(), [4, 5]);
        // A stale receipt takes nothing back.
        b.acknowledge(&ack(1, 1));
        assert_eq!(b.pending.len(), 2);
    }

    #[test]
    fn only_records_the_supervisor_passed_by_are_sent_again_while_running() {
        let mut b = Books::default();
        for k in 1..=6 {
            b.number(record(k), 0);
        }
        // Records 3 and 4 lost: the supervisor has 1, 2 and then 5.
        b.acknowledge(&ack(2, 5));
        let now = RESEND_NS;
        let again: Vec<u32> = b.due(now).iter().map(|r| r.seq).collect();
        assert_eq!(again, [3, 4, 5], "5 is on disk but unacknowledged: cheap to send again, never missed");
        assert!(b.due(now + 1).is_empty(), "not again before the resend period");
        // Record 6 is in flight, not lost, until the run is over.
        b.summary = Some(blank_summary());
        let end: Vec<u32> = b.due(2 * now).iter().map(|r| r.seq).collect();
        assert_eq!(end, [3, 4, 5, 6]);
        assert_eq!(b.resent, 7);
    }

    #[test]
    fn a_supervisor_that_never_answers_costs_bounded_memory() {
        let mut b = Books::default();
        for k in 1..=(KEEP as u64 + 10) {
            b.number(record(k), 0);
        }
        assert_eq!(b.pending.len(), KEEP);
        assert_eq!(b.given_up, 10);
        assert_eq!(b.pending.front().map(|(r, _)| r.seq), Some(11));
    }

    fn blank_summary() -> RunSummary {
        RunSummary {
            header: Header::now(Module::Synchroniser, 1, 0),
            outcome: OUTCOME_GOAL,
            records: 0,
            cycles: 0,
            offline_s: 0.0,
            execution_s: 0.0,
            blocking_replan_s: 0.0,
            cost: 0.0,
            mean_tracking_error: 0.0,
            late_optimiser: 0,
            late_replanner: 0,
            restart_plans: 0,
            safe_holds: 0,
            detail: [0; 96],
        }
    }
}
