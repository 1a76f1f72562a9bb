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
//!
//! The verified test scores (design.md §8, `super::verification`) are kept in a second tree of the
//! same database (`verified`), one entry per (tree namespace, kind, fresh seed j, prefix): key =
//! the namespace's 16 bytes, the kind (`t` a re-test on the target test tasks, `s` a re-scoring on
//! the target training tasks), j as u32 big endian, each task index as u16 big endian; value =
//! `b"CVER"`, u16 format version, u32 CRC-32 of the rest, f64 score, u64 steps. One entry per j, so
//! raising K reuses the re-tests of the smaller K.

use std::path::{Path, PathBuf};

use cursus_common::curriculum::Curriculum;

use cursus_cache::Namespace;

const MAGIC: &[u8; 4] = b"CTST";
/// Version of the entry layout.
pub const TEST_STORE_FORMAT_VERSION: u16 = 1;
const HEADER_BYTES: usize = 4 + 2 + 4;
const FIXED_BYTES: usize = 8 + 8 + 8 + 4;
const VERIFIED_MAGIC: &[u8; 4] = b"CVER";
/// Version of the verified-score entry layout.
pub const VERIFIED_FORMAT_VERSION: u16 = 1;
const VERIFIED_BYTES: usize = HEADER_BYTES + 8 + 8;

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

/// What a verified score measures (design.md §8, "Verified test scores").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VerifiedKind {
    /// A re-test on the target test tasks (E_test learning episodes per task).
    Test,
    /// A re-scoring on the target training tasks (§3 step 2 on the child policy).
    Train,
}

impl VerifiedKind {
    fn key_byte(self) -> u8 {
        match self {
            VerifiedKind::Test => b't',
            VerifiedKind::Train => b's',
        }
    }
}

/// One stored re-test or re-scoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerifiedScore {
    /// The score.
    pub score: f64,
    /// Steps spent.
    pub steps: u64,
}

/// The test-phase store.
pub struct TestStore {
    db: sled::Db,
    verified: sled::Tree,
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

fn verified_key(namespace: Namespace, kind: VerifiedKind, j: u32, node: &Curriculum) -> Vec<u8> {
    let mut key = Vec::with_capacity(16 + 1 + 4 + 2 * node.len());
    key.extend_from_slice(&namespace.0);
    key.push(kind.key_byte());
    key.extend_from_slice(&j.to_be_bytes());
    for task in node.tasks() {
        key.extend_from_slice(&task.to_be_bytes());
    }
    key
}

/// Encodes a verified-score entry.
pub fn encode_verified(score: &VerifiedScore) -> Vec<u8> {
    let mut body = Vec::with_capacity(16);
    body.extend_from_slice(&score.score.to_le_bytes());
    body.extend_from_slice(&score.steps.to_le_bytes());
    let mut bytes = Vec::with_capacity(VERIFIED_BYTES);
    bytes.extend_from_slice(VERIFIED_MAGIC);
    bytes.extend_from_slice(&VERIFIED_FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    bytes.extend_from_slice(&body);
    bytes
}

/// Decodes a verified-score entry, or says why it is invalid.
pub fn decode_verified(bytes: &[u8]) -> Result<VerifiedScore, &'static str> {
    if bytes.len() != VERIFIED_BYTES || &bytes[..4] != VERIFIED_MAGIC {
        return Err("not a verified-score entry");
    }
    if u16::from_le_bytes([bytes[4], bytes[5]]) != VERIFIED_FORMAT_VERSION {
        return Err("another format version");
    }
    let body = &bytes[HEADER_BYTES..];
    if crc32fast::hash(body).to_le_bytes() != bytes[6..10] {
        return Err("checksum mismatch");
    }
    Ok(VerifiedScore {
        score: f64::from_le_bytes(body[..8].try_into().expect("8 bytes")),
        steps: u64::from_le_bytes(body[8..16].try_into().expect("8 bytes")),
    })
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
        let verified = db
            .open_tree("verified")
            .map_err(|source| TestStoreError::Open {
                path: path.clone(),
                source,
            })?;
        Ok(TestStore { db, verified, path })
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

    /// Looks a verified score up: `Ok(None)` when absent or invalid (the reason is returned
    /// beside, so the caller can log it before recomputing).
    pub fn get_verified(
        &self,
        namespace: Namespace,
        kind: VerifiedKind,
        j: u32,
        node: &Curriculum,
    ) -> Result<Result<Option<VerifiedScore>, &'static str>, TestStoreError> {
        let value = self
            .verified
            .get(verified_key(namespace, kind, j, node))
            .map_err(|source| TestStoreError::Store {
                operation: "read",
                source,
            })?;
        Ok(value.map(|bytes| decode_verified(&bytes)).transpose())
    }

    /// Stores (or replaces) a verified score.
    pub fn put_verified(
        &self,
        namespace: Namespace,
        kind: VerifiedKind,
        j: u32,
        node: &Curriculum,
        score: &VerifiedScore,
    ) -> Result<(), TestStoreError> {
        self.verified
            .insert(
                verified_key(namespace, kind, j, node),
                encode_verified(score),
            )
            .map_err(|source| TestStoreError::Store {
                operation: "write",
                source,
            })?;
        Ok(())
    }

    /// Makes every write durable (both trees).
    pub fn flush(&self) -> Result<(), TestStoreError> {
        for tree in [&*self.db, &self.verified] {
            tree.flush().map_err(|source| TestStoreError::Store {
                operation: "flush",
                source,
            })?;
        }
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
    fn verified_scores_round_trip_per_kind_and_seed_and_corruption_is_detected() {
        let score = VerifiedScore {
            score: -3.5,
            steps: 12,
        };
        let bytes = encode_verified(&score);
        assert_eq!(decode_verified(&bytes), Ok(score));
        let mut flipped = bytes.clone();
        flipped[12] ^= 1;
        assert_eq!(decode_verified(&flipped), Err("checksum mismatch"));
        let directory = tempfile::tempdir().unwrap();
        let node = Curriculum::from_tasks(vec![1]).unwrap();
        let namespace = Namespace([3; 16]);
        {
            let store = TestStore::open(directory.path()).unwrap();
            store
                .put_verified(namespace, VerifiedKind::Test, 1, &node, &score)
                .unwrap();
            store.flush().unwrap();
        }
        let store = TestStore::open(directory.path()).unwrap();
        let get = |kind, j| store.get_verified(namespace, kind, j, &node).unwrap();
        assert_eq!(get(VerifiedKind::Test, 1), Ok(Some(score)));
        assert_eq!(get(VerifiedKind::Test, 2), Ok(None));
        assert_eq!(get(VerifiedKind::Train, 1), Ok(None));
        // The test-phase tree does not see the verified tree's entries.
        assert_eq!(store.get(namespace, 1, &node).unwrap(), TestLookup::Miss);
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
