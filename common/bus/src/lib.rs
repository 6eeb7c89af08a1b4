//! AURA's bus: the one place where every message layout, every service name and the
//! iceoryx2 set-up of a running group live.
//!
//! - [`messages`]: every payload type, `#[repr(C)]`, zero-copy, with an explicit type name
//!   (so a bridge in another language can mirror it) and a [`Header`] carrying the layout
//!   version, the run id, the cycle number and a monotonic timestamp.
//! - [`names`]: every service name.
//! - [`group`]: the isolated iceoryx2 configuration of one running group (its own prefix
//!   and root directory), and the clean-up of what a group leaves behind.
//! - [`ports`]: publisher + notifier and subscriber + listener pairs, so that every process
//!   sleeps in a `WaitSet` instead of polling.

pub mod clock;
pub mod group;
pub mod header;
pub mod messages;
pub mod names;
pub mod ports;
pub mod validate;
pub mod vector;

pub use clock::{deadline_after, monotonic_ns, scaled_ns, seconds_between, MAX_SPAN_NS};
pub use group::{Group, GroupError};
pub use header::{Header, Module, BUS_VERSION};
pub use messages::*;
pub use ports::{Bus, BusError, Inbox, Outbox, SliceInbox, SliceOutbox};
pub use validate::{check_sender, expected_senders, refusal, sender_name, HasHeader, Limits, Validate, ValidateSlice};
pub use vector::{Vector, MAX_DIM};

/// Re-exported so that services name iceoryx2 types through one dependency.
pub use iceoryx2;
