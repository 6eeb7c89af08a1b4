//! AURA's experiments as library functions: a config in, results and files out, so that
//! tests drive them directly and the `aura` command-line tool only parses arguments.
//!
//! - [`harness`]: the paper's comparisons (cost, wall time, hyperparameters) run as
//!   launches of the multi-process runtime, resumable, summarised from raw CSV.
//! - [`tracking`]: the paper's tracking-error table (open-loop execution against AURA's
//!   recovery controls under Gaussian execution noise).

pub mod harness;
pub mod stats;
pub mod tracking;
