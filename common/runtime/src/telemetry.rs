//! Tracing set-up shared by every process: RUST_LOG filters (default `info`), plain text on
//! stderr (the supervisor sends each child's stderr to its log file). A log line that
//! cannot be written (a closed pipe, a full disk) is dropped and counted, never a panic:
//! `eprintln!` panics on a failed write, so no process uses it on a path that must finish.
use std::io::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use tracing_subscriber::EnvFilter;

/// Log writes that failed in this process (dropped, not retried).
static DROPPED: AtomicU64 = AtomicU64::new(0);

/// How many log writes this process dropped because stderr could not take them.
pub fn dropped_writes() -> u64 {
    DROPPED.load(Ordering::Relaxed)
}

/// stderr that survives its reader going away or its disk filling up.
#[derive(Debug, Clone, Copy, Default)]
pub struct SurvivingStderr;

impl Write for SurvivingStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if std::io::stderr().write_all(buf).is_err() {
            DROPPED.fetch_add(1, Ordering::Relaxed);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// One line on stderr, dropped (and counted) if stderr cannot take it.
pub fn say(line: std::fmt::Arguments<'_>) {
    let _ = SurvivingStderr.write(format!("{line}\n").as_bytes());
}

/// One line on stdout (a tool's answer), dropped if stdout cannot take it.
pub fn answer(line: std::fmt::Arguments<'_>) {
    let _ = std::io::stdout().write_all(format!("{line}\n").as_bytes());
}

pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| SurvivingStderr)
        .with_ansi(false)
        .log_internal_errors(false)
        .try_init();
    // iceoryx2 logs on its own console logger: warnings and errors only, unless asked.
    if std::env::var_os("IOX2_LOG_LEVEL").is_none() {
        aura_bus::iceoryx2::prelude::set_log_level(aura_bus::iceoryx2::prelude::LogLevel::Warn);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_to_a_closed_stderr_is_dropped_not_a_panic() {
        // A child whose stderr is a pipe with no reader: `say` must return, and count.
        let (reader, writer) = nix::unistd::pipe().expect("pipe");
        drop(reader);
        let saved = nix::unistd::dup(std::io::stderr()).expect("dup stderr");
        nix::unistd::dup2_stderr(&writer).expect("dup2");
        let before = dropped_writes();
        say(format_args!("into a closed pipe"));
        let after = dropped_writes();
        nix::unistd::dup2_stderr(&saved).expect("restore stderr");
        assert_eq!(after, before + 1);
    }
}
