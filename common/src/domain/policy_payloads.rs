//! The built-in learners' payloads inside the policy codec's envelope (`docs/policy-format.md`,
//! "Payloads"): Block Dude's tile weights (kind 1) and KeyCorridor's Q-table (kind 2) go through
//! `encode_policy`/`decode_policy` and back through their learner unchanged, bit for bit, and a
//! payload that breaks its kind's rules is a typed error when its learner reads it.

use proptest::prelude::*;

use crate::agent::codec::tests::{assemble, assert_error_or_faithful, payload_in};
use crate::agent::codec::{
    decode_policy, decode_tagged_policy, encode_policy, Policy, PolicyCodecError, PolicyKind,
    HEADER_LENGTH,
};
use crate::domain::blockdude::learner::BlockDudeLearner;
use crate::domain::blockdude::tile_weights::TILE_ENTRY_LENGTH;
use crate::domain::blockdude::{TileCoding, TileWeights};
use crate::domain::keycorridor::env::ACTION_COUNT;
use crate::domain::keycorridor::learner::KeyCorridorLearner;
use crate::domain::keycorridor::QTable;
use crate::evaluation::{EvaluationError, Learner};

/// Bytes of one entry of KeyCorridor's Q-table payload.
const Q_ENTRY_LENGTH: usize = QTable::ENTRY_LENGTH;

fn sample_tile_weights() -> TileWeights {
    let mut weights = TileWeights::new();
    let coding = TileCoding::new();
    for (i, key) in coding.active_tiles(&[0.3; 8]).into_iter().enumerate() {
        *weights.tile_values_mut(key) = [i as f32, -0.5, 1e-7, f32::MAX, -0.0];
    }
    weights.tile_values_mut(coding.active_tiles(&[0.9; 8])[2])[1] = 3.25;
    weights
}

fn sample_q_table() -> QTable {
    let mut table = QTable::new();
    table.set_action_value(u128::MAX, 4, -12.5);
    table.set_action_value(0, 0, 1.0);
    table.set_action_value(0x0123_4567_89ab_cdef_0011_2233_4455_6677, 2, 0.1);
    table
}

/// Encodes and decodes a table's policy, and reads the table back through its learner.
fn through_the_envelope<L: Learner>(table: L::Table) -> Result<L::Table, EvaluationError> {
    let policy = L::into_policy(table);
    let bytes = encode_policy(&policy);
    let decoded = decode_tagged_policy(policy.kind().format_tag(), &bytes).expect("decodes");
    assert_eq!(decoded, policy);
    L::table(&decoded)
}

#[test]
fn both_tables_round_trip_through_the_envelope() {
    for weights in [TileWeights::new(), sample_tile_weights()] {
        let back = through_the_envelope::<BlockDudeLearner>(weights.clone());
        assert_eq!(back, Ok(weights));
    }
    for table in [QTable::new(), sample_q_table()] {
        let back = through_the_envelope::<KeyCorridorLearner>(table.clone());
        assert_eq!(back, Ok(table));
    }
}

#[test]
fn the_tile_weights_payload_follows_the_documented_layout() {
    let weights = sample_tile_weights();
    let bytes = encode_policy(&BlockDudeLearner::into_policy(weights.clone()));
    assert_eq!(bytes[6], 1);
    let declared = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
    assert_eq!(declared, 8 + 28 * weights.tile_count() as u64);
    let payload = payload_in(&bytes);
    assert_eq!(payload.len() as u64, declared);
    assert_eq!(u32::from_le_bytes(payload[0..4].try_into().unwrap()), 7);
    assert_eq!(u32::from_le_bytes(payload[4..8].try_into().unwrap()), 5);
    let first_key = u64::from_le_bytes(payload[8..16].try_into().unwrap());
    assert_eq!(first_key, weights.sorted_entries()[0].0);
}

#[test]
fn a_hand_assembled_q_table_decodes() {
    // One Q-table entry, observation 2^100 + 3, values 1..=5, written straight from the spec.
    let observation: u128 = (1 << 100) + 3;
    let mut payload = 1u32.to_le_bytes().to_vec();
    payload.extend_from_slice(&5u32.to_le_bytes());
    payload.extend_from_slice(&observation.to_le_bytes());
    for value in [1.0f32, 2.0, 3.0, 4.0, 5.0] {
        payload.extend_from_slice(&value.to_le_bytes());
    }
    let policy = decode_policy(&assemble(2, payload.len() as u64, &payload)).unwrap();
    assert_eq!(policy.kind(), PolicyKind::Q_TABLE);
    let table = KeyCorridorLearner::table(&policy).unwrap();
    assert_eq!(table.state_count(), 1);
    assert_eq!(table.action_values(observation), [1.0, 2.0, 3.0, 4.0, 5.0]);
}

#[test]
fn equal_tables_give_equal_bytes_whatever_the_insertion_order() {
    let mut forward = QTable::new();
    let mut backward = QTable::new();
    for observation in 0..100u128 {
        forward.set_action_value(observation * 7, 1, observation as f32);
    }
    for observation in (0..100u128).rev() {
        backward.set_action_value(observation * 7, 1, observation as f32);
    }
    assert_eq!(
        encode_policy(&KeyCorridorLearner::into_policy(forward)),
        encode_policy(&KeyCorridorLearner::into_policy(backward))
    );
}

#[test]
fn payload_rules_are_enforced_by_the_learner_that_reads_them() {
    let entry = |key: u64| {
        let mut bytes = key.to_le_bytes().to_vec();
        bytes.extend_from_slice(&[0; 20]);
        bytes
    };
    let table = |count: u32, actions: u32, entries: &[Vec<u8>]| {
        let mut payload = count.to_le_bytes().to_vec();
        payload.extend_from_slice(&actions.to_le_bytes());
        for entry in entries {
            payload.extend_from_slice(entry);
        }
        assemble(1, payload.len() as u64, &payload)
    };
    let read = |bytes: &[u8]| BlockDudeLearner::table(&decode_policy(bytes).expect("envelope"));
    let malformed = |bytes: &[u8]| {
        matches!(
            read(bytes),
            Err(EvaluationError::Payload(PolicyCodecError::Malformed { .. }))
        )
    };
    assert!(read(&table(2, 5, &[entry(1), entry(2)])).is_ok());
    assert!(malformed(&table(2, 5, &[entry(2), entry(1)])), "unsorted");
    assert!(malformed(&table(2, 5, &[entry(2), entry(2)])), "duplicate");
    assert!(
        malformed(&table(2, 4, &[entry(1), entry(2)])),
        "action count"
    );
    assert!(malformed(&table(3, 5, &[entry(1), entry(2)])), "count");
    assert!(malformed(&table(1, 5, &[entry(6 << 32)])), "tiling 6");
    assert!(malformed(&assemble(1, 4, &[1, 0, 0, 0])), "no prefix");
    // The envelope alone passes the same bytes on: the rules are the learner's.
    assert!(decode_policy(&table(2, 5, &[entry(2), entry(1)])).is_ok());
}

fn arbitrary_table_policy() -> impl Strategy<Value = Policy> {
    let values = proptest::array::uniform5(any::<f32>());
    let tile_key = (0u64..6, any::<u32>()).prop_map(|(tiling, low)| tiling << 32 | u64::from(low));
    let tiles = proptest::collection::vec((tile_key, values), 0..40).prop_map(|entries| {
        let mut weights = TileWeights::new();
        for (key, row) in entries {
            *weights.tile_values_mut(key) = row;
        }
        BlockDudeLearner::into_policy(weights)
    });
    let rows = proptest::collection::vec((any::<u128>(), values), 0..40).prop_map(|entries| {
        let mut table = QTable::new();
        for (observation, row) in entries {
            table.set_action_values(observation, row);
        }
        KeyCorridorLearner::into_policy(table)
    });
    prop_oneof![tiles, rows]
}

/// The policy its learner reads back from `policy`, written again.
fn read_and_rewritten(policy: &Policy) -> Result<Policy, EvaluationError> {
    if policy.kind() == PolicyKind::TILE_WEIGHTS {
        BlockDudeLearner::table(policy).map(BlockDudeLearner::into_policy)
    } else {
        KeyCorridorLearner::table(policy).map(KeyCorridorLearner::into_policy)
    }
}

/// A table payload made of random entries: mostly well formed (sorted keys in range), sometimes
/// not, so that both the accepting and the refusing paths run.
fn arbitrary_payload() -> impl Strategy<Value = (u8, Vec<u8>)> {
    let entry_length = prop_oneof![Just(TILE_ENTRY_LENGTH), Just(Q_ENTRY_LENGTH)];
    (
        1u8..=2,
        entry_length,
        0usize..12,
        any::<bool>(),
        any::<u32>(),
        any::<u64>(),
    )
        .prop_flat_map(
            |(kind, entry_length, count, sorted, count_noise, key_offset)| {
                proptest::collection::vec(any::<u8>(), count * entry_length).prop_map(
                    move |mut body| {
                        if sorted {
                            // Strictly increasing keys (tile keys within tiling 0).
                            for (index, entry) in body.chunks_exact_mut(entry_length).enumerate() {
                                let key = index as u64 * 977 + (key_offset & 0xff);
                                entry[..8].copy_from_slice(&key.to_le_bytes());
                                if entry_length == Q_ENTRY_LENGTH {
                                    entry[8..16].fill(0);
                                }
                            }
                        }
                        let declared = if count_noise % 4 == 0 {
                            count_noise
                        } else {
                            count as u32
                        };
                        let mut payload = declared.to_le_bytes().to_vec();
                        payload.extend_from_slice(&(ACTION_COUNT as u32).to_le_bytes());
                        payload.extend_from_slice(&body);
                        (kind, payload)
                    },
                )
            },
        )
}

proptest! {
    #![proptest_config(crate::tasks::fuzzing::fuzz_config(256))]

    #[test]
    fn random_tables_round_trip_bit_for_bit(policy in arbitrary_table_policy()) {
        let bytes = encode_policy(&policy);
        let decoded = decode_policy(&bytes).expect("a fresh encoding decodes");
        let rewritten = read_and_rewritten(&decoded).expect("a fresh table reads back");
        prop_assert_eq!(encode_policy(&rewritten), bytes);
        prop_assert_eq!(rewritten, policy);
    }

    #[test]
    fn checksummed_random_payloads_give_a_typed_error_or_their_exact_table(
        (kind, payload) in arbitrary_payload(),
    ) {
        // A correct header and checksum around random content reach the payload rules.
        let bytes = assemble(kind, payload.len() as u64, &payload);
        let policy = decode_policy(&bytes).expect("the envelope is valid");
        match read_and_rewritten(&policy) {
            Err(error) => prop_assert!(!error.to_string().is_empty()),
            Ok(rewritten) => {
                let again = encode_policy(&rewritten);
                assert_error_or_faithful(&bytes, Ok(rewritten));
                prop_assert_eq!(&again[..HEADER_LENGTH], &bytes[..HEADER_LENGTH]);
            }
        }
    }
}
