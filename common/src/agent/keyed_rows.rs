//! The storage both built-in table policies share ([`TileWeights`](crate::domain::blockdude::TileWeights)
//! keyed by tile, [`QTable`](crate::domain::keycorridor::QTable) keyed by observation): a map from
//! a key to a dense index into a vector of rows of `A` `f32` values (`A` the domain's action
//! count), every value 0 until its key is first stored. A learner looks a key up once per step
//! and keeps its index.
//!
//! It also writes and reads the rows as the entries of a table payload (`docs/policy-format.md`,
//! [`super::table_payload`]): sorted by key, each the key's little-endian bytes and the row.

use std::hash::Hash;

use rustc_hash::FxHashMap;

use super::codec::PolicyCodecError;
use super::table_payload::{extend_with_values, read_values, table_entries, table_prefix};

/// A table key: an unsigned integer of at most 128 bits (`u64` tile keys, `u128` observations),
/// which a payload stores as its [`key_length`] little-endian bytes.
pub trait RowKey: Copy + Eq + Hash + Ord + Into<u128> + TryFrom<u128> {}

impl<K: Copy + Eq + Hash + Ord + Into<u128> + TryFrom<u128>> RowKey for K {}

/// Bytes of one key of type `K` in a payload entry (8 for `u64`, 16 for `u128`).
pub const fn key_length<K>() -> usize {
    std::mem::size_of::<K>()
}

/// Appends `key`'s little-endian bytes (the low bytes of the same number as a `u128`).
fn extend_with_key<K: RowKey>(payload: &mut Vec<u8>, key: K) {
    let wide: u128 = key.into();
    payload.extend_from_slice(&wide.to_le_bytes()[..key_length::<K>()]);
}

/// The key in the first [`key_length`] bytes of `bytes`, little-endian.
fn read_key<K: RowKey>(bytes: &[u8]) -> K {
    let mut wide = [0u8; 16];
    wide[..key_length::<K>()].copy_from_slice(&bytes[..key_length::<K>()]);
    K::try_from(u128::from_le_bytes(wide))
        .ok()
        .expect("a number of key_length::<K>() bytes fits K")
}

/// Key → a row of `A` values (one per action), stored densely.
#[derive(Clone, Debug)]
pub struct KeyedRows<K, const A: usize> {
    index_of_key: FxHashMap<K, u32>,
    rows: Vec<[f32; A]>,
}

impl<K, const A: usize> Default for KeyedRows<K, A> {
    fn default() -> Self {
        Self {
            index_of_key: FxHashMap::default(),
            rows: Vec::new(),
        }
    }
}

impl<K: RowKey, const A: usize> KeyedRows<K, A> {
    /// Number of stored keys.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True if no key is stored.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The row of `key`, if it is stored.
    pub fn get(&self, key: K) -> Option<&[f32; A]> {
        self.index_of_key
            .get(&key)
            .map(|&index| &self.rows[index as usize])
    }

    /// The row of `key`, inserting a zero row if it is not stored yet.
    pub fn get_or_insert(&mut self, key: K) -> &mut [f32; A] {
        let index = self.index_or_insert(key);
        &mut self.rows[index as usize]
    }

    /// Every stored key, in no particular order.
    pub fn keys(&self) -> impl Iterator<Item = K> + '_ {
        self.index_of_key.keys().copied()
    }

    /// Every stored (key, row) pair, sorted by key (the policy format's order).
    pub fn sorted_entries(&self) -> Vec<(K, [f32; A])> {
        let mut entries: Vec<(K, [f32; A])> = self
            .index_of_key
            .iter()
            .map(|(&key, &index)| (key, self.rows[index as usize]))
            .collect();
        entries.sort_unstable_by_key(|&(key, _)| key);
        entries
    }

    /// The dense index of `key`, inserting a zero row if needed. The row count is bounded by the
    /// keys a learner visits (or a decoded table's entries), far below 2³².
    pub fn index_or_insert(&mut self, key: K) -> u32 {
        let next_index = u32::try_from(self.rows.len()).expect("fewer than 2^32 stored rows");
        let index = *self.index_of_key.entry(key).or_insert(next_index);
        if index == next_index {
            self.rows.push([0.0; A]);
        }
        index
    }

    /// The row at a dense index.
    pub fn row(&self, index: u32) -> &[f32; A] {
        &self.rows[index as usize]
    }

    /// The row at a dense index, mutably.
    pub fn row_mut(&mut self, index: u32) -> &mut [f32; A] {
        &mut self.rows[index as usize]
    }

    /// Every row, by dense index.
    pub fn rows(&self) -> &[[f32; A]] {
        &self.rows
    }

    /// Every row, by dense index, mutably.
    pub fn rows_mut(&mut self) -> &mut [[f32; A]] {
        &mut self.rows
    }

    /// Bytes per payload entry: the key and one `f32` per action.
    pub const ENTRY_LENGTH: usize = key_length::<K>() + 4 * A;

    /// The table payload: the entries sorted by key.
    pub fn to_payload(&self) -> Vec<u8> {
        let entries = self.sorted_entries();
        let mut payload = table_prefix(entries.len(), entries.len() * Self::ENTRY_LENGTH, A);
        for (key, values) in entries {
            extend_with_key(&mut payload, key);
            extend_with_values(&mut payload, &values);
        }
        payload
    }

    /// Reads [`KeyedRows::to_payload`], checking that it has `A` actions, then every entry in
    /// order: first its key with `check_key`, then that the keys strictly increase (`unordered`
    /// names the error).
    pub fn from_payload(
        payload: &[u8],
        check_key: impl Fn(K) -> Result<(), PolicyCodecError>,
        unordered: &'static str,
    ) -> Result<Self, PolicyCodecError> {
        let entries = table_entries(payload, Self::ENTRY_LENGTH, A)?;
        let mut rows = Self::default();
        let mut previous_key = None;
        for entry in entries.chunks_exact(Self::ENTRY_LENGTH) {
            let key = read_key::<K>(entry);
            check_key(key)?;
            if previous_key.is_some_and(|previous| previous >= key) {
                return Err(PolicyCodecError::Malformed { what: unordered });
            }
            previous_key = Some(key);
            *rows.get_or_insert(key) = read_values(&entry[key_length::<K>()..]);
        }
        Ok(rows)
    }
}

/// Two tables are equal when they store the same keys with bit-identical rows (so equal tables,
/// and only those, encode to equal bytes). Insertion order does not matter.
impl<K: RowKey, const A: usize> PartialEq for KeyedRows<K, A> {
    fn eq(&self, other: &Self) -> bool {
        self.rows.len() == other.rows.len()
            && self.index_of_key.iter().all(|(&key, &index)| {
                other.get(key).is_some_and(|row| {
                    row.map(f32::to_bits) == self.rows[index as usize].map(f32::to_bits)
                })
            })
    }
}

impl<K: RowKey, const A: usize> Eq for KeyedRows<K, A> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_carries_its_action_count_and_only_a_table_of_that_count_reads_it() {
        // Two actions and u64 keys: entries of 8 + 2 · 4 = 16 bytes after the 8-byte prefix.
        let mut two = KeyedRows::<u64, 2>::default();
        *two.get_or_insert(9) = [1.0, -2.0];
        *two.get_or_insert(3) = [0.5, 0.0];
        let payload = two.to_payload();
        assert_eq!(payload.len(), 8 + 2 * 16);
        assert_eq!(
            payload[..8],
            [2, 0, 0, 0, 2, 0, 0, 0],
            "2 entries, 2 actions"
        );
        assert_eq!(payload[8..16], 3u64.to_le_bytes(), "sorted by key");
        let read = |payload: &[u8]| KeyedRows::<u64, 2>::from_payload(payload, |_| Ok(()), "keys");
        assert_eq!(read(&payload), Ok(two));
        let mismatch = PolicyCodecError::Malformed {
            what: "action count is not the table's",
        };
        assert_eq!(
            KeyedRows::<u64, 5>::from_payload(&payload, |_| Ok(()), "keys"),
            Err(mismatch.clone())
        );
        let mut three_actions = payload;
        three_actions[4] = 3;
        assert_eq!(read(&three_actions), Err(mismatch));
    }
}
