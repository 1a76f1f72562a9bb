//! [`MemoryPolicyStore`]: the in-memory twin of the sled store, for the tests that do not test
//! sled and for simulations whose cache is thrown away. It keeps the same encoded entries under
//! the same keys and reads and replaces them with the same code (`entry.rs`), so a record reads
//! back, is refused or is replaced exactly as in [`PolicyCache`](crate::PolicyCache); it only
//! keeps nothing on disk, so flushing does nothing.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use cursus_common::curriculum::Curriculum;
use cursus_common::node_result::NodeRecord;
use cursus_common::task_set::TaskSet;

use crate::entry::{encode_entry, is_kept, stored_policy_length};
use crate::error::CacheError;
use crate::namespace::{EntryKey, Namespace};
use crate::store::{CacheStats, Lookup, PolicyStore, StoreFuture, WriteOutcome};

/// A policy store in memory; its clones share one store, as the sled store's do.
#[derive(Debug, Clone, Default)]
pub struct MemoryPolicyStore {
    /// Encoded entries by key.
    entries: Arc<Mutex<HashMap<EntryKey, Vec<u8>>>>,
}

impl MemoryPolicyStore {
    /// An empty store.
    pub fn new() -> Self {
        Self::default()
    }

    /// Overwrites the raw bytes of an entry, valid or not (tests use it to store what a damaged
    /// or older store held).
    #[doc(hidden)]
    pub fn overwrite_raw(&self, namespace: Namespace, node: &Curriculum, bytes: &[u8]) {
        self.entries
            .lock()
            .expect("store lock")
            .insert(namespace.key(node), bytes.to_vec());
    }
}

impl PolicyStore for MemoryPolicyStore {
    fn get(&self, key: &EntryKey, task_set: &TaskSet) -> Result<Lookup, CacheError> {
        let entries = self.entries.lock().expect("store lock");
        Ok(Lookup::of(entries.get(key).map(Vec::as_slice), task_set))
    }

    fn put(
        &self,
        key: &EntryKey,
        record: &NodeRecord,
        task_set: &TaskSet,
    ) -> Result<WriteOutcome, CacheError> {
        let mut entries = self.entries.lock().expect("store lock");
        if entries
            .get(key)
            .is_some_and(|current| is_kept(current, task_set))
        {
            return Ok(WriteOutcome::AlreadyPresent);
        }
        entries.insert(key.clone(), encode_entry(record));
        Ok(WriteOutcome::Written)
    }

    /// Nothing to make durable: never flushes.
    fn flush_if_due(&self) -> StoreFuture<'_, bool> {
        Box::pin(std::future::ready(Ok(false)))
    }

    /// Nothing to make durable.
    fn flush(&self) -> StoreFuture<'_, ()> {
        Box::pin(std::future::ready(Ok(())))
    }

    /// No disk bytes.
    fn stats(&self) -> Result<CacheStats, CacheError> {
        let entries = self.entries.lock().expect("store lock");
        Ok(CacheStats {
            entries: entries.len() as u64,
            policy_bytes: entries
                .values()
                .map(|entry| stored_policy_length(entry))
                .sum(),
            disk_bytes: 0,
        })
    }
}
