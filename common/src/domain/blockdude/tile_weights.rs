//! The Block Dude policy: a linear action-value function over tile features, one `f32` weight per
//! (tile, action), all weights 0 until a tile is first updated.
//!
//! `Q(s, a)` = the sum over the 6 active tiles of `s` (see [`super::tile_coding`]) of the tile's
//! weight for `a`; a tile never updated contributes 0 and is not stored. The layout is a map from
//! tile key to a dense index into a vector of weight rows, so the learner can hold indices across a
//! step and touch each weight without hashing twice.

use super::tile_coding::{TileCoding, FEATURE_COUNT, TILING_COUNT};
use crate::agent::action_selection::greedy;
use crate::agent::codec::PolicyCodecError;
use crate::agent::table_payload::{extend_with_values, read_values, table_entries, table_prefix};
use crate::agent::ACTION_COUNT;
use rustc_hash::FxHashMap;

/// Tile key → the 5 action weights of that tile.
#[derive(Clone, Debug, Default)]
pub struct TileWeights {
    index_of_tile: FxHashMap<u64, u32>,
    rows: Vec<[f32; ACTION_COUNT]>,
}

impl TileWeights {
    /// The freshly initialised policy: no tiles, every action value 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// The 5 action values of a feature vector (sums over tilings 0..6 in order, in `f32`).
    pub fn action_values(&self, features: &[f32; FEATURE_COUNT]) -> [f32; ACTION_COUNT] {
        let mut values = [0.0f32; ACTION_COUNT];
        for key in TileCoding::new().active_tiles(features) {
            if let Some(row) = self.tile_values(key) {
                for (value, weight) in values.iter_mut().zip(row) {
                    *value += weight;
                }
            }
        }
        values
    }

    /// The greedy action of a feature vector (lowest index among ties).
    pub fn greedy_action(&self, features: &[f32; FEATURE_COUNT]) -> usize {
        greedy(&self.action_values(features))
    }

    /// Number of stored tiles (tiles that have been updated at least once).
    pub fn tile_count(&self) -> usize {
        self.rows.len()
    }

    /// The weights of one tile, if it is stored.
    pub fn tile_values(&self, key: u64) -> Option<&[f32; ACTION_COUNT]> {
        self.index_of_tile
            .get(&key)
            .map(|&index| &self.rows[index as usize])
    }

    /// The weights of one tile, inserting a zero row if it is not stored yet.
    pub fn tile_values_mut(&mut self, key: u64) -> &mut [f32; ACTION_COUNT] {
        let index = self.index_or_insert(key);
        &mut self.rows[index as usize]
    }

    /// Every stored (tile key, weights) pair, sorted by key (the canonical order of the policy format).
    pub fn sorted_entries(&self) -> Vec<(u64, [f32; ACTION_COUNT])> {
        let mut entries: Vec<(u64, [f32; ACTION_COUNT])> = self
            .index_of_tile
            .iter()
            .map(|(&key, &index)| (key, self.rows[index as usize]))
            .collect();
        entries.sort_unstable_by_key(|&(key, _)| key);
        entries
    }

    /// The dense index of a tile, inserting a zero row if needed. There are at most
    /// 6 · 16⁸ < 2³² distinct keys (see the tile-key layout), so the index fits a `u32`.
    pub(crate) fn index_or_insert(&mut self, key: u64) -> u32 {
        let next_index = self.rows.len() as u32;
        let index = *self.index_of_tile.entry(key).or_insert(next_index);
        if index == next_index {
            self.rows.push([0.0; ACTION_COUNT]);
        }
        index
    }

    /// The action values of the state whose active tiles have these dense indices.
    pub(crate) fn values_at(&self, indices: &[u32; TILING_COUNT]) -> [f32; ACTION_COUNT] {
        let mut values = [0.0f32; ACTION_COUNT];
        for &index in indices {
            let row = &self.rows[index as usize];
            for (value, weight) in values.iter_mut().zip(row) {
                *value += weight;
            }
        }
        values
    }

    /// The weight of (tile with dense index `index`, `action`).
    pub(crate) fn weight_mut(&mut self, index: u32, action: usize) -> &mut f32 {
        &mut self.rows[index as usize][action]
    }
}

/// Two policies are equal when they store the same tiles with bit-identical weights (so equal
/// policies, and only those, encode to equal bytes). Insertion order does not matter.
impl PartialEq for TileWeights {
    fn eq(&self, other: &Self) -> bool {
        self.rows.len() == other.rows.len()
            && self.index_of_tile.iter().all(|(&key, &index)| {
                other.tile_values(key).is_some_and(|row| {
                    row.map(f32::to_bits) == self.rows[index as usize].map(f32::to_bits)
                })
            })
    }
}

impl Eq for TileWeights {}

/// Bytes per payload entry: `u64` tile key and 5 `f32`.
pub const TILE_ENTRY_LENGTH: usize = 8 + 4 * ACTION_COUNT;

impl TileWeights {
    /// The policy-codec payload: entries sorted by tile key (`docs/policy-format.md`).
    pub fn to_payload(&self) -> Vec<u8> {
        let entries = self.sorted_entries();
        let mut payload = table_prefix(entries.len(), entries.len() * TILE_ENTRY_LENGTH);
        for (key, values) in entries {
            payload.extend_from_slice(&key.to_le_bytes());
            extend_with_values(&mut payload, &values);
        }
        payload
    }

    /// Reads [`TileWeights::to_payload`], checking every entry.
    pub fn from_payload(payload: &[u8]) -> Result<Self, PolicyCodecError> {
        let entries = table_entries(payload, TILE_ENTRY_LENGTH)?;
        let mut weights = TileWeights::new();
        let mut previous_key = None;
        for entry in entries.chunks_exact(TILE_ENTRY_LENGTH) {
            let key = u64::from_le_bytes(entry[..8].try_into().expect("8 bytes"));
            if (key >> (4 * FEATURE_COUNT)) >= TILING_COUNT as u64 {
                return Err(PolicyCodecError::Malformed {
                    what: "tile key names a tiling outside 0..6",
                });
            }
            if previous_key.is_some_and(|previous| previous >= key) {
                return Err(PolicyCodecError::Malformed {
                    what: "tile keys are not strictly increasing",
                });
            }
            previous_key = Some(key);
            *weights.tile_values_mut(key) = read_values(&entry[8..]);
        }
        Ok(weights)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fresh_policy_values_everything_at_zero() {
        let weights = TileWeights::new();
        assert_eq!(weights.action_values(&[0.3; 8]), [0.0; 5]);
        assert_eq!(weights.greedy_action(&[0.3; 8]), 0);
        assert_eq!(weights.tile_count(), 0);
    }

    #[test]
    fn action_values_sum_the_active_tiles() {
        let features = [0.5f32, 0.0, 1.0, 0.0, 0.0, 0.0, 0.2, 0.9];
        let keys = TileCoding::new().active_tiles(&features);
        let mut weights = TileWeights::new();
        weights.tile_values_mut(keys[0])[3] = 1.5;
        weights.tile_values_mut(keys[4])[3] = 0.25;
        weights.tile_values_mut(keys[4])[1] = -2.0;
        assert_eq!(
            weights.action_values(&features),
            [0.0, -2.0, 0.0, 1.75, 0.0]
        );
        assert_eq!(weights.greedy_action(&features), 3);
        assert_eq!(weights.tile_count(), 2);
        // A vector far away shares none of these tiles.
        assert_eq!(weights.action_values(&[0.0; 8]), [0.0; 5]);
    }

    #[test]
    fn equality_ignores_insertion_order_but_not_values() {
        let mut first = TileWeights::new();
        first.tile_values_mut(7)[0] = 1.0;
        first.tile_values_mut(3)[4] = -1.0;
        let mut second = TileWeights::new();
        second.tile_values_mut(3)[4] = -1.0;
        second.tile_values_mut(7)[0] = 1.0;
        assert_eq!(first, second);
        assert_eq!(
            first.sorted_entries(),
            vec![
                (3, [0.0, 0.0, 0.0, 0.0, -1.0]),
                (7, [1.0, 0.0, 0.0, 0.0, 0.0])
            ]
        );
        second.tile_values_mut(7)[0] = 1.5;
        assert_ne!(first, second);
        second.tile_values_mut(7)[0] = 1.0;
        second.tile_values_mut(9);
        assert_ne!(first, second, "an extra stored tile makes policies differ");
    }
}
