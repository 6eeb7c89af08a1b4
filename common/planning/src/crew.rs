//! Parallel batches proposed by a crew of rayon pool threads that stay awake between
//! batches.
//!
//! A batch of 64 proposals takes about a millisecond, and the in-order apply that follows
//! about a tenth of that. With a parallel iterator per batch, the helper thread falls asleep
//! during every apply and must be woken for the next batch (a futex and, on a VM, a halted
//! vCPU to restart), and the batch is split into tasks. Here the helpers spin
//! through the apply, then every thread claims the next iteration index from one counter
//! until the batch is done, so a slow proposal holds up only itself.
//!
//! Access to the planner follows the batch: proposals hold a read lock, the main thread
//! applies (and opens the next batch) under the write lock. Results are the same as with
//! any other thread count: each iteration draws from its own stream and the batch is applied
//! in iteration order.
use crate::planner::Budget;
use crate::probe::Probe as _;
use crate::search::{apply_batch, iteration_rng, next_count, Expand, Proposal};
use aura_model::System;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, RwLock};
use std::time::{Duration, Instant};

/// A thread spins this long for the next batch (or the last proposals) before it starts
/// yielding its core to whatever else the machine runs.
const SPIN: Duration = Duration::from_micros(200);

/// Waits while `busy` holds: spinning first, then yielding.
fn wait_while(mut busy: impl FnMut() -> bool) {
    let start = Instant::now();
    while busy() {
        if start.elapsed() < SPIN {
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

/// The batch being proposed: opened (bounds set, counters reset, number bumped) only under
/// the planner's write lock, claimed and filled under its read lock.
struct Batch<const NX: usize, const NU: usize> {
    /// Bumped when a batch opens.
    number: AtomicU64,
    base: AtomicU64,
    len: AtomicU64,
    /// The next unclaimed index within the batch.
    next: AtomicU64,
    /// Proposals made so far.
    made: AtomicU64,
    slots: Vec<Mutex<Option<Proposal<NX, NU>>>>,
    stop: AtomicBool,
    /// A helper panicked: the main thread must not wait for its proposals.
    failed: AtomicBool,
}

impl<const NX: usize, const NU: usize> Batch<NX, NU> {
    /// Claims indices until the batch is exhausted, proposing each.
    fn claim_all<S: System<NX, NU>, E: Expand<NX, NU, S>>(&self, e: &E, seed: u64) {
        let (base, len) = (self.base.load(Ordering::Acquire), self.len.load(Ordering::Acquire));
        loop {
            let k = self.next.fetch_add(1, Ordering::AcqRel);
            if k >= len {
                return;
            }
            let p = e.propose(&mut iteration_rng(seed, base + k), &mut e.probe().mark());
            *self.slots[k as usize].lock().expect("a proposal slot") = p;
            self.made.fetch_add(1, Ordering::Release);
        }
    }

    /// A helper's life: wait for a batch it has not served, take its share, repeat.
    fn help<S: System<NX, NU>, E: Expand<NX, NU, S>>(&self, planner: &RwLock<&mut E>, seed: u64) {
        let _flag = FlagOnPanic(&self.failed);
        let mut served = 0;
        loop {
            wait_while(|| self.number.load(Ordering::Acquire) == served && !self.stop.load(Ordering::Acquire));
            if self.stop.load(Ordering::Acquire) {
                return;
            }
            let guard = planner.read().expect("the planner lock");
            // Under the read lock the batch cannot change; it may be newer than the one
            // that woke us, or one we have served already.
            served = self.number.load(Ordering::Acquire);
            self.claim_all(&**guard, seed);
        }
    }
}

/// Sets the stop flag when dropped, so that helpers end even if the main thread panics.
struct StopOnDrop<'a>(&'a AtomicBool);

impl Drop for StopOnDrop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Sets its flag if dropped while its thread panics.
struct FlagOnPanic<'a>(&'a AtomicBool);

impl Drop for FlagOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Release);
        }
    }
}

/// Runs batches until the budget is spent, with every thread of rayon's pool proposing.
pub(crate) fn run<const NX: usize, const NU: usize, S: System<NX, NU>, E: Expand<NX, NU, S>>(
    e: &mut E,
    budget: Budget,
) {
    let (seed, size) = (e.search().settings.seed, e.search().settings.batch.max(1) as u64);
    let start = e.search().iterations;
    let batch: Batch<NX, NU> = Batch {
        number: AtomicU64::new(0),
        base: AtomicU64::new(0),
        len: AtomicU64::new(0),
        next: AtomicU64::new(0),
        made: AtomicU64::new(0),
        slots: (0..size).map(|_| Mutex::new(None)).collect(),
        stop: AtomicBool::new(false),
        failed: AtomicBool::new(false),
    };
    let planner = RwLock::new(e);
    rayon::scope(|scope| {
        let _stop = StopOnDrop(&batch.stop);
        for _ in 1..rayon::current_num_threads() {
            scope.spawn(|_| batch.help(&planner, seed));
        }
        loop {
            let (base, len) = {
                let guard = planner.write().expect("the planner lock");
                let base = guard.search().iterations;
                let len = next_count(&budget, size, base - start);
                if len == 0 {
                    return;
                }
                batch.base.store(base, Ordering::Release);
                batch.len.store(len, Ordering::Release);
                batch.next.store(0, Ordering::Release);
                batch.made.store(0, Ordering::Release);
                batch.number.fetch_add(1, Ordering::AcqRel);
                (base, len)
            };
            batch.claim_all(&**planner.read().expect("the planner lock"), seed);
            wait_while(|| {
                assert!(!batch.failed.load(Ordering::Acquire), "a proposal panicked on a helper thread");
                batch.made.load(Ordering::Acquire) < len
            });
            let mut guard = planner.write().expect("the planner lock");
            let proposals = batch.slots[..len as usize].iter().map(|s| s.lock().expect("a proposal slot").take());
            apply_batch(&mut **guard, base, proposals);
        }
    });
}
