//! What the sled store does about sled's failures: a damaged directory is set aside, not fatal.
//!
//! [`PolicyCache::open`](crate::PolicyCache::open) opens sled and reads every entry once; if sled
//! reports corruption or panics (sled 0.34 panics on some damaged files), the handle is released,
//! the directory renamed to `<dir>.damaged-<unix seconds>` (kept for inspection), and the run
//! continues on a fresh cache — with the same results, since every entry is a pure function of
//! the run's settings. sled's panics inside the store's calls are caught ([`guarded`]) and reported
//! as values, not printed.

use std::cell::Cell;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::Duration;

use tracing::debug;

/// What made a cache directory unusable: sled's corruption error, or its panic.
#[derive(Debug)]
pub(crate) enum Damage {
    /// sled returned an error that means its files are damaged.
    Error {
        /// What was being done.
        operation: &'static str,
        /// sled's error.
        source: sled::Error,
    },
    /// sled panicked.
    Panic {
        /// What was being done.
        operation: &'static str,
        /// The panic's message.
        message: String,
    },
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Damage::Error { operation, source } => {
                write!(f, "sled failed while {operation}: {source}")
            }
            Damage::Panic { operation, message } => {
                write!(f, "sled panicked while {operation}: {message}")
            }
        }
    }
}

thread_local! {
    /// True while this thread runs a [`guarded`] sled call: the panic hook stays quiet.
    static IN_GUARDED_CALL: Cell<bool> = const { Cell::new(false) };
}

/// Runs a sled call, turning a panic into `Err(message)`. The panic is not printed: the caller
/// reports it (once, as a value or a log line). The process's panic hook is wrapped once, so
/// that it stays quiet on this thread during the call and prints every other panic as before.
pub(crate) fn guarded<T>(call: impl FnOnce() -> T) -> Result<T, String> {
    static QUIET_HOOK: std::sync::Once = std::sync::Once::new();
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !IN_GUARDED_CALL.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let outer = IN_GUARDED_CALL.with(|flag| flag.replace(true));
    let result = std::panic::catch_unwind(AssertUnwindSafe(call));
    IN_GUARDED_CALL.with(|flag| flag.set(outer));
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|message| message.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".to_string())
    })
}

/// True if sled's error means its files are damaged (rather than, say, unreadable for lack of
/// permission, which moving them aside would not cure).
pub(crate) fn is_damage(error: &sled::Error) -> bool {
    use std::io::ErrorKind;
    match error {
        sled::Error::Corruption { .. }
        | sled::Error::ReportableBug(_)
        | sled::Error::Unsupported(_) => true,
        sled::Error::Io(error) => matches!(
            error.kind(),
            ErrorKind::UnexpectedEof | ErrorKind::InvalidData | ErrorKind::NotFound
        ),
        sled::Error::CollectionNotFound(_) => false,
    }
}

/// Drops the handle of a damaged cache, on a thread of its own: sled's drop flushes and joins its
/// flusher thread, which may panic (caught) or, on damaged state, never end (then the handle is
/// abandoned after `wait`; it writes only into the directory about to be moved aside).
pub(crate) fn release(db: sled::Db, wait: Duration) {
    let (done, finished) = std::sync::mpsc::channel();
    let dropper = std::thread::Builder::new()
        .name("damaged cache release".into())
        .spawn(move || {
            let _ = guarded(move || drop(db));
            let _ = done.send(());
        });
    if dropper.is_ok() {
        let _ = finished.recv_timeout(wait);
    }
}

/// Waits (at most `wait`) until no handle holds sled's lock on `path`, so that a damaged cache is
/// moved only once nothing writes into it any more.
#[allow(unsafe_code)] // one libc call (flock), SAFETY note inside
pub(crate) fn wait_for_release(path: &Path, wait: Duration) {
    use std::os::fd::AsRawFd;
    let Ok(file) = std::fs::File::open(path.join("db")) else {
        return;
    };
    let deadline = std::time::Instant::now() + wait;
    loop {
        // SAFETY: flock on a file descriptor this function owns; no memory is shared.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            // Closing the file below releases this probe's lock.
            return;
        }
        if std::time::Instant::now() >= deadline {
            debug!(cache = %path.display(), "damaged policy cache still locked by its old handle: moving it anyway");
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Renames the cache directory to `<name>.damaged-<unix seconds>` (with `-2`, `-3`, ... if that
/// exists) beside it; returns the new path, or the path it tried and the OS error.
pub(crate) fn set_aside(path: &Path) -> Result<PathBuf, (PathBuf, std::io::Error)> {
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |elapsed| elapsed.as_secs());
    let name = path.file_name().map_or_else(
        || "cache".into(),
        |name| name.to_string_lossy().into_owned(),
    );
    let mut attempt = 1;
    loop {
        let suffix = if attempt == 1 {
            String::new()
        } else {
            format!("-{attempt}")
        };
        let aside = path.with_file_name(format!("{name}.damaged-{seconds}{suffix}"));
        if aside.exists() {
            attempt += 1;
            continue;
        }
        return std::fs::rename(path, &aside)
            .map(|()| aside.clone())
            .map_err(|error| (aside, error));
    }
}
