//! The one event loop of every module process. A module creates its ports, then hands its
//! listeners and one step function to [`Ctx::serve`]; the loop owns everything else:
//! sleeping in a `WaitSet` until an input, a timeout or a signal, the supervisor's stop,
//! heartbeats, and admitting each received message (run, layout version, sender) before the
//! step sees it. Long work runs through [`Ctx::work`], which keeps the heartbeats and the
//! stop checks going while a worker thread plans or optimises.
use crate::error::{other, Result};
use crate::service::{self, Ctx, Exit, HEARTBEAT_PERIOD};
use aura_bus::iceoryx2::port::listener::Listener;
use aura_bus::iceoryx2::prelude::*;
use aura_bus::{monotonic_ns, Header, Module, Report, Validate, ValidateSlice, UNIT_NANOSECONDS, WHAT_REFUSED};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// How often a module busy with long work checks for stop and signals: well inside the
/// 100 ms in which a stop must end any module.
pub const WORK_POLL: Duration = Duration::from_millis(10);

/// What a step tells the loop: when to wake at the latest, the cycle it is in, or that the
/// module is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Step {
    /// CLOCK_MONOTONIC ns by which to wake even without input (`None`: only the heartbeat).
    pub wake_by_ns: Option<u64>,
    /// Stamped on heartbeats.
    pub cycle: u64,
    /// End the loop with this.
    pub exit: Option<Exit>,
}

impl Step {
    /// Wait for input (and the next heartbeat).
    pub fn idle(cycle: u64) -> Step {
        Step { cycle, ..Step::default() }
    }

    /// Wake at `ns` at the latest (`0`: no deadline).
    pub fn by(ns: u64, cycle: u64) -> Step {
        Step { wake_by_ns: (ns > 0).then_some(ns), cycle, exit: None }
    }

    /// Also wake at `ns` (`0`: no change), whichever comes first.
    pub fn or_by(self, ns: u64) -> Step {
        let wake_by_ns = match (self.wake_by_ns, ns) {
            (w, 0) => w,
            (Some(w), n) => Some(w.min(n)),
            (None, n) => Some(n),
        };
        Step { wake_by_ns, ..self }
    }

    pub fn exit(exit: Exit) -> Step {
        Step { exit: Some(exit), ..Step::default() }
    }
}

impl Ctx {
    /// Runs the module's loop until a stop, a signal or a step's exit. `step` is called at
    /// every wake-up: it receives and handles everything pending on its inboxes.
    pub fn serve(&self, listeners: &[&Listener<ipc::Service>], mut step: impl FnMut() -> Result<Step>) -> Result<Exit> {
        let waitset = service::waitset()?;
        let mut guards = Vec::with_capacity(listeners.len() + 1);
        for l in listeners.iter().copied().chain(std::iter::once(self.control_listener())) {
            guards.push(waitset.attach_notification(l).map_err(|e| other(format!("waitset attach: {e:?}")))?);
        }
        // Every port exists: the supervisor may report this module up.
        self.heartbeat(0);
        let mut next = Step::idle(0);
        loop {
            let timeout = match next.wake_by_ns {
                Some(t) => Duration::from_nanos(t.saturating_sub(monotonic_ns())),
                None => HEARTBEAT_PERIOD,
            };
            if let Some(exit) = service::sleep(&waitset, timeout)? {
                return Ok(exit);
            }
            if self.stop_requested() {
                return Ok(Exit::Stopped);
            }
            for l in listeners {
                // Events only wake us; the step reads the samples.
                let _ = l.try_wait(|_| {});
            }
            next = step()?;
            if let Some(exit) = next.exit {
                return Ok(exit);
            }
            self.keep_alive(next.cycle);
        }
    }

    /// Runs `job` on a worker thread while this thread keeps sending heartbeats and
    /// watches for stop, SIGINT/SIGTERM and parent death (which arrives as SIGTERM). On any
    /// of those it raises the flag the job polls and returns the exit once the job ended.
    pub fn work<T: Send>(
        &self,
        cycle: u64,
        job: impl FnOnce(&AtomicBool) -> T + Send,
    ) -> Result<std::result::Result<T, Exit>> {
        let cancel = AtomicBool::new(false);
        let (done, result) = mpsc::sync_channel::<T>(1);
        std::thread::scope(|s| {
            let worker = std::thread::Builder::new()
                .name("work".into())
                .spawn_scoped(s, || {
                    let _ = done.send(job(&cancel));
                })
                .map_err(|e| other(format!("cannot start a worker thread: {e}")))?;
            let mut exit = None;
            let out = loop {
                match result.recv_timeout(WORK_POLL) {
                    Ok(v) => break Some(v),
                    Err(mpsc::RecvTimeoutError::Disconnected) => break None,
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                }
                if exit.is_none() {
                    if self.bus.node().wait(Duration::ZERO).is_err() {
                        exit = Some(Exit::Signalled);
                    } else if self.stop_requested() {
                        exit = Some(Exit::Stopped);
                    }
                    if exit.is_some() {
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
                self.keep_alive(cycle);
            };
            worker.join().map_err(|_| other("the worker thread panicked"))?;
            let out = out.ok_or_else(|| other("the worker thread ended without a result"))?;
            Ok(match exit {
                Some(e) => Err(e),
                None => Ok(out),
            })
        })
    }

    /// Whether a received message is for this run, in this build's layout, from `from`;
    /// a refusal is counted and logged with its sender.
    pub fn admit(&self, what: &str, header: &Header, from: &[Module]) -> bool {
        if !self.refuse_unless(what, header, header.check(self.bus.run_id)) {
            return false;
        }
        if !from.iter().any(|m| *m as u32 == header.sender) {
            let why = format!("sent by {} (expected {})", sender_name(header.sender), names(from));
            self.refuse(what, header, &why);
            return false;
        }
        true
    }

    /// As [`Ctx::admit`], and the message's own content checked against the run's limits.
    pub fn admit_valid<T: Validate>(&self, what: &str, header: &Header, from: &[Module], msg: &T) -> bool {
        self.admit(what, header, from) && self.refuse_unless(what, header, msg.validate(&self.limits))
    }

    /// As [`Ctx::admit_valid`] for a slice message: its user header with its records.
    pub fn admit_slice<H: ValidateSlice<E>, E>(
        &self,
        what: &str,
        header: &Header,
        from: &[Module],
        user_header: &H,
        records: &[E],
    ) -> bool {
        self.admit(what, header, from)
            && self.refuse_unless(what, header, user_header.validate_slice(records, &self.limits))
    }

    /// Whether `check` passed; refuses the message if not.
    fn refuse_unless(&self, what: &str, header: &Header, check: std::result::Result<(), String>) -> bool {
        check.map_err(|why| self.refuse(what, header, &why)).is_ok()
    }

    /// Counts and logs a refused message, and tells the supervisor the running total.
    pub fn refuse(&self, what: &str, header: &Header, why: &str) {
        let n = self.refused.get() + 1;
        self.refused.set(n);
        // A flood of garbage must not become a flood of log lines: the first ten, then
        // every thousandth.
        if n <= 10 || n.is_multiple_of(1000) {
            tracing::warn!(refused = n, sender = sender_name(header.sender), "refused {what}: {why}");
        }
        let now = monotonic_ns();
        self.report(Report {
            // Cycle 0: a refused message's own cycle number is not to be trusted.
            header: self.bus.header(0),
            unit: UNIT_NANOSECONDS,
            what: WHAT_REFUSED,
            start_ns: now,
            end_ns: now,
            done: n,
            flags: header.sender,
            ..Report::default()
        });
    }

    /// Messages refused so far.
    pub fn refused(&self) -> u64 {
        self.refused.get()
    }
}

fn sender_name(sender: u32) -> String {
    Module::from_u32(sender).map(|m| m.name().to_string()).unwrap_or_else(|| format!("unknown sender {sender}"))
}

fn names(modules: &[Module]) -> String {
    modules.iter().map(|m| m.name()).collect::<Vec<_>>().join(" or ")
}
