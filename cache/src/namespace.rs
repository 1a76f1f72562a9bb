//! The cache key: a run's [`Namespace`], the part shared by every node of one run configuration,
//! then the node's curriculum prefix.

use cursus_common::curriculum::Curriculum;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::{hex, TaskSet};
use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::entry::CACHE_FORMAT_VERSION;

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

    /// The key of `node`'s entry in this namespace.
    pub fn key(self, node: &Curriculum) -> EntryKey {
        let mut key = self.0.to_vec();
        key.extend_from_slice(&node.key_bytes());
        EntryKey(key)
    }
}

/// The key of one node's entry in a [`PolicyStore`](crate::PolicyStore): its run's namespace's
/// 16 bytes, then the node's curriculum prefix ([`Curriculum::key_bytes`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct EntryKey(Vec<u8>);

impl EntryKey {
    /// The bytes the store files the entry under.
    pub(crate) fn as_bytes(&self) -> &[u8] {
        &self.0
    }
}

impl std::fmt::Display for Namespace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&hex(&self.0))
    }
}
