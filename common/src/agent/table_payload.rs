//! The layout the built-in table policies share inside the policy codec's envelope
//! (`docs/policy-format.md`): a `u32` entry count, a `u32` action count, then fixed-length
//! entries of a key and one little-endian `f32` per action. The tables write and read their
//! entries through [`super::keyed_rows::KeyedRows`]; this file holds the prefix and the values.
//! The action count is the table's own (its domain's): written into the prefix, and checked
//! against the reading table's when read.

use super::codec::PolicyCodecError;

/// Size of the entry count and action count that open the payload.
pub const TABLE_PREFIX_LENGTH: usize = 8;

/// A payload buffer opened with the entry count and the action count.
pub fn table_prefix(entry_count: usize, entries_length: usize, action_count: usize) -> Vec<u8> {
    let entry_count = u32::try_from(entry_count).expect("fewer than 2^32 policy entries");
    let action_count = u32::try_from(action_count).expect("fewer than 2^32 actions");
    let mut payload = Vec::with_capacity(TABLE_PREFIX_LENGTH + entries_length);
    payload.extend_from_slice(&entry_count.to_le_bytes());
    payload.extend_from_slice(&action_count.to_le_bytes());
    payload
}

/// Appends one entry's action values.
pub fn extend_with_values<const A: usize>(payload: &mut Vec<u8>, values: &[f32; A]) {
    for value in values {
        payload.extend_from_slice(&value.to_le_bytes());
    }
}

/// The entries of a tile-weight or Q-table payload (`entry_length` bytes each), after checking the
/// prefix (its action count must be `action_count`, the reading table's) and that the length
/// matches the count exactly.
pub fn table_entries(
    payload: &[u8],
    entry_length: usize,
    action_count: usize,
) -> Result<&[u8], PolicyCodecError> {
    let Some((prefix, entries)) = payload.split_first_chunk::<TABLE_PREFIX_LENGTH>() else {
        return Err(PolicyCodecError::Malformed {
            what: "payload shorter than its entry count and action count",
        });
    };
    let entry_count = u32::from_le_bytes(prefix[0..4].try_into().expect("4 bytes")) as usize;
    let declared_actions = u32::from_le_bytes(prefix[4..8].try_into().expect("4 bytes"));
    if u32::try_from(action_count) != Ok(declared_actions) {
        return Err(PolicyCodecError::Malformed {
            what: "action count is not the table's",
        });
    }
    if entries.len() / entry_length != entry_count || entries.len() % entry_length != 0 {
        return Err(PolicyCodecError::Malformed {
            what: "payload length does not match the entry count",
        });
    }
    Ok(entries)
}

/// One entry's action values, read from the start of `bytes`.
pub fn read_values<const A: usize>(bytes: &[u8]) -> [f32; A] {
    std::array::from_fn(|action| {
        f32::from_le_bytes(
            bytes[4 * action..4 * action + 4]
                .try_into()
                .expect("4 bytes"),
        )
    })
}
