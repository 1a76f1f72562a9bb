//! The test-phase store: the test phase of a node is a pure function of (tree namespace, prefix)
//! (its seed is derived from both, `test_phase::test_seed`), so, like the tree, it is computed
//! once and kept. A rerun on a warm cache reads every test score instead of recomputing it (the
//! KeyCorridor test phase costs ~1 min per seed).
//!
//! It is a sled database of its own in `<cache dir>/test-phase` (the policy cache is the sled
//! database at `<cache dir>`), one entry per (tree namespace, jumpstart window N, prefix):
//! key = the namespace's 16 bytes, N as u32 big endian, each task index as u16 big endian.
//! The namespace already hashes every setting that changes a test (task set, E_test, agent,
//! run seed). Learning curves are long (E_test values), so an entry holds the full curve only for
//! the nodes whose curve a figure needed when it was written; a node whose curve is wanted later
//! and not stored is tested again (deterministically: the same numbers).
//!
//! Entry layout (little endian): `b"CTST"`, u16 format version, u32 CRC-32 of everything after
//! it, f64 test score, u64 test steps, f64 jumpstart, u32 curve length (0 = not stored), the
//! curve as f64s. An entry that fails these checks is reported as invalid and recomputed, never
//! trusted.

use std::path::{Path, PathBuf};

use cursus_common::curriculum::Curriculum;

use cursus_coordinator::cache::Namespace;

const MAGIC: &[u8; 4] = b"CTST";
/// Version of the entry layout.
pub const TEST_STORE_FORMAT_VERSION: u16 = 1;
const HEADER_BYTES: usize = 4 + 2 + 4;
const FIXED_BYTES: usize = 8 + 8 + 8 + 4;

/// Why the test-phase store failed.
#[derive(Debug, thiserror::Error)]
pub enum TestStoreError {
    /// The database could not be opened.
    #[error("cannot open the test-phase store at {path}: {source}")]
    Open {
        /// Its directory.
        path: PathBuf,
        /// sled's reason.
        source: sled::Error,
    },
    /// A read, write or flush failed.
    #[error("test-phase store {operation} failed: {source}")]
    Store {
        /// What was being done.
        operation: &'static str,
        /// sled's reason.
        source: sled::Error,
    },
}

/// One node's stored test phase.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredTest {
    /// Mean over test tasks of the summed returns of E_test episodes (regret metric, g = 0).
    pub score: f64,
    /// Steps spent.
    pub steps: u64,
    /// Mean return of the first N test episodes (jumpstart, dissertation Eq. 3.2).
    pub jumpstart: f64,
    /// The per-episode curve, if it was stored.
    pub curve: Option<Vec<f64>>,
}

/// What a lookup found.
#[derive(Debug, Clone, PartialEq)]
pub enum TestLookup {
    /// A valid entry.
    Hit(StoredTest),
    /// No entry.
    Miss,
    /// An entry that failed validation (and why); it will be overwritten.
    Invalid(&'static str),
}

/// The test-phase store.
pub struct TestStore {
    db: sled::Db,
    path: PathBuf,
}

impl std::fmt::Debug for TestStore {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TestStore")
            .field("path", &self.path)
            .finish()
    }
}

/// The directory of the store inside a cache directory.
pub fn test_store_path(cache_dir: &Path) -> PathBuf {
    cache_dir.join("test-phase")
}

fn key(namespace: Namespace, jumpstart_episodes: u32, node: &Curriculum) -> Vec<u8> {
    let mut key = Vec::with_capacity(16 + 4 + 2 * node.len());
    key.extend_from_slice(&namespace.0);
    key.extend_from_slice(&jumpstart_episodes.to_be_bytes());
    for task in node.tasks() {
        key.extend_from_slice(&task.to_be_bytes());
    }
    key
}

/// Encodes an entry.
pub fn encode(test: &StoredTest) -> Vec<u8> {
    let curve: &[f64] = test.curve.as_deref().unwrap_or(&[]);
    let mut body = Vec::with_capacity(FIXED_BYTES + 8 * curve.len());
    body.extend_from_slice(&test.score.to_le_bytes());
    body.extend_from_slice(&test.steps.to_le_bytes());
    body.extend_from_slice(&test.jumpstart.to_le_bytes());
    body.extend_from_slice(&(curve.len() as u32).to_le_bytes());
    for value in curve {
        body.extend_from_slice(&value.to_le_bytes());
    }
    let mut bytes = Vec::with_capacity(HEADER_BYTES + body.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&TEST_STORE_FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    bytes.extend_from_slice(&body);
    bytes
}

/// Decodes an entry, or says why it is invalid.
pub fn decode(bytes: &[u8]) -> Result<StoredTest, &'static str> {
    if bytes.len() < HEADER_BYTES + FIXED_BYTES || &bytes[..4] != MAGIC {
        return Err("not a test-phase entry");
    }
    let u16_at = |at: usize| u16::from_le_bytes(bytes[at..at + 2].try_into().expect("2 bytes"));
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    if u16_at(4) != TEST_STORE_FORMAT_VERSION {
        return Err("another format version");
    }
    let body = &bytes[HEADER_BYTES..];
    if crc32fast::hash(body) != u32_at(6) {
        return Err("checksum mismatch");
    }
    let at = HEADER_BYTES;
    let length = u32_at(at + 24) as usize;
    if body.len() != FIXED_BYTES + 8 * length {
        return Err("length mismatch");
    }
    let curve = (length > 0).then(|| {
        (0..length)
            .map(|index| f64::from_bits(u64_at(at + FIXED_BYTES + 8 * index)))
            .collect()
    });
    Ok(StoredTest {
        score: f64::from_bits(u64_at(at)),
        steps: u64_at(at + 8),
        jumpstart: f64::from_bits(u64_at(at + 16)),
        curve,
    })
}

impl TestStore {
    /// Opens (or creates) the store in `<cache_dir>/test-phase`.
    pub fn open(cache_dir: &Path) -> Result<Self, TestStoreError> {
        let path = test_store_path(cache_dir);
        let db = sled::Config::new()
            .path(&path)
            .open()
            .map_err(|source| TestStoreError::Open {
                path: path.clone(),
                source,
            })?;
        Ok(TestStore { db, path })
    }

    /// The store's directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Looks a node up.
    pub fn get(
        &self,
        namespace: Namespace,
        jumpstart_episodes: u32,
        node: &Curriculum,
    ) -> Result<TestLookup, TestStoreError> {
        let value = self
            .db
            .get(key(namespace, jumpstart_episodes, node))
            .map_err(|source| TestStoreError::Store {
                operation: "read",
                source,
            })?;
        Ok(match value {
            None => TestLookup::Miss,
            Some(bytes) => match decode(&bytes) {
                Ok(test) => TestLookup::Hit(test),
                Err(reason) => TestLookup::Invalid(reason),
            },
        })
    }

    /// Stores (or replaces) a node's test phase.
    pub fn put(
        &self,
        namespace: Namespace,
        jumpstart_episodes: u32,
        node: &Curriculum,
        test: &StoredTest,
    ) -> Result<(), TestStoreError> {
        self.db
            .insert(key(namespace, jumpstart_episodes, node), encode(test))
            .map_err(|source| TestStoreError::Store {
                operation: "write",
                source,
            })?;
        Ok(())
    }

    /// Overwrites the raw bytes of an entry (tests use it to simulate corruption on disk).
    #[doc(hidden)]
    pub fn overwrite_raw(
        &self,
        namespace: Namespace,
        jumpstart_episodes: u32,
        node: &Curriculum,
        bytes: &[u8],
    ) -> Result<(), TestStoreError> {
        self.db
            .insert(key(namespace, jumpstart_episodes, node), bytes)
            .map_err(|source| TestStoreError::Store {
                operation: "write",
                source,
            })?;
        Ok(())
    }

    /// Makes every write durable.
    pub fn flush(&self) -> Result<(), TestStoreError> {
        self.db.flush().map_err(|source| TestStoreError::Store {
            operation: "flush",
            source,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_round_trip_and_corruption_is_detected() {
        let with_curve = StoredTest {
            score: -12.5,
            steps: 99,
            jumpstart: -3.25,
            curve: Some(vec![1.0, -2.0, 0.5]),
        };
        let bytes = encode(&with_curve);
        assert_eq!(decode(&bytes), Ok(with_curve.clone()));
        let without = StoredTest {
            curve: None,
            ..with_curve
        };
        assert_eq!(decode(&encode(&without)), Ok(without));
        let mut flipped = bytes.clone();
        let last = flipped.len() - 1;
        flipped[last] ^= 1;
        assert_eq!(decode(&flipped), Err("checksum mismatch"));
        assert_eq!(decode(&bytes[..8]), Err("not a test-phase entry"));
    }

    #[test]
    fn the_store_keeps_entries_per_namespace_window_and_prefix() {
        let directory = tempfile::tempdir().unwrap();
        let node = Curriculum::from_tasks(vec![2, 0]).unwrap();
        let test = StoredTest {
            score: 7.0,
            steps: 3,
            jumpstart: 1.0,
            curve: None,
        };
        {
            let store = TestStore::open(directory.path()).unwrap();
            store.put(Namespace([1; 16]), 10, &node, &test).unwrap();
            store.flush().unwrap();
        }
        let store = TestStore::open(directory.path()).unwrap();
        assert_eq!(
            store.get(Namespace([1; 16]), 10, &node).unwrap(),
            TestLookup::Hit(test)
        );
        assert_eq!(
            store.get(Namespace([2; 16]), 10, &node).unwrap(),
            TestLookup::Miss
        );
        assert_eq!(
            store.get(Namespace([1; 16]), 20, &node).unwrap(),
            TestLookup::Miss
        );
        store
            .overwrite_raw(Namespace([1; 16]), 10, &node, b"junk")
            .unwrap();
        assert!(matches!(
            store.get(Namespace([1; 16]), 10, &node).unwrap(),
            TestLookup::Invalid(_)
        ));
    }
}
