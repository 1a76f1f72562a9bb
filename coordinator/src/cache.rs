//! The sled policy cache (DESIGN §7): one entry per (run namespace, curriculum prefix), holding the
//! node's result and its encoded child policy.
//!
//! - The namespace is a hash of everything that changes a node's result (see [`Namespace::of`]).
//! - Entries are written once: the first writer wins (`compare_and_swap` against "absent").
//! - Entries are validated on read (magic, format version, CRC-32); an invalid entry is reported as
//!   such and replaced by the recomputed one, never trusted.
//! - Policies are compressed by the policy codec before they get here.
//! - Writes become durable by group commit: [`PolicyCache::flush_if_due`] flushes (one fsync,
//!   ~0.1 ms here) when the last flush is [`FLUSH_INTERVAL`] old, so one fsync covers every result
//!   stored in that window; [`PolicyCache::flush`] flushes now (end of a search, shutdown). A
//!   crash loses at most the results of the last window, which a resumed run recomputes —
//!   identically, since results are deterministic (DESIGN §6). Flushing every batch instead cost
//!   ~0.1 ms per node of a depth-first search, more than everything else the driver does.
//!
//! Entry layout (little endian): `b"CRSN"`, u16 format version, u32 CRC-32 of everything after it,
//! f64 score, f64 policy change, u64 source steps, u64 source episodes, u64 target steps,
//! u64 target episodes, u32 capped configurations, u64 policy length, policy bytes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cursus_common::curriculum::Curriculum;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::{hex, TaskSet};
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::node_record::{NodeRecord, NodeResult};

const MAGIC: &[u8; 4] = b"CRSN";
/// Version of the entry layout; part of every namespace.
pub const CACHE_FORMAT_VERSION: u16 = 1;
const HEADER_BYTES: usize = 4 + 2 + 4;
const RESULT_BYTES: usize = 8 * 6 + 4 + 8;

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
    Invalid(&'static str),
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

/// A cache failure.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Another process (or a handle not yet released) holds the cache.
    #[error("the policy cache at {path} is in use by another process (waited 5 s): stop it, or use another --cache-dir")]
    InUse {
        /// The directory.
        path: PathBuf,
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
    /// Opens (or creates) the cache in directory `path`.
    ///
    /// sled locks its directory; a handle dropped a moment ago (even in this process: sled's
    /// flusher thread lets go up to half a second later) still holds the lock, so a locked cache is
    /// retried for up to [`LOCK_WAIT`] before the error says it is in use.
    pub fn open(path: &Path) -> Result<Self, CacheError> {
        let open_error = |source| CacheError::Open {
            path: path.to_path_buf(),
            source,
        };
        let deadline = std::time::Instant::now() + LOCK_WAIT;
        let db = loop {
            match sled::Config::new().path(path).open() {
                Ok(db) => break db,
                Err(sled::Error::Io(error))
                    if error.to_string().contains("could not acquire lock")
                        && std::time::Instant::now() < deadline =>
                {
                    std::thread::sleep(std::time::Duration::from_millis(50));
                }
                Err(sled::Error::Io(error))
                    if error.to_string().contains("could not acquire lock") =>
                {
                    return Err(CacheError::InUse {
                        path: path.to_path_buf(),
                    })
                }
                Err(error) => return Err(open_error(error)),
            }
        };
        let nodes = db.open_tree("nodes").map_err(open_error)?;
        Ok(Self {
            db,
            nodes,
            path: path.to_path_buf(),
            last_flush: Arc::new(std::sync::Mutex::new(std::time::Instant::now())),
            unflushed: Arc::new(std::sync::atomic::AtomicBool::new(false)),
        })
    }

    /// The cache directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads and validates the entry of `node`.
    pub fn get(&self, namespace: Namespace, node: &Curriculum) -> Result<Lookup, CacheError> {
        let value = self
            .nodes
            .get(key(namespace, node))
            .map_err(|source| CacheError::Store {
                operation: "read",
                source,
            })?;
        Ok(match value {
            None => Lookup::Miss,
            Some(bytes) => match decode_entry(&bytes) {
                Ok(record) => Lookup::Hit(record),
                Err(reason) => Lookup::Invalid(reason),
            },
        })
    }

    /// Stores `record` for `node` unless a valid entry exists (first writer wins); an invalid
    /// entry is replaced.
    pub fn put(
        &self,
        namespace: Namespace,
        node: &Curriculum,
        record: &NodeRecord,
    ) -> Result<WriteOutcome, CacheError> {
        let key = key(namespace, node);
        let value = encode_entry(record);
        let store_error = |source| CacheError::Store {
            operation: "write",
            source,
        };
        let mut expected: Option<sled::IVec> = None;
        loop {
            match self
                .nodes
                .compare_and_swap(&key, expected.clone(), Some(value.as_slice()))
                .map_err(store_error)?
            {
                Ok(()) => {
                    self.unflushed
                        .store(true, std::sync::atomic::Ordering::Release);
                    return Ok(WriteOutcome::Written);
                }
                Err(conflict) => match conflict.current {
                    Some(current) if decode_entry(&current).is_ok() => {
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
            policy_bytes += value.len().saturating_sub(HEADER_BYTES + RESULT_BYTES) as u64;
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

fn key(namespace: Namespace, node: &Curriculum) -> Vec<u8> {
    let mut key = namespace.0.to_vec();
    key.extend_from_slice(&node.key_bytes());
    key
}

fn encode_entry(record: &NodeRecord) -> Vec<u8> {
    let result = &record.result;
    let mut body = Vec::with_capacity(RESULT_BYTES + record.policy.len());
    body.extend_from_slice(&result.score.to_le_bytes());
    body.extend_from_slice(&result.policy_change.to_le_bytes());
    body.extend_from_slice(&result.source_steps.to_le_bytes());
    body.extend_from_slice(&result.source_episodes.to_le_bytes());
    body.extend_from_slice(&result.target_steps.to_le_bytes());
    body.extend_from_slice(&result.target_episodes.to_le_bytes());
    body.extend_from_slice(&result.capped_configurations.to_le_bytes());
    body.extend_from_slice(&(record.policy.len() as u64).to_le_bytes());
    body.extend_from_slice(&record.policy);
    let mut entry = Vec::with_capacity(HEADER_BYTES + body.len());
    entry.extend_from_slice(MAGIC);
    entry.extend_from_slice(&CACHE_FORMAT_VERSION.to_le_bytes());
    entry.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    entry.extend_from_slice(&body);
    entry
}

fn decode_entry(bytes: &[u8]) -> Result<NodeRecord, &'static str> {
    if bytes.len() < HEADER_BYTES + RESULT_BYTES {
        return Err("entry is truncated");
    }
    if &bytes[..4] != MAGIC {
        return Err("entry has a wrong format tag");
    }
    if u16::from_le_bytes([bytes[4], bytes[5]]) != CACHE_FORMAT_VERSION {
        return Err("entry has another format version");
    }
    let checksum = u32::from_le_bytes(bytes[6..10].try_into().expect("4 bytes"));
    let body = &bytes[HEADER_BYTES..];
    if crc32fast::hash(body) != checksum {
        return Err("entry checksum does not match");
    }
    let f64_at =
        |offset: usize| f64::from_le_bytes(body[offset..offset + 8].try_into().expect("8 bytes"));
    let u64_at =
        |offset: usize| u64::from_le_bytes(body[offset..offset + 8].try_into().expect("8 bytes"));
    let result = NodeResult {
        score: f64_at(0),
        policy_change: f64_at(8),
        source_steps: u64_at(16),
        source_episodes: u64_at(24),
        target_steps: u64_at(32),
        target_episodes: u64_at(40),
        capped_configurations: u32::from_le_bytes(body[48..52].try_into().expect("4 bytes")),
    };
    let policy_length = u64_at(52);
    let policy = &body[RESULT_BYTES..];
    if policy.len() as u64 != policy_length {
        return Err("entry policy length does not match");
    }
    Ok(NodeRecord {
        result,
        policy: Arc::new(policy.to_vec()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(score: f64) -> NodeRecord {
        NodeRecord {
            result: NodeResult {
                score,
                policy_change: 0.25,
                source_steps: 10,
                source_episodes: 2,
                target_steps: 30,
                target_episodes: 4,
                capped_configurations: 1,
            },
            policy: Arc::new(vec![1, 2, 3, 4, 5]),
        }
    }

    #[test]
    fn round_trip_first_writer_wins_and_namespaces_separate() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([1; 16]);
        let node = Curriculum::from_tasks(vec![2, 0]).unwrap();
        assert_eq!(cache.get(ns, &node).unwrap(), Lookup::Miss);
        assert_eq!(
            cache.put(ns, &node, &record(1.5)).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(
            cache.put(ns, &node, &record(9.0)).unwrap(),
            WriteOutcome::AlreadyPresent
        );
        assert_eq!(cache.get(ns, &node).unwrap(), Lookup::Hit(record(1.5)));
        assert_eq!(cache.get(Namespace([2; 16]), &node).unwrap(), Lookup::Miss);
        let stats = cache.stats().unwrap();
        assert_eq!((stats.entries, stats.policy_bytes), (1, 5));
    }

    #[test]
    fn corrupt_entries_are_detected_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let cache = PolicyCache::open(dir.path()).unwrap();
        let ns = Namespace([3; 16]);
        let node = Curriculum::root();
        cache.put(ns, &node, &record(2.0)).unwrap();
        let mut bytes = encode_entry(&record(2.0));
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        cache.overwrite_raw(ns, &node, &bytes).unwrap();
        assert_eq!(
            cache.get(ns, &node).unwrap(),
            Lookup::Invalid("entry checksum does not match")
        );
        cache.overwrite_raw(ns, &node, b"CRSN").unwrap();
        assert_eq!(
            cache.get(ns, &node).unwrap(),
            Lookup::Invalid("entry is truncated")
        );
        assert_eq!(
            cache.put(ns, &node, &record(3.0)).unwrap(),
            WriteOutcome::Written
        );
        assert_eq!(cache.get(ns, &node).unwrap(), Lookup::Hit(record(3.0)));
    }

    #[test]
    fn a_cache_released_a_moment_later_is_opened_after_waiting() {
        let dir = tempfile::tempdir().unwrap();
        let first = PolicyCache::open(dir.path()).unwrap();
        first
            .put(Namespace([4; 16]), &Curriculum::root(), &record(1.0))
            .unwrap();
        let releaser = std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_millis(300));
            drop(first);
        });
        let second = PolicyCache::open(dir.path()).expect("opened once the first handle let go");
        releaser.join().unwrap();
        assert_eq!(
            second.get(Namespace([4; 16]), &Curriculum::root()).unwrap(),
            Lookup::Hit(record(1.0))
        );
    }
}
