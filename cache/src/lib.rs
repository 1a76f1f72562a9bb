//! The policy cache (design.md §7): one entry per (run namespace, curriculum prefix), holding the
//! node's result and its encoded child policy (compressed by the policy codec before it gets
//! here). One interface, two stores:
//!
//! - `store.rs`: [`PolicyStore`], what the driver, `cursus run` and the lab ask of a cache (get,
//!   put, flush, stats), naming no implementation; [`Lookup`], [`WriteOutcome`], [`CacheStats`].
//! - `sled_store.rs`: [`PolicyCache`], the sled store every command uses: durable by group commit
//!   ([`FLUSH_INTERVAL`]), waiting for a cache another process holds ([`LOCK_WAIT`]).
//!   `sled_damage.rs`: a damaged sled directory is set aside and replaced by a fresh cache, and
//!   sled's panics are caught, never printed.
//! - `memory_store.rs`: [`MemoryPolicyStore`], its in-memory twin, for the tests that do not test
//!   sled.
//! - `entry.rs`: the entry layout and its validation, which both stores share: entries are
//!   written once (the first valid writer wins), checked on every read ([`InvalidEntry`]), and an
//!   invalid one is recomputed and replaced, never trusted.
//! - `namespace.rs`: [`Namespace`], a hash of everything that changes a node's result
//!   ([`Namespace::of`]), and the key it makes with a node.
//! - `error.rs`: [`CacheError`].
//!
//! `conformance.rs` (tests) runs the same behaviour checks on both stores.

#[cfg(test)]
mod conformance;
mod entry;
mod error;
mod memory_store;
mod namespace;
mod sled_damage;
mod sled_store;
mod store;

pub use entry::{InvalidEntry, CACHE_FORMAT_VERSION};
pub use error::CacheError;
pub use memory_store::MemoryPolicyStore;
pub use namespace::{EntryKey, Namespace};
pub use sled_store::{PolicyCache, FLUSH_INTERVAL, LOCK_WAIT};
pub use store::{CacheStats, Lookup, PolicyStore, StoreFuture, WriteOutcome};
