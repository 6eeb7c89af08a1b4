//! AURA's experiments as library functions: a config in, results and files out, so that
//! tests drive them directly and the `aura` command-line tool only parses arguments.
//!
//! - [`tracking`]: the paper's tracking-error table (open-loop execution against AURA's
//!   recovery controls under Gaussian execution noise).

pub mod stats;
pub mod tracking;
