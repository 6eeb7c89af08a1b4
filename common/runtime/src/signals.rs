//! SIGINT, SIGTERM and SIGHUP as a request to stop, from the first lines of `main`: the
//! three are blocked, the handler installed, then unblocked, so one that arrives at any
//! moment (even before, across the `exec` of `aura launch`, where it stays pending) is a
//! request and never the default death. The request is sticky ([`requested`]) and also
//! passed on to iceoryx2's own termination check (as SIGTERM: iceoryx2 knows only SIGINT
//! and SIGTERM as termination). A SIGHUP that was ignored at start (`nohup`) stays ignored.
//!
//! SIGBUS (a write into shared memory the kernel cannot back: /dev/shm full) writes one line
//! saying so to stderr, then the process dies of it as before, so its parent sees SIGBUS.
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

/// The first termination signal received (0: none).
static REQUESTED: AtomicI32 = AtomicI32::new(0);
/// iceoryx2's handler for SIGTERM, called by ours (0: none).
static CHAINED: AtomicUsize = AtomicUsize::new(0);

const TERMINATION: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// The termination signal received, if one was (SIGINT, SIGTERM or SIGHUP).
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

#[allow(unsafe_code)]
extern "C" fn on_termination(signal: libc::c_int) {
    let _ = REQUESTED.compare_exchange(0, signal, Ordering::Relaxed, Ordering::Relaxed);
    let chained = CHAINED.load(Ordering::Relaxed);
    if chained != 0 {
        // SAFETY: the value is a handler address read from sigaction in `install`.
        let f: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(chained) };
        f(libc::SIGTERM);
    }
}

const SIGBUS_LINE: &[u8] =
    b"SIGBUS: a write into shared memory failed: shared memory is most likely exhausted (/dev/shm full)\n";

#[allow(unsafe_code)]
extern "C" fn on_sigbus(signal: libc::c_int) {
    // Only async-signal-safe calls: write, signal, raise.
    unsafe {
        let _ = libc::write(2, SIGBUS_LINE.as_ptr().cast(), SIGBUS_LINE.len());
        libc::signal(signal, libc::SIG_DFL);
        libc::raise(signal);
    }
}

#[allow(unsafe_code)]
fn mask(how: libc::c_int, signals: &[libc::c_int]) {
    // SAFETY: plain libc calls on a local, initialised set.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for &s in signals {
            libc::sigaddset(&mut set, s);
        }
        libc::pthread_sigmask(how, &set, std::ptr::null_mut());
    }
}

/// Blocks SIGINT, SIGTERM and SIGHUP in this thread (and in what it execs: the mask is
/// inherited, a blocked signal stays pending; `aura launch` does the same before its exec).
pub fn block() {
    mask(libc::SIG_BLOCK, &TERMINATION);
}

#[allow(unsafe_code)]
fn current_handler(signal: libc::c_int) -> libc::sighandler_t {
    // SAFETY: a query (no new action).
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(signal, std::ptr::null(), &mut old);
        old.sa_sigaction
    }
}

#[allow(unsafe_code)]
fn set_handler(signal: libc::c_int, handler: libc::sighandler_t, flags: libc::c_int) {
    // SAFETY: the handlers only touch atomics and async-signal-safe calls.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = handler;
        action.sa_flags = flags;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(signal, &action, std::ptr::null_mut());
    }
}

/// Installs the handlers. Call first in `main`, before any thread, file or shared memory
/// exists; safe to call again.
pub fn install() {
    block();
    // iceoryx2 installs its handlers on its first termination check: make that happen now,
    // or it would later replace ours.
    if let Ok(ws) =
        aura_bus::iceoryx2::prelude::WaitSetBuilder::new().create::<aura_bus::iceoryx2::prelude::ipc::Service>()
    {
        let _guard = ws.attach_interval(std::time::Duration::from_secs(3600));
        let _ = ws.wait_and_process_once_with_timeout(
            |_| aura_bus::iceoryx2::prelude::CallbackProgression::Continue,
            std::time::Duration::ZERO,
        );
    }
    let ours = on_termination as *const () as libc::sighandler_t;
    let theirs = current_handler(libc::SIGTERM);
    if theirs != ours && theirs != libc::SIG_DFL && theirs != libc::SIG_IGN {
        CHAINED.store(theirs, Ordering::Relaxed);
    }
    for s in TERMINATION {
        if s == libc::SIGHUP && current_handler(s) == libc::SIG_IGN {
            continue;
        }
        set_handler(s, ours, 0);
    }
    set_handler(libc::SIGBUS, on_sigbus as *const () as libc::sighandler_t, 0);
    mask(libc::SIG_UNBLOCK, &TERMINATION);
}

/// For a child between fork and exec (async-signal-safe only): an empty signal mask and the
/// default action for the termination signals, whatever this process inherited or set.
#[allow(unsafe_code)]
pub fn reset_for_child() {
    // SAFETY: sigemptyset, pthread_sigmask and signal are async-signal-safe.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::pthread_sigmask(libc::SIG_SETMASK, &set, std::ptr::null_mut());
        for s in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGPIPE, libc::SIGBUS] {
            libc::signal(s, libc::SIG_DFL);
        }
    }
}

/// "shared memory is most likely exhausted", with what /dev/shm has left if it can be read.
pub fn shm_exhausted_words() -> String {
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    match shm_space() {
        Some((free, total)) => format!(
            "shared memory is most likely exhausted (/dev/shm has {:.1} MiB free of {:.1} MiB)",
            mib(free),
            mib(total)
        ),
        None => "shared memory is most likely exhausted (/dev/shm full)".into(),
    }
}

/// Free and total bytes of /dev/shm.
pub fn shm_space() -> Option<(u64, u64)> {
    let v = nix::sys::statvfs::statvfs("/dev/shm").ok()?;
    let unit = v.fragment_size() as u64;
    Some((v.blocks_available() as u64 * unit, v.blocks() as u64 * unit))
}

/// Refuses a launch when /dev/shm clearly lacks the room the group needs: less free than
/// [`SHM_FLOOR`] bytes.
pub fn shm_room(_scenario: &crate::Scenario) -> Result<(), String> {
    let Some((free, _)) = shm_space() else { return Ok(()) };
    if free < SHM_FLOOR {
        return Err(format!(
            "not enough shared memory to start the group: {}",
            shm_exhausted_words().replace("is most likely exhausted", "is short")
        ));
    }
    Ok(())
}

/// The least free space in /dev/shm a launch needs.
pub const SHM_FLOOR: u64 = 16 << 20;
