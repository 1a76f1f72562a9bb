//! [`PolicyStore`]: what the driver, `cursus run` and the lab ask of a policy cache, naming no
//! implementation. Two stores implement it: the sled [`PolicyCache`](crate::PolicyCache) every
//! command uses, and the in-memory [`MemoryPolicyStore`](crate::MemoryPolicyStore) of the tests
//! that do not test sled. Both write and check entries with the same code (`entry.rs`), so a
//! record reads back, is refused or is replaced the same way in either.

use std::future::Future;
use std::pin::Pin;

use cursus_common::node_result::NodeRecord;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use crate::entry::{checked_entry, InvalidEntry};
use crate::error::CacheError;
use crate::namespace::EntryKey;
#[cfg(doc)]
use crate::namespace::Namespace;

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

impl Lookup {
    /// What a read finds in `stored`, the bytes under a key if there are any, for a run of
    /// `task_set` (its child policy must belong to `task_set`).
    pub(crate) fn of(stored: Option<&[u8]>, task_set: &TaskSet) -> Lookup {
        match stored {
            None => Lookup::Miss,
            Some(bytes) => match checked_entry(bytes, task_set) {
                Ok(record) => Lookup::Hit(record),
                Err(reason) => Lookup::Invalid(reason),
            },
        }
    }
}

/// What a write did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteOutcome {
    /// The entry was stored.
    Written,
    /// A valid entry was there already (first writer wins); nothing changed.
    AlreadyPresent,
}

/// Size figures of the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CacheStats {
    /// Entries stored.
    pub entries: u64,
    /// Sum of the encoded (compressed) policy bytes.
    pub policy_bytes: u64,
    /// What the store reports as its size on disk (0 for one that keeps nothing on disk).
    pub disk_bytes: u64,
}

/// The future of a flush: boxed, so that a store can be used as `&dyn PolicyStore`.
pub type StoreFuture<'a, T> = Pin<Box<dyn Future<Output = Result<T, CacheError>> + Send + 'a>>;

/// A policy cache: one entry per (run namespace, curriculum prefix), holding the node's result and
/// its encoded child policy, validated on every read (`entry.rs`).
pub trait PolicyStore: Send + Sync {
    /// Reads and validates the entry under `key` ([`Namespace::key`]: a node in the namespace of
    /// `task_set`'s run, whose child policy must belong to `task_set`). An invalid entry is
    /// [`Lookup::Invalid`], and so is one the store fails to read: it is recomputed.
    fn get(&self, key: &EntryKey, task_set: &TaskSet) -> Result<Lookup, CacheError>;

    /// Stores `record` under `key` unless a valid entry is there (first writer wins); an invalid
    /// entry (as [`PolicyStore::get`] checks it against `task_set`) is replaced. The caller has
    /// checked `record` itself.
    fn put(
        &self,
        key: &EntryKey,
        record: &NodeRecord,
        task_set: &TaskSet,
    ) -> Result<WriteOutcome, CacheError>;

    /// Makes every write so far durable if the last flush is
    /// [`FLUSH_INTERVAL`](crate::FLUSH_INTERVAL) old (group commit); resolves to whether it
    /// flushed.
    fn flush_if_due(&self) -> StoreFuture<'_, bool>;

    /// Makes every write so far durable, now (nothing to do if no write happened since the last
    /// flush).
    fn flush(&self) -> StoreFuture<'_, ()>;

    /// Entry count, policy bytes and disk size.
    fn stats(&self) -> Result<CacheStats, CacheError>;
}
