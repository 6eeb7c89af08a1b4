//! AURA's experiments as library functions: a config in, results and files out, so that
//! tests drive them directly and the `aura` command-line tool only parses arguments.
//!
//! - [`harness`]: the paper's comparisons (cost, wall time, hyperparameters) run as
//!   launches of the multi-process runtime, resumable, summarised from raw CSV.
//! - [`tracking`]: the paper's tracking-error table (open-loop execution against AURA's
//!   recovery controls under Gaussian execution noise).

pub mod harness;
pub mod tracking;

/// Records as CSV text, each with its newline (the `csv` crate's writer: a field is quoted
/// only where a comma, a quote or a line break needs it).
pub(crate) fn csv_text<R: AsRef<[String]>>(records: &[R]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in records {
        w.write_record(r.as_ref()).expect("in memory");
    }
    String::from_utf8(w.into_inner().expect("in memory")).expect("UTF-8 fields")
}
