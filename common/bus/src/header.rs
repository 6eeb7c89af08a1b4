//! What every message starts with.
use iceoryx2::prelude::ZeroCopySend;

/// The layout version of every message in this crate. Bump it whenever any layout changes:
/// a receiver refuses messages of another version instead of misreading them.
pub const BUS_VERSION: u32 = 6;

/// The process that sent a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u32)]
pub enum Module {
    Supervisor = 0,
    Bridge = 1,
    Executor = 2,
    Replanner = 3,
    Optimiser = 4,
    Synchroniser = 5,
}

impl Module {
    pub const ALL: [Module; 6] = [
        Module::Supervisor,
        Module::Bridge,
        Module::Executor,
        Module::Replanner,
        Module::Optimiser,
        Module::Synchroniser,
    ];

    pub fn from_u32(v: u32) -> Option<Module> {
        Module::ALL.into_iter().find(|m| *m as u32 == v)
    }

    /// The name used for processes, logs and CSV columns.
    pub fn name(self) -> &'static str {
        match self {
            Module::Supervisor => "supervisor",
            Module::Bridge => "bridge",
            Module::Executor => "executor",
            Module::Replanner => "replanner",
            Module::Optimiser => "optimiser",
            Module::Synchroniser => "synchroniser",
        }
    }
}

impl std::fmt::Display for Module {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The first field of every message: layout version, sender, run, cycle and send time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("AuraHeader")]
pub struct Header {
    pub version: u32,
    /// [`Module`] as a number.
    pub sender: u32,
    /// Identifies one launch; a message of another run is ignored.
    pub run_id: u64,
    /// The control cycle this message belongs to (0 = the offline phase).
    pub cycle: u64,
    /// CLOCK_MONOTONIC nanoseconds when the message was published.
    pub stamp_ns: u64,
}

impl Header {
    /// A header stamped now.
    pub fn now(sender: Module, run_id: u64, cycle: u64) -> Self {
        Header { version: BUS_VERSION, sender: sender as u32, run_id, cycle, stamp_ns: crate::clock::monotonic_ns() }
    }

    /// Why a received header is not for us, if it is not.
    pub fn check(&self, run_id: u64) -> Result<(), String> {
        if self.version != BUS_VERSION {
            return Err(format!("message layout version {} (this build speaks {BUS_VERSION})", self.version));
        }
        if self.run_id != run_id {
            return Err(format!("message of run {} (this is run {run_id})", self.run_id));
        }
        Ok(())
    }
}
