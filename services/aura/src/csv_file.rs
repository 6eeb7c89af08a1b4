//! The CSV files the tool writes (benchmark tables), through the `csv` crate: a field is
//! quoted only where a comma, a quote or a line break needs it.
use anyhow::{Context, Result};
use std::path::Path;

/// Writes `header`, then `rows`, to `path`.
pub fn write(path: &Path, header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> Result<()> {
    let at = || format!("cannot write {}", path.display());
    let mut w = csv::Writer::from_path(path).with_context(at)?;
    w.write_record(header).with_context(at)?;
    for r in rows {
        w.write_record(&r).with_context(at)?;
    }
    w.flush().with_context(at)
}
