//! The entry format and its validation, which every store shares: how a node's record is written
//! into one value, and what a read or a write makes of the bytes found under a key.
//!
//! Layout (little endian): `b"CRSN"`, u16 format version, u32 CRC-32 of everything after it,
//! f64 score, f64 policy change, u64 source steps, u64 source episodes, u64 target steps,
//! u64 target episodes, u32 capped configurations, u64 policy length, policy bytes, then, only for
//! a result with a score standard error (K ≥ 2 scorings, design.md §5.1), that f64. The declared
//! policy length tells the two apart: 0 bytes after the policy mean no standard error, 8 bytes are
//! it, any other count is [`InvalidEntry::PolicyLength`]. So a K = 1 entry is byte for byte what it
//! was before repeated scoring existed, and older entries read as they did (the format version
//! stays 1); K is part of the hashed settings, so K = 1 and K ≥ 2 entries never share a namespace.
//!
//! Entries are validated on read: magic, format version, CRC-32, policy length, the numbers
//! against the bounds every result must meet ([`NodeResult::validate`]), and the child policy
//! against the run's task set ([`check_child_policy`]: it decodes and is one the domain's learner
//! can produce). An invalid entry is reported as such ([`InvalidEntry`]) and replaced by the
//! recomputed one, never trusted: a write leaves only a valid entry alone (the first writer wins).

use std::sync::Arc;

use cursus_common::domain::policy_check::{check_child_policy, ChildPolicyError};
use cursus_common::node_result::{NodeRecord, NodeResult};
use cursus_common::task_set::TaskSet;

const MAGIC: &[u8; 4] = b"CRSN";
/// Version of the entry layout; part of every namespace.
pub const CACHE_FORMAT_VERSION: u16 = 1;
const HEADER_BYTES: usize = 4 + 2 + 4;
const RESULT_BYTES: usize = 8 * 6 + 4 + 8;
/// The optional score standard error after the policy bytes.
const STDERR_BYTES: usize = 8;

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

/// True if a write must leave `stored` alone: it is a valid entry for `task_set` (the first writer
/// wins). An invalid entry is no first writer: it is replaced.
pub(crate) fn is_kept(stored: &[u8], task_set: &TaskSet) -> bool {
    checked_entry(stored, task_set).is_ok()
}

/// The policy length an entry declares (what is stored after its fixed part if it does not
/// declare one).
pub(crate) fn stored_policy_length(entry: &[u8]) -> u64 {
    let at = HEADER_BYTES + RESULT_BYTES - 8;
    match entry.get(at..at + 8) {
        Some(length) => u64::from_le_bytes(length.try_into().expect("8 bytes")),
        None => entry.len().saturating_sub(HEADER_BYTES + RESULT_BYTES) as u64,
    }
}

/// The entry of `record`, in the layout of the module header.
pub(crate) fn encode_entry(record: &NodeRecord) -> Vec<u8> {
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
pub(crate) fn checked_entry(bytes: &[u8], task_set: &TaskSet) -> Result<NodeRecord, InvalidEntry> {
    let record = decode_entry(bytes)?;
    check_child_policy(&*task_set.tasks, &record.policy).map_err(InvalidEntry::Policy)?;
    Ok(record)
}

/// The record of an entry whose layout and numbers are valid (its policy not checked).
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
pub(crate) mod tests {
    use super::*;
    use cursus_common::agent::codec::{encode_policy, Policy};
    use cursus_common::registry::DomainKind;
    use cursus_common::testing::sample_result;

    /// A task set whose child policies are any opaque policy (an external domain's).
    pub(crate) fn tasks() -> TaskSet {
        TaskSet::shipped(DomainKind::External)
    }

    /// The encoded opaque policy of `payload`.
    pub(crate) fn opaque(payload: &[u8]) -> Arc<Vec<u8>> {
        Arc::new(encode_policy(&Policy::opaque(payload.to_vec())))
    }

    /// A valid record of `tasks()` with this score.
    pub(crate) fn record(score: f64) -> NodeRecord {
        NodeRecord {
            result: sample_result(score),
            policy: opaque(&[1, 2, 3, 4, 5]),
        }
    }

    /// The layout of the module header, written out by hand: the entry of a result without a
    /// standard error is exactly this (what every entry was before design.md §5.1).
    pub(crate) fn layout(record: &NodeRecord, stderr: Option<f64>) -> Vec<u8> {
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
        assert_eq!(stored_policy_length(&bytes), repeated.policy.len() as u64);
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
}
