//! Tracing set-up shared by every process: RUST_LOG filters (default `info`), plain text on
//! stderr (the supervisor sends each child's stderr to its log file). A log line that
//! cannot be written (a closed pipe, a full disk) is dropped and counted, never a panic:
//! `eprintln!` panics on a failed write, so no process uses it on a path that must finish.
//!
//! A module's log file is capped: started with [`LOG_FILE_ENV`] and [`LOG_CAP_ENV`] (the
//! supervisor sets both), a line that would take the file past the cap first rotates it to
//! `FILE.1` (discarding the older `.1`) and continues in a fresh file, which stderr and
//! stdout then point at. [`log_losses`] says what was lost.
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use tracing_subscriber::EnvFilter;

/// The log file this process's stderr is (set by the supervisor for its children).
pub const LOG_FILE_ENV: &str = "AURA_LOG_FILE";
/// The cap of that file, bytes.
pub const LOG_CAP_ENV: &str = "AURA_LOG_CAP";

/// Log writes that failed in this process (dropped, not retried).
static DROPPED: AtomicU64 = AtomicU64::new(0);

/// The cap the supervisor gives its children's logs, bytes.
static LOG_CAP: AtomicU64 = AtomicU64::new(64 << 20);

/// How many log writes this process dropped because stderr could not take them.
pub fn dropped_writes() -> u64 {
    DROPPED.load(Ordering::Relaxed)
}

/// Sets the cap of the module logs this process writes or starts (from the scenario).
pub fn set_log_cap(bytes: u64) {
    LOG_CAP.store(bytes.max(1), Ordering::Relaxed);
}

/// The cap of each module log, bytes.
pub fn log_cap() -> u64 {
    LOG_CAP.load(Ordering::Relaxed)
}

/// Lines rotated away and lost from one capped log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rotation {
    pub cap: u64,
    /// Lines in the current file and in `.1`.
    pub lines: u64,
    pub lines_in_older: u64,
    pub rotations: u64,
    /// Lines of an older `.1` removed by a later rotation.
    pub discarded: u64,
    /// Lines not written at all (the file could not be rotated or written).
    pub dropped: u64,
}

impl Rotation {
    /// What the cap cost, in words, if anything.
    pub fn describe(&self, name: &str) -> Option<String> {
        (self.rotations > 0 || self.dropped > 0).then(|| {
            format!(
                "{name} reached its cap of {:.0} KiB: rotated {} times, {} older lines discarded, {} dropped",
                self.cap as f64 / 1024.0,
                self.rotations,
                self.discarded,
                self.dropped
            )
        })
    }

    /// Before writing `len` bytes of `lines` lines into a file of `size` bytes: whether to
    /// rotate first (the file is not empty and the write would pass the cap).
    pub fn must_rotate(&self, size: u64, len: u64) -> bool {
        size > 0 && size.saturating_add(len) > self.cap
    }

    /// Book-keeping of a rotation.
    pub fn rotated(&mut self) {
        self.rotations += 1;
        self.discarded += self.lines_in_older;
        self.lines_in_older = self.lines;
        self.lines = 0;
    }
}

/// Renames `path` to `path.1` (replacing it) and opens a fresh `path`, private to this user.
pub fn rotate_file(path: &std::path::Path) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut older = path.as_os_str().to_owned();
    older.push(".1");
    std::fs::rename(path, &older)?;
    std::fs::OpenOptions::new().create(true).append(true).mode(0o600).custom_flags(libc::O_NOFOLLOW).open(path)
}

struct CappedLog {
    path: PathBuf,
    rotation: Rotation,
}

static CAPPED: OnceLock<Mutex<CappedLog>> = OnceLock::new();

/// What this process's capped log lost, in words (`None`: nothing, or not capped).
pub fn log_losses() -> Option<String> {
    let dropped = dropped_writes();
    let capped = CAPPED.get().and_then(|c| c.lock().ok().map(|c| (c.path.clone(), c.rotation)));
    let mut parts = Vec::new();
    if dropped > 0 {
        parts.push(format!("{dropped} log lines dropped (stderr could not take them)"));
    }
    let name = |p: &std::path::Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    if let Some(line) = capped.and_then(|(p, r)| r.describe(&name(&p))) {
        parts.push(line);
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

/// Writes one line into the capped file (fd 2), rotating first if it must.
fn write_capped(log: &mut CappedLog, buf: &[u8]) -> std::io::Result<()> {
    let size = nix::sys::stat::fstat(std::io::stderr()).map(|s| s.st_size as u64).unwrap_or(0);
    let lines = buf.iter().filter(|&&b| b == b'\n').count() as u64;
    if log.rotation.must_rotate(size, buf.len() as u64) {
        match rotate_file(&log.path) {
            Ok(fresh) => {
                let _ = nix::unistd::dup2_stdout(&fresh);
                nix::unistd::dup2_stderr(&fresh)?;
                log.rotation.rotated();
            }
            Err(e) => {
                log.rotation.dropped += lines.max(1);
                return Err(e);
            }
        }
    }
    std::io::stderr().write_all(buf)?;
    log.rotation.lines += lines;
    Ok(())
}

/// stderr that survives its reader going away or its disk filling up.
#[derive(Debug, Clone, Copy, Default)]
pub struct SurvivingStderr;

impl Write for SurvivingStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let ok = match CAPPED.get() {
            Some(m) => {
                let mut log = m.lock().unwrap_or_else(|p| p.into_inner());
                write_capped(&mut log, buf).is_ok()
            }
            None => std::io::stderr().write_all(buf).is_ok(),
        };
        if !ok {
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

/// Caps stderr if it is the file [`LOG_FILE_ENV`] names (the same file, not just the name).
fn cap_from_env() {
    cap_stderr(
        std::env::var_os(LOG_FILE_ENV).map(PathBuf::from),
        std::env::var(LOG_CAP_ENV).ok().and_then(|c| c.parse::<u64>().ok()),
    );
}

fn cap_stderr(path: Option<PathBuf>, cap: Option<u64>) {
    use std::os::unix::fs::MetadataExt;
    let (Some(path), Some(cap)) = (path, cap) else { return };
    let Ok(named) = std::fs::symlink_metadata(&path) else { return };
    let Ok(ours) = nix::sys::stat::fstat(std::io::stderr()) else { return };
    if named.is_file() && named.ino() == ours.st_ino && named.dev() == ours.st_dev {
        set_log_cap(cap);
        let rotation = Rotation { cap: cap.max(1), ..Rotation::default() };
        let _ = CAPPED.set(Mutex::new(CappedLog { path, rotation }));
    }
}

pub fn init() {
    cap_from_env();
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

    #[test]
    fn a_capped_log_rotates_once_full_and_counts_what_it_discarded() {
        let dir = std::env::temp_dir().join(format!("aura-telemetry-cap-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.log");
        let file = std::fs::File::create(&path).unwrap();
        let saved = nix::unistd::dup(std::io::stderr()).expect("dup stderr");
        nix::unistd::dup2_stderr(&file).expect("dup2");
        cap_stderr(Some(path.clone()), Some(1000));
        // 100-byte lines: ten fill the file, the eleventh rotates it; 35 lines make three
        // rotations, the second and the third discarding the ten lines of the first two files.
        let line = format!("{}\n", "x".repeat(99));
        for _ in 0..35 {
            let _ = SurvivingStderr.write(line.as_bytes());
        }
        let losses = log_losses();
        nix::unistd::dup2_stderr(&saved).expect("restore stderr");
        let len = |p: &std::path::Path| std::fs::metadata(p).unwrap().len();
        assert_eq!(len(&path), 500);
        assert_eq!(len(&dir.join("m.log.1")), 1000);
        let losses = losses.expect("losses said");
        assert!(losses.contains("m.log reached its cap") && losses.contains("rotated 3 times"), "{losses}");
        assert!(losses.contains("20 older lines discarded, 0 dropped"), "{losses}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
