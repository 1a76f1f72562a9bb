//! [`PolicyCache`]: the sled store (design.md §7), the [`PolicyStore`] every command uses.
//!
//! - Entries are written once: the first valid writer wins (`compare_and_swap` against what was
//!   read, retried while that is absent or invalid); entries are checked as `entry.rs` says. A
//!   read that sled fails (an error or a panic) is an invalid entry too.
//! - A damaged store is set aside, not fatal (`sled_damage.rs`).
//! - Writes become durable by group commit: [`PolicyStore::flush_if_due`] flushes (one fsync,
//!   ~0.1 ms here) when the last flush is [`FLUSH_INTERVAL`] old, so one fsync covers every result
//!   stored in that window; [`PolicyStore::flush`] flushes now (end of a search, shutdown). A
//!   crash loses at most the results of the last window, which a resumed run recomputes —
//!   identically, since results are deterministic (design.md §6). Flushing every batch instead cost
//!   ~0.1 ms per node of a depth-first search, more than everything else the driver does.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cursus_common::curriculum::Curriculum;
use cursus_common::node_result::NodeRecord;
use cursus_common::task_set::TaskSet;
use tracing::{debug, info, warn};

use crate::entry::{encode_entry, is_kept, stored_policy_length, InvalidEntry};
use crate::error::CacheError;
use crate::namespace::{EntryKey, Namespace};
use crate::sled_damage::{guarded, is_damage, release, set_aside, wait_for_release, Damage};
use crate::store::{CacheStats, Lookup, PolicyStore, StoreFuture, WriteOutcome};

/// The longest a stored result waits for the flush that makes it durable (group commit).
pub const FLUSH_INTERVAL: std::time::Duration = std::time::Duration::from_millis(100);

/// How long [`PolicyCache::open`] waits for a locked cache.
pub const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// How long a locked cache is retried before [`PolicyCache::open_waiting`] says, once, that it
/// waits for another process (shorter waits are this process's own handles letting go).
const WAITING_NOTICE_AFTER: std::time::Duration = std::time::Duration::from_secs(1);

/// The sled policy cache; its clones share one store (the driver and the evaluators hold one each).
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
                wait_for_release(path, LOCK_WAIT);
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
        release(db, LOCK_WAIT);
        wait_for_release(path, LOCK_WAIT);
        Ok(Err(damage))
    }

    /// The cache directory.
    pub fn path(&self) -> &Path {
        &self.path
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
            .insert(namespace.key(node).as_bytes(), bytes)
            .map(|_| ())
            .map_err(|source| CacheError::Store {
                operation: "write",
                source,
            })
    }
}

impl PolicyStore for PolicyCache {
    /// An entry that sled fails to read (an error, or a panic) is [`Lookup::Invalid`]: it is
    /// recomputed like any other invalid entry.
    fn get(&self, key: &EntryKey, task_set: &TaskSet) -> Result<Lookup, CacheError> {
        let value = match guarded(|| self.nodes.get(key.as_bytes())) {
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
        Ok(Lookup::of(value.as_deref(), task_set))
    }

    fn put(
        &self,
        key: &EntryKey,
        record: &NodeRecord,
        task_set: &TaskSet,
    ) -> Result<WriteOutcome, CacheError> {
        let value = encode_entry(record);
        let store_error = |source| CacheError::Store {
            operation: "write",
            source,
        };
        let mut expected: Option<sled::IVec> = None;
        loop {
            let swapped = guarded(|| {
                self.nodes.compare_and_swap(
                    key.as_bytes(),
                    expected.clone(),
                    Some(value.as_slice()),
                )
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
                    Some(current) if is_kept(&current, task_set) => {
                        return Ok(WriteOutcome::AlreadyPresent)
                    }
                    current => expected = current,
                },
            }
        }
    }

    fn flush_if_due(&self) -> StoreFuture<'_, bool> {
        Box::pin(async move {
            let due = self.last_flush.lock().expect("flush clock").elapsed() >= FLUSH_INTERVAL;
            if due {
                self.flush().await?;
            }
            Ok(due)
        })
    }

    fn flush(&self) -> StoreFuture<'_, ()> {
        Box::pin(async move {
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
        })
    }

    fn stats(&self) -> Result<CacheStats, CacheError> {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::entry::tests::{record, tasks};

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
                &Namespace([4; 16]).key(&Curriculum::root()),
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
                .get(&Namespace([4; 16]).key(&Curriculum::root()), &tasks())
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
        wait_for_release(dir, LOCK_WAIT);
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
