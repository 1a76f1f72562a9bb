//! The sled policy cache (design.md §7): one entry per (run namespace, curriculum prefix), holding the
//! node's result and its encoded child policy.
//!
//! - The namespace is a hash of everything that changes a node's result (see [`Namespace::of`]).
//! - Entries are written once: the first writer wins (`compare_and_swap` against "absent").
//! - Entries are validated on read (magic, format version, CRC-32, policy length, the numbers
//!   against the bounds every result must meet, [`NodeResult::validate`], and the child policy
//!   against the run's task set, [`check_child_policy`]: it decodes and is one the domain's learner
//!   can produce); an invalid entry is reported as such ([`InvalidEntry`]) and replaced by the
//!   recomputed one, never trusted. A read that sled fails (an error or a panic) is an invalid
//!   entry too.
//! - A damaged store is set aside, not fatal: [`PolicyCache::open`] opens sled and reads every
//!   entry once; if sled reports corruption or panics (sled 0.34 panics on some damaged files),
//!   the directory is renamed to `<dir>.damaged-<unix seconds>` (kept for inspection), one WARN
//!   line says what was found and where the copy went, and the run continues on a fresh cache —
//!   with the same results, since every entry is a pure function of the run's settings. sled's
//!   panics inside the cache's calls are caught and reported as values, not printed.
//! - Policies are compressed by the policy codec before they get here.
//! - Writes become durable by group commit: [`PolicyCache::flush_if_due`] flushes (one fsync,
//!   ~0.1 ms here) when the last flush is [`FLUSH_INTERVAL`] old, so one fsync covers every result
//!   stored in that window; [`PolicyCache::flush`] flushes now (end of a search, shutdown). A
//!   crash loses at most the results of the last window, which a resumed run recomputes —
//!   identically, since results are deterministic (design.md §6). Flushing every batch instead cost
//!   ~0.1 ms per node of a depth-first search, more than everything else the driver does.
//!
//! Entry layout (little endian): `b"CRSN"`, u16 format version, u32 CRC-32 of everything after it,
//! f64 score, f64 policy change, u64 source steps, u64 source episodes, u64 target steps,
//! u64 target episodes, u32 capped configurations, u64 policy length, policy bytes, then, only for
//! a result with a score standard error (K ≥ 2 scorings, design.md §5.1), that f64. The declared
//! policy length tells the two apart: 0 bytes after the policy mean no standard error, 8 bytes are
//! it, any other count is [`InvalidEntry::PolicyLength`]. So a K = 1 entry is byte for byte what it
//! was before repeated scoring existed, and older entries read as they did (the format version
//! stays 1); K is part of the hashed settings, so K = 1 and K ≥ 2 entries never share a namespace.

use std::cell::Cell;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use cursus_common::curriculum::Curriculum;
use cursus_common::domain::policy_check::{check_child_policy, ChildPolicyError};
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::{hex, TaskSet};
use serde::Serialize;
use sha2::{Digest, Sha256};
use tracing::{debug, info, warn};

use cursus_common::node_result::{NodeRecord, NodeResult};

const MAGIC: &[u8; 4] = b"CRSN";
/// Version of the entry layout; part of every namespace.
pub const CACHE_FORMAT_VERSION: u16 = 1;
const HEADER_BYTES: usize = 4 + 2 + 4;
const RESULT_BYTES: usize = 8 * 6 + 4 + 8;
/// The optional score standard error after the policy bytes.
const STDERR_BYTES: usize = 8;

/// The part of the key shared by every node of one run configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Namespace(pub [u8; 16]);

impl Namespace {
    /// Hash of domain, task set (digest), evaluation settings, run seed and cache format version.
    pub fn of(task_set: &TaskSet, settings: &EvaluationSettings, run_seed: u64) -> Self {
        #[derive(Serialize)]
        struct Identity<'a> {
            format_version: u16,
            domain: &'static str,
            task_set_digest: &'a str,
            settings: &'a EvaluationSettings,
            run_seed: u64,
        }
        let identity = Identity {
            format_version: CACHE_FORMAT_VERSION,
            domain: task_set.kind.name(),
            task_set_digest: &task_set.digest,
            settings,
            run_seed,
        };
        let json = serde_json::to_vec(&identity).expect("plain data serialises");
        let digest = Sha256::digest(&json);
        let mut bytes = [0u8; 16];
        bytes.copy_from_slice(&digest[..16]);
        Namespace(bytes)
    }
}

impl std::fmt::Display for Namespace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&hex(&self.0))
    }
}

/// What a read found.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup {
    /// A valid entry.
    Hit(NodeRecord),
    /// No entry.
    Miss,
    /// An entry that failed validation; it will be recomputed.
    Invalid(InvalidEntry),
}

/// Why a stored entry is not trusted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InvalidEntry {
    /// Shorter than the fixed part of the layout.
    #[error("entry is truncated")]
    Truncated,
    /// Not our magic bytes.
    #[error("entry has a wrong format tag")]
    WrongTag,
    /// Another layout version.
    #[error("entry has another format version")]
    OtherVersion,
    /// The CRC-32 differs.
    #[error("entry checksum does not match")]
    Checksum,
    /// The declared policy length differs from the bytes stored (beyond the optional 8 bytes of
    /// the score's standard error).
    #[error("entry policy length does not match")]
    PolicyLength,
    /// The numbers are out of bounds (e.g. a NaN score stored by an older version).
    #[error("entry holds an invalid result: {0}")]
    Numbers(cursus_common::node_result::InvalidResult),
    /// The child policy does not belong to the run's task set (it does not decode, or is of
    /// another kind or shape than the domain's learner produces; e.g. a worker's garbage stored
    /// by an older version).
    #[error("entry holds an invalid child policy: {0}")]
    Policy(ChildPolicyError),
    /// sled returned an error reading the entry (a damaged store).
    #[error("the store failed to read the entry")]
    StoreRead,
    /// sled panicked reading the entry (sled 0.34 panics on some damaged files).
    #[error("the store panicked reading the entry")]
    StorePanicked,
}

/// What a write did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteOutcome {
    /// The entry was stored.
    Written,
    /// A valid entry was there already (first writer wins); nothing changed.
    AlreadyPresent,
}

/// The longest a stored result waits for the flush that makes it durable (group commit).
pub const FLUSH_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// How long [`PolicyCache::open`] waits for a locked cache.
pub const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// How long a locked cache is retried before [`PolicyCache::open_waiting`] says, once, that it
/// waits for another process (shorter waits are this process's own handles letting go).
const WAITING_NOTICE_AFTER: std::time::Duration = std::time::Duration::from_secs(1);

/// A cache failure.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Another process (or a handle not yet released) holds the cache.
    #[error("the policy cache at {path} is in use by another process (waited {waited_seconds} s): stop it, wait longer (--cache-wait), or use another --cache-dir")]
    InUse {
        /// The directory.
        path: PathBuf,
        /// How long it was retried.
        waited_seconds: f64,
    },
    /// The directory (or a parent of it) could not be created: a file stands in its way, or a
    /// parent is not writable. Not a damaged cache: nothing is moved aside.
    #[error("cannot create the policy cache directory {path}: {source}; give a --cache-dir that can be created")]
    Create {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// sled could not open the directory.
    #[error("cannot open the policy cache at {path}: {source}")]
    Open {
        /// The directory.
        path: PathBuf,
        /// sled's error.
        source: sled::Error,
    },
    /// A read, write or flush failed.
    #[error("policy cache {operation} failed: {source}")]
    Store {
        /// What was being done.
        operation: &'static str,
        /// sled's error.
        source: sled::Error,
    },
    /// sled panicked during a write, flush or scan.
    #[error("policy cache {operation} failed: the store panicked: {message}")]
    Panicked {
        /// What was being done.
        operation: &'static str,
        /// The panic's message.
        message: String,
    },
    /// A damaged cache could not be moved out of the way.
    #[error("the policy cache at {path} is damaged ({found}), and moving it to {aside} failed: {source}; delete or move it by hand")]
    SetAside {
        /// The directory.
        path: PathBuf,
        /// What was wrong with it.
        found: String,
        /// Where it was to go.
        aside: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A fresh cache, opened where a damaged one was set aside, failed too.
    #[error("the policy cache at {path} was damaged and set aside, but a fresh cache there fails too: {found}")]
    FreshCacheFailed {
        /// The directory.
        path: PathBuf,
        /// What the fresh cache reported.
        found: String,
    },
}

/// What made a cache directory unusable: sled's corruption error, or its panic.
#[derive(Debug)]
enum Damage {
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

/// Size figures of the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    /// Entries stored.
    pub entries: u64,
    /// Sum of the encoded (compressed) policy bytes.
    pub policy_bytes: u64,
    /// What sled reports as its size on disk.
    pub disk_bytes: u64,
}

/// The policy cache, shared by the driver and the evaluators.
#[derive(Clone)]
pub struct PolicyCache {
    db: sled::Db,
    nodes: sled::Tree,
    path: PathBuf,
    /// When the last flush started (shared by clones).
    last_flush: Arc<std::sync::Mutex<std::time::Instant>>,
    /// True once a write is not yet covered by a flush (a flush with nothing to write still
    /// costs an fsync).
    unflushed: Arc<std::sync::atomic::AtomicBool>,
}

impl PolicyCache {
    /// Opens (or creates) the cache in directory `path`, and reads every entry once.
    ///
    /// sled locks its directory; a handle dropped a moment ago (even in this process: sled's
    /// flusher thread lets go up to half a second later) still holds the lock, so a locked cache is
    /// retried for up to [`LOCK_WAIT`] before the error says it is in use.
    ///
    /// A damaged cache (sled reports corruption, or panics, while opening or reading it) is moved
    /// to `<path>.damaged-<unix seconds>` once its handle is released, reported in one WARN line,
    /// and replaced by a fresh, empty cache.
    pub fn open(path: &Path) -> Result<Self, CacheError> {
        Self::open_waiting(path, LOCK_WAIT)
    }

    /// As [`PolicyCache::open`], but retries a locked cache for up to `lock_wait` (at least
    /// [`LOCK_WAIT`]), so that runs sharing one cache take turns: once the cache has been locked
    /// for a second, one INFO line (`policy cache in use by another process: waiting`) says so.
    pub fn open_waiting(path: &Path, lock_wait: std::time::Duration) -> Result<Self, CacheError> {
        let lock_wait = lock_wait.max(LOCK_WAIT);
        // Created here, so that a directory that cannot be is reported as what it is (sled's
        // error for it can read as damage).
        std::fs::create_dir_all(path).map_err(|source| CacheError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let damage = match Self::open_and_scan(path, lock_wait)? {
            Ok(cache) => return Ok(cache),
            Err(damage) => damage,
        };
        let found = damage.to_string();
        let aside = set_aside(path).map_err(|(aside, source)| CacheError::SetAside {
            path: path.to_path_buf(),
            found: found.clone(),
            aside,
            source,
        })?;
        warn!(
            cache = %path.display(),
            found = %found,
            damaged_copy = %aside.display(),
            "damaged policy cache moved aside: continuing with a fresh cache"
        );
        Self::open_and_scan(path, lock_wait)?.map_err(|damage| CacheError::FreshCacheFailed {
            path: path.to_path_buf(),
            found: damage.to_string(),
        })
    }

    /// Opens sled at `path` and reads every tree through; `Ok(Err(..))` if the files are damaged.
    /// The handle of a damaged cache is released (or, if sled hangs, abandoned) before returning.
    fn open_and_scan(
        path: &Path,
        lock_wait: std::time::Duration,
    ) -> Result<Result<Self, Damage>, CacheError> {
        let open_error = |source| CacheError::Open {
            path: path.to_path_buf(),
            source,
        };
        let started = std::time::Instant::now();
        let deadline = started + lock_wait;
        let mut noticed = false;
        let opened = loop {
            match guarded(|| sled::Config::new().path(path).open()) {
                Err(message) => {
                    break Err(Damage::Panic {
                        operation: "opening",
                        message,
                    })
                }
                Ok(Ok(db)) => break Ok(db),
                Ok(Err(sled::Error::Io(error)))
                    if error.to_string().contains("could not acquire lock")
                        && std::time::Instant::now() < deadline =>
                {
                    if !noticed && started.elapsed() >= WAITING_NOTICE_AFTER {
                        noticed = true;
                        info!(
                            cache = %path.display(),
                            wait_seconds = lock_wait.as_secs_f64(),
                            "policy cache in use by another process: waiting"
                        );
                    }
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                Ok(Err(sled::Error::Io(error)))
                    if error.to_string().contains("could not acquire lock") =>
                {
                    return Err(CacheError::InUse {
                        path: path.to_path_buf(),
                        waited_seconds: lock_wait.as_secs_f64(),
                    })
                }
                Ok(Err(error)) if is_damage(&error) => {
                    break Err(Damage::Error {
                        operation: "opening",
                        source: error,
                    })
                }
                Ok(Err(error)) => return Err(open_error(error)),
            }
        };
        let db = match opened {
            Ok(db) => db,
            Err(damage) => {
                wait_for_release(path);
                return Ok(Err(damage));
            }
        };
        let scanned = guarded(|| -> Result<sled::Tree, sled::Error> {
            for name in db.tree_names() {
                for item in db.open_tree(name)?.iter() {
                    item?;
                }
            }
            db.open_tree("nodes")
        });
        let damage = match scanned {
            Ok(Ok(nodes)) => {
                return Ok(Ok(Self {
                    db,
                    nodes,
                    path: path.to_path_buf(),
                    last_flush: Arc::new(std::sync::Mutex::new(std::time::Instant::now())),
                    unflushed: Arc::new(std::sync::atomic::AtomicBool::new(false)),
                }))
            }
            Ok(Err(error)) if is_damage(&error) => Damage::Error {
                operation: "reading every entry",
                source: error,
            },
            Ok(Err(error)) => return Err(open_error(error)),
            Err(message) => Damage::Panic {
                operation: "reading every entry",
                message,
            },
        };
        release(db);
        wait_for_release(path);
        Ok(Err(damage))
    }

    /// The cache directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads and validates the entry of `node` in `namespace`, the namespace of `task_set`'s run
    /// (its child policy must belong to `task_set`).
    ///
    /// An entry that sled fails to read (an error, or a panic) is [`Lookup::Invalid`]: it is
    /// recomputed like any other invalid entry.
    pub fn get(
        &self,
        namespace: Namespace,
        node: &Curriculum,
        task_set: &TaskSet,
    ) -> Result<Lookup, CacheError> {
        let value = match guarded(|| self.nodes.get(key(namespace, node))) {
            Ok(Ok(value)) => value,
            Ok(Err(error)) => {
                debug!(cache = %self.path.display(), %error, "cache entry read failed");
                return Ok(Lookup::Invalid(InvalidEntry::StoreRead));
            }
            Err(message) => {
                debug!(cache = %self.path.display(), message, "cache entry read panicked");
                return Ok(Lookup::Invalid(InvalidEntry::StorePanicked));
            }
        };
        Ok(match value {
            None => Lookup::Miss,
            Some(bytes) => match checked_entry(&bytes, task_set) {
                Ok(record) => Lookup::Hit(record),
                Err(reason) => Lookup::Invalid(reason),
            },
        })
    }

    /// Stores `record` for `node` unless a valid entry exists (first writer wins); an invalid
    /// entry (as [`PolicyCache::get`] checks it against `task_set`) is replaced. The caller has
    /// checked `record` itself.
    pub fn put(
        &self,
        namespace: Namespace,
        node: &Curriculum,
        record: &NodeRecord,
        task_set: &TaskSet,
    ) -> Result<WriteOutcome, CacheError> {
        let key = key(namespace, node);
        let value = encode_entry(record);
        let store_error = |source| CacheError::Store {
            operation: "write",
            source,
        };
        let mut expected: Option<sled::IVec> = None;
        loop {
            let swapped = guarded(|| {
                self.nodes
                    .compare_and_swap(&key, expected.clone(), Some(value.as_slice()))
            })
            .map_err(|message| CacheError::Panicked {
                operation: "write",
                message,
            })?;
            match swapped.map_err(store_error)? {
                Ok(()) => {
                    self.unflushed
                        .store(true, std::sync::atomic::Ordering::Release);
                    return Ok(WriteOutcome::Written);
                }
                Err(conflict) => match conflict.current {
                    Some(current) if checked_entry(&current, task_set).is_ok() => {
                        return Ok(WriteOutcome::AlreadyPresent)
                    }
                    current => expected = current,
                },
            }
        }
    }

    /// Makes every write so far durable if the last flush is [`FLUSH_INTERVAL`] old; returns
    /// whether it flushed.
    pub async fn flush_if_due(&self) -> Result<bool, CacheError> {
        let due = self.last_flush.lock().expect("flush clock").elapsed() >= FLUSH_INTERVAL;
        if due {
            self.flush().await?;
        }
        Ok(due)
    }

    /// Makes every write so far durable, now (nothing to do if no write happened since the last
    /// flush).
    pub async fn flush(&self) -> Result<(), CacheError> {
        *self.last_flush.lock().expect("flush clock") = std::time::Instant::now();
        // Cleared before flushing: a write racing with this flush sets it again.
        if !self
            .unflushed
            .swap(false, std::sync::atomic::Ordering::AcqRel)
        {
            return Ok(());
        }
        self.db
            .flush_async()
            .await
            .map(|_| ())
            .map_err(|source| CacheError::Store {
                operation: "flush",
                source,
            })
    }

    /// Entry count, policy bytes and disk size.
    pub fn stats(&self) -> Result<CacheStats, CacheError> {
        let mut entries = 0;
        let mut policy_bytes = 0;
        for item in self.nodes.iter() {
            let (_, value) = item.map_err(|source| CacheError::Store {
                operation: "scan",
                source,
            })?;
            entries += 1;
            policy_bytes += stored_policy_length(&value);
        }
        let disk_bytes = self.db.size_on_disk().map_err(|source| CacheError::Store {
            operation: "size",
            source,
        })?;
        Ok(CacheStats {
            entries,
            policy_bytes,
            disk_bytes,
        })
    }

    /// Overwrites the entry of `node` with `record`, valid or not, whatever was there (tests use
    /// it to store what an older version stored).
    #[doc(hidden)]
    pub fn overwrite_record(
        &self,
        namespace: Namespace,
        node: &Curriculum,
        record: &NodeRecord,
    ) -> Result<(), CacheError> {
        self.overwrite_raw(namespace, node, &encode_entry(record))
    }

    /// Overwrites the raw bytes of an entry (tests use it to simulate corruption on disk).
    #[doc(hidden)]
    pub fn overwrite_raw(
        &self,
        namespace: Namespace,
        node: &Curriculum,
        bytes: &[u8],
    ) -> Result<(), CacheError> {
        self.unflushed
            .store(true, std::sync::atomic::Ordering::Release);
        self.nodes
            .insert(key(namespace, node), bytes)
            .map(|_| ())
            .map_err(|source| CacheError::Store {
                operation: "write",
                source,
            })
    }
}

thread_local! {
    /// True while this thread runs a [`guarded`] sled call: the panic hook stays quiet.
    static IN_GUARDED_CALL: Cell<bool> = const { Cell::new(false) };
}

/// Runs a sled call, turning a panic into `Err(message)`. The panic is not printed: the caller
/// reports it (once, as a value or a log line). The process's panic hook is wrapped once, so
/// that it stays quiet on this thread during the call and prints every other panic as before.
fn guarded<T>(call: impl FnOnce() -> T) -> Result<T, String> {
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
fn is_damage(error: &sled::Error) -> bool {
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
/// abandoned after [`LOCK_WAIT`]; it writes only into the directory about to be moved aside).
fn release(db: sled::Db) {
    let (done, finished) = std::sync::mpsc::channel();
    let dropper = std::thread::Builder::new()
        .name("damaged cache release".into())
        .spawn(move || {
            let _ = guarded(move || drop(db));
            let _ = done.send(());
        });
    if dropper.is_ok() {
        let _ = finished.recv_timeout(LOCK_WAIT);
    }
}

/// Waits (at most [`LOCK_WAIT`]) until no handle holds sled's lock on `path`, so that a damaged
/// cache is moved only once nothing writes into it any more.
#[allow(unsafe_code)] // one libc call (flock), SAFETY note inside
fn wait_for_release(path: &Path) {
    use std::os::fd::AsRawFd;
    let Ok(file) = std::fs::File::open(path.join("db")) else {
        return;
    };
    let deadline = std::time::Instant::now() + LOCK_WAIT;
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
fn set_aside(path: &Path) -> Result<PathBuf, (PathBuf, std::io::Error)> {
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

fn key(namespace: Namespace, node: &Curriculum) -> Vec<u8> {
    let mut key = namespace.0.to_vec();
    key.extend_from_slice(&node.key_bytes());
    key
}

/// The policy length an entry declares (what is stored after its fixed part if it does not
/// declare one).
fn stored_policy_length(entry: &[u8]) -> u64 {
    let at = HEADER_BYTES + RESULT_BYTES - 8;
    match entry.get(at..at + 8) {
        Some(length) => u64::from_le_bytes(length.try_into().expect("8 bytes")),
        None => entry.len().saturating_sub(HEADER_BYTES + RESULT_BYTES) as u64,
    }
}

fn encode_entry(record: &NodeRecord) -> Vec<u8> {
    let result = &record.result;
    let mut body = Vec::with_capacity(RESULT_BYTES + record.policy.len() + STDERR_BYTES);
    body.extend_from_slice(&result.score.to_le_bytes());
    body.extend_from_slice(&result.policy_change.to_le_bytes());
    body.extend_from_slice(&result.source_steps.to_le_bytes());
    body.extend_from_slice(&result.source_episodes.to_le_bytes());
    body.extend_from_slice(&result.target_steps.to_le_bytes());
    body.extend_from_slice(&result.target_episodes.to_le_bytes());
    body.extend_from_slice(&result.capped_configurations.to_le_bytes());
    body.extend_from_slice(&(record.policy.len() as u64).to_le_bytes());
    body.extend_from_slice(&record.policy);
    if let Some(stderr) = result.score_stderr {
        body.extend_from_slice(&stderr.to_le_bytes());
    }
    let mut entry = Vec::with_capacity(HEADER_BYTES + body.len());
    entry.extend_from_slice(MAGIC);
    entry.extend_from_slice(&CACHE_FORMAT_VERSION.to_le_bytes());
    entry.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    entry.extend_from_slice(&body);
    entry
}

/// The record of a stored entry whose layout, numbers and child policy are all valid for `task_set`.
fn checked_entry(bytes: &[u8], task_set: &TaskSet) -> Result<NodeRecord, InvalidEntry> {
    let record = decode_entry(bytes)?;
    check_child_policy(&*task_set.tasks, &record.policy).map_err(InvalidEntry::Policy)?;
    Ok(record)
}

fn decode_entry(bytes: &[u8]) -> Result<NodeRecord, InvalidEntry> {
    if bytes.len() < HEADER_BYTES + RESULT_BYTES {
        return Err(InvalidEntry::Truncated);
    }
    if &bytes[..4] != MAGIC {
        return Err(InvalidEntry::WrongTag);
    }
    if u16::from_le_bytes([bytes[4], bytes[5]]) != CACHE_FORMAT_VERSION {
        return Err(InvalidEntry::OtherVersion);
    }
    let checksum = u32::from_le_bytes(bytes[6..10].try_into().expect("4 bytes"));
    let body = &bytes[HEADER_BYTES..];
    if crc32fast::hash(body) != checksum {
        return Err(InvalidEntry::Checksum);
    }
    let f64_at =
        |offset: usize| f64::from_le_bytes(body[offset..offset + 8].try_into().expect("8 bytes"));
    let u64_at =
        |offset: usize| u64::from_le_bytes(body[offset..offset + 8].try_into().expect("8 bytes"));
    let policy_length = u64_at(52);
    let rest = &body[RESULT_BYTES..];
    let (policy, score_stderr) = match (rest.len() as u64).checked_sub(policy_length) {
        Some(0) => (rest, None),
        Some(extra) if extra == STDERR_BYTES as u64 => {
            let (policy, stderr) = rest.split_at(rest.len() - STDERR_BYTES);
            let stderr = f64::from_le_bytes(stderr.try_into().expect("8 bytes"));
            (policy, Some(stderr))
        }
        _ => return Err(InvalidEntry::PolicyLength),
    };
    let result = NodeResult {
        score: f64_at(0),
        score_stderr,
        policy_change: f64_at(8),
        source_steps: u64_at(16),
        source_episodes: u64_at(24),
        target_steps: u64_at(32),
        target_episodes: u64_at(40),
        capped_configurations: u32::from_le_bytes(body[48..52].try_into().expect("4 bytes")),
    };
    result.validate().map_err(InvalidEntry::Numbers)?;
    Ok(NodeRecord {
        result,
        policy: Arc::new(policy.to_vec()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::agent::codec::{encode_policy, Policy};
    use cursus_common::domain::DomainKind;
    use cursus_common::testing::sample_result;

    /// A task set whose child policies are any opaque policy (an external domain's).
    fn tasks() -> TaskSet {
        TaskSet::shipped(DomainKind::External)
    }

    /// The encoded opaque policy of `payload`.
    fn opaque(payload: &[u8]) -> Arc<Vec<u8>> {
        Arc::new(encode_policy(&Policy::Opaque(payload.to_vec())))
    }

    fn record(score: f64) -> NodeRecord {
        NodeRecord {
            result: sample_result(score),
            policy: opaque(&[1, 2, 3, 4, 5]),
        }
    }

    #[test]
    fn round_trip_first_writer_wins_and_namespaces_separate() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([1; 16]);
        let node = Curriculum::from_tasks(vec![2, 0]).unwrap();
        assert_eq!(cache.get(ns, &node, &tasks()).unwrap(), Lookup::Miss);
        assert_eq!(
            cache.put(ns, &node, &record(1.5), &tasks()).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(
            cache.put(ns, &node, &record(9.0), &tasks()).unwrap(),
            WriteOutcome::AlreadyPresent
        );
        assert_eq!(
            cache.get(ns, &node, &tasks()).unwrap(),
            Lookup::Hit(record(1.5))
        );
        assert_eq!(
            cache.get(Namespace([2; 16]), &node, &tasks()).unwrap(),
            Lookup::Miss
        );
        let stats = cache.stats().unwrap();
        assert_eq!(
            (stats.entries, stats.policy_bytes),
            (1, record(1.5).policy.len() as u64)
        );
    }

    #[test]
    fn corrupt_entries_are_detected_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([3; 16]);
        let node = Curriculum::root();
        cache.put(ns, &node, &record(2.0), &tasks()).unwrap();
        let mut bytes = encode_entry(&record(2.0));
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        cache.overwrite_raw(ns, &node, &bytes).unwrap();
        assert_eq!(
            cache.get(ns, &node, &tasks()).unwrap(),
            Lookup::Invalid(InvalidEntry::Checksum)
        );
        cache.overwrite_raw(ns, &node, b"CRSN").unwrap();
        assert_eq!(
            cache.get(ns, &node, &tasks()).unwrap(),
            Lookup::Invalid(InvalidEntry::Truncated)
        );
        assert_eq!(
            cache.put(ns, &node, &record(3.0), &tasks()).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(
            cache.get(ns, &node, &tasks()).unwrap(),
            Lookup::Hit(record(3.0))
        );
    }

    #[test]
    fn a_stored_record_with_invalid_numbers_is_recomputed_not_trusted() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([5; 16]);
        let node = Curriculum::from_tasks(vec![1]).unwrap();
        // Written with the cache API, as a version without validation stored a worker's NaN.
        for poison in [
            record(f64::NAN),
            record(f64::INFINITY),
            NodeRecord {
                result: NodeResult {
                    target_steps: u64::MAX,
                    ..record(1.0).result
                },
                ..record(1.0)
            },
        ] {
            cache
                .overwrite_raw(ns, &node, &encode_entry(&poison))
                .unwrap();
            let lookup = cache.get(ns, &node, &tasks()).unwrap();
            assert!(matches!(lookup, Lookup::Invalid(_)), "{lookup:?}");
            // The recomputed record replaces it (an invalid entry is no first writer).
            assert_eq!(
                cache.put(ns, &node, &record(4.0), &tasks()).unwrap(),
                WriteOutcome::Written
            );
            assert_eq!(
                cache.get(ns, &node, &tasks()).unwrap(),
                Lookup::Hit(record(4.0))
            );
        }
    }

    #[test]
    fn a_stored_record_whose_policy_does_not_belong_to_the_task_set_is_recomputed() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([6; 16]);
        let node = Curriculum::from_tasks(vec![0]).unwrap();
        let block_dude = TaskSet::shipped(DomainKind::BlockDude);
        let real = encode_policy(&Policy::TileWeights(Default::default()));
        let mut flipped = real.clone();
        let last_payload_byte = flipped.len() - 5; // before the Adler-32 trailer
        flipped[last_payload_byte] ^= 0x01;
        // Written with the cache API, as a version that did not check policies stored a worker's
        // bytes: valid numbers, a valid record, a policy that does not decode or is not Block Dude's.
        for (policy, expected) in [
            (b"garbage".to_vec(), "does not decode"),
            (Vec::new(), "does not decode"),
            (flipped, "does not decode"),
            (opaque(&[1, 2, 3]).to_vec(), "of kind opaque"),
        ] {
            let poisoned = NodeRecord {
                policy: Arc::new(policy),
                ..record(1.0)
            };
            cache
                .overwrite_raw(ns, &node, &encode_entry(&poisoned))
                .unwrap();
            match cache.get(ns, &node, &block_dude).unwrap() {
                Lookup::Invalid(InvalidEntry::Policy(error)) => {
                    assert!(error.to_string().contains(expected), "{error}")
                }
                other => panic!("{other:?}"),
            }
            // The recomputed record replaces it (an invalid entry is no first writer).
            let recomputed = NodeRecord {
                policy: Arc::new(real.clone()),
                ..record(4.0)
            };
            assert_eq!(
                cache.put(ns, &node, &recomputed, &block_dude).unwrap(),
                WriteOutcome::Written
            );
            assert_eq!(
                cache.get(ns, &node, &block_dude).unwrap(),
                Lookup::Hit(recomputed)
            );
        }
    }

    /// The layout of the module header, written out by hand: the entry of a result without a
    /// standard error is exactly this (what every entry was before design.md §5.1).
    fn layout(record: &NodeRecord, stderr: Option<f64>) -> Vec<u8> {
        let result = &record.result;
        let mut body = Vec::new();
        for value in [result.score, result.policy_change] {
            body.extend(value.to_le_bytes());
        }
        for value in [
            result.source_steps,
            result.source_episodes,
            result.target_steps,
            result.target_episodes,
        ] {
            body.extend(value.to_le_bytes());
        }
        body.extend(result.capped_configurations.to_le_bytes());
        body.extend((record.policy.len() as u64).to_le_bytes());
        body.extend(record.policy.iter());
        if let Some(stderr) = stderr {
            body.extend(stderr.to_le_bytes());
        }
        let mut entry = b"CRSN".to_vec();
        entry.extend(1u16.to_le_bytes());
        entry.extend(crc32fast::hash(&body).to_le_bytes());
        entry.extend(body);
        entry
    }

    #[test]
    fn a_standard_error_is_kept_in_eight_bytes_after_the_policy_and_only_then() {
        let once = record(1.5);
        assert_eq!(
            encode_entry(&once),
            layout(&once, None),
            "K = 1 is unchanged"
        );
        let repeated = NodeRecord {
            result: NodeResult {
                score_stderr: Some(0.625),
                ..once.result
            },
            ..once.clone()
        };
        let bytes = encode_entry(&repeated);
        assert_eq!(bytes, layout(&repeated, Some(0.625)));
        assert_eq!(bytes.len(), encode_entry(&once).len() + 8);
        assert_eq!(decode_entry(&bytes), Ok(repeated.clone()));

        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let (ns, node) = (Namespace([7; 16]), Curriculum::from_tasks(vec![1]).unwrap());
        cache.put(ns, &node, &repeated, &tasks()).unwrap();
        assert_eq!(
            cache.get(ns, &node, &tasks()).unwrap(),
            Lookup::Hit(repeated.clone())
        );
        assert_eq!(
            cache.stats().unwrap().policy_bytes,
            repeated.policy.len() as u64
        );
        // An entry of the old layout (written by hand) reads as before.
        cache
            .overwrite_raw(ns, &node, &layout(&once, None))
            .unwrap();
        assert_eq!(cache.get(ns, &node, &tasks()).unwrap(), Lookup::Hit(once));
    }

    #[test]
    fn trailing_bytes_other_than_a_standard_error_and_a_bad_one_are_refused() {
        let once = record(1.5);
        for extra in [1usize, 7, 9, 16] {
            let mut entry = layout(&once, None);
            let body_start = HEADER_BYTES;
            entry.extend(std::iter::repeat_n(0u8, extra));
            let checksum = crc32fast::hash(&entry[body_start..]);
            entry[6..10].copy_from_slice(&checksum.to_le_bytes());
            assert_eq!(
                decode_entry(&entry),
                Err(InvalidEntry::PolicyLength),
                "{extra}"
            );
        }
        let negative = layout(&once, Some(-1.0));
        assert!(matches!(
            decode_entry(&negative),
            Err(InvalidEntry::Numbers(error)) if error.field == "score_stderr"
        ));
    }

    #[test]
    fn the_invalid_numbers_of_an_entry_are_named() {
        let lookup = decode_entry(&encode_entry(&record(f64::NAN))).unwrap_err();
        assert!(lookup.to_string().contains("`score`"), "{lookup}");
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;
        use proptest::test_runner::Config;

        fn config() -> Config {
            cursus_common::testing::proptest_config(256, 0x0c5e_ed01)
        }

        prop_compose! {
            fn any_record()(
                result in cursus_common::testing::any_result(),
                policy in proptest::collection::vec(any::<u8>(), 0..64),
            ) -> NodeRecord {
                NodeRecord {
                    result,
                    policy: Arc::new(policy),
                }
            }
        }

        proptest! {
            #![proptest_config(config())]

            /// Any bytes: no panic, and whatever decodes is a valid record.
            #[test]
            fn arbitrary_bytes_decode_to_a_valid_record_or_a_typed_error(
                bytes in proptest::collection::vec(any::<u8>(), 0..160),
            ) {
                if let Ok(record) = decode_entry(&bytes) {
                    prop_assert_eq!(record.result.validate(), Ok(()));
                }
            }

            /// Any record, stored and maybe damaged in one byte: it comes back unchanged if its
            /// numbers are valid and it is intact, and is refused otherwise.
            #[test]
            fn stored_records_come_back_exactly_or_are_refused(
                record in any_record(),
                damage in proptest::option::of((any::<proptest::sample::Index>(), 1..=255u8)),
            ) {
                let mut bytes = encode_entry(&record);
                if let Some((at, mask)) = damage {
                    let at = at.index(bytes.len());
                    bytes[at] ^= mask;
                }
                match (decode_entry(&bytes), damage) {
                    (Ok(decoded), None) => prop_assert_eq!(decoded, record),
                    (Ok(decoded), Some(_)) => prop_assert_eq!(decoded.result.validate(), Ok(())),
                    (Err(InvalidEntry::Numbers(_)), None) => {
                        prop_assert!(record.result.validate().is_err());
                    }
                    (Err(error), None) => prop_assert!(false, "intact entry refused: {error}"),
                    (Err(_), Some(_)) => {}
                }
            }
        }
    }

    #[test]
    fn a_directory_that_cannot_be_created_is_reported_as_such_and_nothing_moved() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain-file");
        std::fs::write(&file, b"not a directory").unwrap();
        for path in [file.join("cache"), file.clone()] {
            let error = match PolicyCache::open(&path) {
                Err(error) => error,
                Ok(_) => panic!("{} opened", path.display()),
            };
            assert!(
                matches!(&error, CacheError::Create { path: named, .. } if *named == path),
                "{error:?}"
            );
            let message = error.to_string();
            assert!(
                message.starts_with(&format!(
                    "cannot create the policy cache directory {}: ",
                    path.display()
                )) && !message.contains("damaged"),
                "{message}"
            );
        }
        // Nothing was moved aside: the directory holds the file alone, unchanged.
        let entries: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(entries.len(), 1);
        assert_eq!(std::fs::read(&file).unwrap(), b"not a directory");
    }

    #[test]
    fn a_cache_released_a_moment_later_is_opened_after_waiting() {
        let dir = tempfile::tempdir().unwrap();
        let first = PolicyCache::open(dir.path()).unwrap();
        first
            .put(
                Namespace([4; 16]),
                &Curriculum::root(),
                &record(1.0),
                &tasks(),
            )
            .unwrap();
        let releaser = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(300));
            drop(first);
        });
        let second = PolicyCache::open(dir.path()).expect("opened once the first handle let go");
        releaser.join().unwrap();
        assert_eq!(
            second
                .get(Namespace([4; 16]), &Curriculum::root(), &tasks())
                .unwrap(),
            Lookup::Hit(record(1.0))
        );
    }

    /// sled's default log segment size, in bytes.
    const SEGMENT_BYTES: usize = 512 * 1024;

    /// A sled store of 220 values of 8000 bytes (1.8 MB of values, which sled lays out over nine
    /// or ten segments), written through sled itself and closed; returns the segment count.
    fn filled_store(dir: &Path) -> usize {
        let db = sled::Config::new().path(dir).open().unwrap();
        let nodes = db.open_tree("nodes").unwrap();
        let mut rng = cursus_common::rng::Rng::new(5);
        for index in 0..220u64 {
            let value: Vec<u8> = (0..8000).map(|_| rng.next_u64() as u8).collect();
            nodes.insert(index.to_be_bytes(), value).unwrap();
        }
        db.flush().unwrap();
        drop((nodes, db));
        wait_for_release(dir);
        let size = std::fs::metadata(dir.join("db")).unwrap().len() as usize;
        size.div_ceil(SEGMENT_BYTES)
    }

    /// sled 0.34 panics while opening some logs with a damaged segment header ("tried to
    /// serialize Uninitialized"). Which segments do depends on how sled's IO threads laid the
    /// log out, which differs from run to run (4 to 7 of the 9 or 10 segments after the first,
    /// in each of nine runs here, idle and loaded), so each segment header after the first is
    /// damaged in turn, each on a fresh copy of one filled store. Every open gives a usable
    /// cache; at least one finds the damage and sets the store aside, with its files kept, and
    /// continues on a fresh, empty cache.
    #[test]
    fn a_store_whose_segment_header_is_damaged_is_set_aside_or_read() {
        let root = tempfile::tempdir().unwrap();
        let filled = root.path().join("filled");
        let segments = filled_store(&filled);
        assert!(segments >= 4, "{segments} segments");
        let mut set_aside = 0;
        for segment in 1..segments {
            let name = format!("segment-{segment}");
            let copy = root.path().join(&name);
            std::fs::create_dir_all(&copy).unwrap();
            for file in ["conf", "db"] {
                std::fs::copy(filled.join(file), copy.join(file)).unwrap();
            }
            let mut bytes = std::fs::read(copy.join("db")).unwrap();
            bytes[segment * SEGMENT_BYTES] ^= 1 << 3;
            std::fs::write(copy.join("db"), bytes).unwrap();

            let cache = PolicyCache::open(&copy).expect("a usable cache");
            let asides: Vec<PathBuf> = std::fs::read_dir(root.path())
                .unwrap()
                .map(|entry| entry.unwrap().path())
                .filter(|path| {
                    path.file_name().is_some_and(|file| {
                        file.to_string_lossy()
                            .starts_with(&format!("{name}.damaged-"))
                    })
                })
                .collect();
            match asides.as_slice() {
                [] => {}
                [aside] => {
                    set_aside += 1;
                    assert!(aside.join("db").is_file(), "the damaged files are kept");
                    assert_eq!(cache.nodes.len(), 0, "the fresh cache is empty");
                }
                _ => panic!("segment {segment}: set aside more than once: {asides:?}"),
            }
        }
        assert!(
            set_aside >= 1,
            "no damaged segment header of {segments} was noticed"
        );
    }
}
