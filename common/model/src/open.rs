//! Opening a file the user named, for reading: only a regular file of bounded size is read.
//! A FIFO would block the open or the read forever, a device (`/dev/zero`) or a link to one
//! never ends, a directory cannot be read: each is refused with the path and the reason.
//! The open itself uses `O_NONBLOCK`, so a FIFO swapped in after the check cannot hang it,
//! and the type is checked again on the open file.
use std::fs::{File, Metadata};
use std::io::Read;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// The most bytes of a configuration file (scene, scenario, weights, data).
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// The most bytes of a run's or an experiment's records (cycles.csv, trials.csv, …).
pub const MAX_RECORD_BYTES: u64 = 1 << 30;

/// A file that cannot be read, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct ReadError {
    pub path: PathBuf,
    /// Why, without the path.
    pub reason: String,
}

/// What a file that is not a regular file is, in words.
fn kind(m: &Metadata) -> &'static str {
    let t = m.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

fn check(m: &Metadata, max_bytes: u64) -> Result<(), String> {
    if !m.is_file() {
        return Err(format!("not a regular file ({})", kind(m)));
    }
    if m.len() > max_bytes {
        return Err(too_long(max_bytes, m.len()));
    }
    Ok(())
}

fn too_long(max_bytes: u64, n: u64) -> String {
    if max_bytes >= 1 << 20 {
        format!("the file is larger than {} MiB ({n} bytes)", max_bytes >> 20)
    } else {
        format!("the file is larger than {max_bytes} bytes ({n} bytes)")
    }
}

/// Opens `path` for reading if it is a regular file (links followed) of at most `max_bytes`.
pub fn open(path: &Path, max_bytes: u64) -> Result<File, ReadError> {
    let fail = |reason: String| ReadError { path: path.to_path_buf(), reason };
    // Checked before the open too: opening a device may have effects of its own.
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read the file: {e}")))?;
    check(&meta, max_bytes).map_err(fail)?;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| fail(format!("cannot read the file: {e}")))?;
    let meta = file.metadata().map_err(|e| fail(format!("cannot read the file: {e}")))?;
    check(&meta, max_bytes).map_err(fail)?;
    Ok(file)
}

/// The bytes of `path` (see [`open`]); a file that grew past `max_bytes` meanwhile is refused.
pub fn read_bytes(path: &Path, max_bytes: u64) -> Result<Vec<u8>, ReadError> {
    let fail = |reason: String| ReadError { path: path.to_path_buf(), reason };
    let file = open(path, max_bytes)?;
    let len = file.metadata().map(|m| m.len()).unwrap_or(0);
    let mut bytes = Vec::with_capacity(len.min(max_bytes) as usize);
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| fail(format!("cannot read the file: {e}")))?;
    if bytes.len() as u64 > max_bytes {
        return Err(fail(too_long(max_bytes, bytes.len() as u64)));
    }
    Ok(bytes)
}

/// The text of `path` (see [`read_bytes`]), which must be UTF-8.
pub fn read_text(path: &Path, max_bytes: u64) -> Result<String, ReadError> {
    let bytes = read_bytes(path, max_bytes)?;
    String::from_utf8(bytes).map_err(|e| ReadError {
        path: path.to_path_buf(),
        reason: format!("cannot read the file: it is not UTF-8 text ({e})"),
    })
}

/// As [`read_text`], but `Ok(None)` when the file does not exist (an optional file).
pub fn read_text_if_any(path: &Path, max_bytes: u64) -> Result<Option<String>, ReadError> {
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        _ => read_text(path, max_bytes).map(Some),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("aura-open-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// Runs `f` on another thread and fails if it takes longer than 10 s (a hang).
    fn within_10_s<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(Duration::from_secs(10)).expect("hung for 10 s")
    }

    #[test]
    fn a_good_file_is_read() {
        let d = scratch("good");
        let p = d.join("good.txt");
        std::fs::write(&p, "hello\n").unwrap();
        assert_eq!(read_text(&p, 100).unwrap(), "hello\n");
        assert_eq!(read_text_if_any(&d.join("absent"), 100).unwrap(), None);
        let link = d.join("link");
        std::os::unix::fs::symlink(&p, &link).unwrap();
        assert_eq!(read_text(&link, 100).unwrap(), "hello\n", "a link to a regular file is read");
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_fifo_is_refused_without_hanging() {
        let d = scratch("fifo");
        let p = d.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&p).status().expect("mkfifo runs");
        assert!(made.success(), "mkfifo");
        let q = p.clone();
        let e = within_10_s(move || read_text(&q, 100)).unwrap_err();
        assert_eq!(e.path, p);
        assert!(e.reason.contains("not a regular file (a FIFO)"), "{e}");
        let q = p.clone();
        assert!(within_10_s(move || open(&q, 100)).is_err());
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_link_to_dev_zero_is_refused() {
        let d = scratch("zero");
        let p = d.join("zero.csv");
        std::os::unix::fs::symlink("/dev/zero", &p).unwrap();
        let q = p.clone();
        let e = within_10_s(move || read_text(&q, MAX_RECORD_BYTES)).unwrap_err();
        assert!(e.reason.contains("not a regular file (a device)"), "{e}");
        assert!(e.to_string().starts_with(&p.display().to_string()), "names the path: {e}");
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_directory_is_refused() {
        let d = scratch("dir");
        let e = read_text(&d, 100).unwrap_err();
        assert!(e.reason.contains("not a regular file (a directory)"), "{e}");
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn a_file_over_the_cap_is_refused_and_a_missing_one_named() {
        let d = scratch("big");
        let p = d.join("big");
        std::fs::write(&p, vec![b'x'; 101]).unwrap();
        let e = read_text(&p, 100).unwrap_err();
        assert!(e.reason.contains("larger than 100 bytes (101 bytes)"), "{e}");
        assert_eq!(read_bytes(&p, 101).unwrap().len(), 101);
        let e = read_text(&d.join("missing"), 100).unwrap_err();
        assert!(e.reason.contains("No such file"), "{e}");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(read_text(&p, 100).unwrap_err().reason.contains("not UTF-8"));
        let _ = std::fs::remove_dir_all(d);
    }
}
