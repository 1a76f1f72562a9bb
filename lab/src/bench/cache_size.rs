//! Section 5: what the full Block Dude tree costs on disk. Three sizes of the same policies:
//!
//! - **raw**: the decoded, uncompressed policy payloads (each stored policy is decoded, which
//!   validates it, and its payload length read from the header: 8 bytes of table prefix plus
//!   8 + 5×4 bytes per stored tile for Block Dude's tile weights);
//! - **encoded**: the policy codec's bytes as stored (zlib-compressed payload + 20-byte header);
//! - **on disk**: what sled reports for its directory (`PolicyCache::stats().disk_bytes`), which
//!   includes the node results, keys, sled's log and its preallocated segments.

use std::path::Path;

use cursus_common::agent::codec::{decode_policy, HEADER_LENGTH};
use cursus_common::curriculum::Curriculum;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use serde::Serialize;

use super::BenchError;
use cursus_cache::{Lookup, Namespace, PolicyCache, PolicyStore};

/// Section 5's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CacheSizeReport {
    /// Entries in the cache.
    pub entries: u64,
    /// Sum of the decoded policy payload lengths.
    pub raw_policy_bytes: u64,
    /// Sum of the encoded policy lengths.
    pub encoded_policy_bytes: u64,
    /// sled's size on disk.
    pub disk_bytes: u64,
}

impl CacheSizeReport {
    /// raw / encoded.
    pub fn compression_ratio(&self) -> f64 {
        self.raw_policy_bytes as f64 / self.encoded_policy_bytes.max(1) as f64
    }

    /// on disk / raw.
    pub fn disk_over_raw(&self) -> f64 {
        self.disk_bytes as f64 / self.raw_policy_bytes.max(1) as f64
    }
}

/// Measures the cache in `cache_dir`, whose entries are `nodes` of the run (`task_set`,
/// `settings`, `run_seed`).
pub fn measure_cache_size(
    cache_dir: &Path,
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    run_seed: u64,
    nodes: &[Curriculum],
) -> Result<CacheSizeReport, BenchError> {
    let cache = PolicyCache::open(cache_dir)?;
    let namespace = Namespace::of(task_set, settings, run_seed);
    let mut raw_policy_bytes = 0;
    let mut encoded_policy_bytes = 0;
    for node in nodes {
        let Lookup::Hit(record) = cache.get(&namespace.key(node), task_set)? else {
            return Err(BenchError::NodeNotCached(node.clone()));
        };
        decode_policy(&record.policy)?;
        raw_policy_bytes += payload_length(&record.policy);
        encoded_policy_bytes += record.policy.len() as u64;
    }
    let stats = cache.stats()?;
    Ok(CacheSizeReport {
        entries: stats.entries,
        raw_policy_bytes,
        encoded_policy_bytes,
        disk_bytes: stats.disk_bytes,
    })
}

/// The uncompressed payload length in an encoded policy's header (bytes 8..16, docs/policy-format.md).
fn payload_length(encoded: &[u8]) -> u64 {
    debug_assert!(encoded.len() >= HEADER_LENGTH);
    u64::from_le_bytes(
        encoded[8..16]
            .try_into()
            .expect("a decoded policy has a header"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use cursus_common::agent::codec::{encode_policy, Policy, PolicyKind};
    use cursus_common::domain::blockdude::TileWeights;

    #[test]
    fn the_header_payload_length_is_the_raw_tile_table_size() {
        let mut weights = TileWeights::new();
        for key in 0..40u64 {
            weights.tile_values_mut(key * 7919)[key as usize % 5] = key as f32;
        }
        let encoded = encode_policy(&Policy::new(PolicyKind::TILE_WEIGHTS, weights.to_payload()));
        assert_eq!(payload_length(&encoded), 8 + 40 * (8 + 5 * 4));
    }
}
