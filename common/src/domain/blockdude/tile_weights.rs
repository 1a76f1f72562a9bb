//! The Block Dude policy: a linear action-value function over tile features, one `f32` weight per
//! (tile, action), all weights 0 until a tile is first updated.
//!
//! `Q(s, a)` = the sum over the 6 active tiles of `s` (see [`super::tile_coding`]) of the tile's
//! weight for `a`; a tile never updated contributes 0 and is not stored. The layout is a map from
//! tile key to a dense index into a vector of weight rows, so the learner can hold indices across a
//! step and touch each weight without hashing twice.
//!
//! Beside the weights, a memo of feature vectors (their `f32` bits), each with the dense indices of
//! its 6 tiles, once they are all stored, and the feature vector that followed each action from it
//! the last time the learner took that action there. The learner asks it first: a successor that is
//! the feature vector remembered costs a comparison of 8 bit patterns (Block Dude's dynamics are
//! deterministic, so on a small map nearly every step is one), another a hash of them, and one not
//! remembered at all the tile coding and 6 lookups. Rows are never removed, so a remembered index
//! stays right, and a feature vector not remembered is coded and its tiles stored exactly as
//! without the memo: the tiles, their order and every weight are the same either way. The memo is
//! no part of the policy: equality and the payload ignore it.

use super::env::ACTION_COUNT;
use super::tile_coding::{TileCoding, FEATURE_COUNT, TILING_COUNT};
use crate::agent::action_selection::greedy;
use crate::agent::codec::PolicyCodecError;
use crate::agent::keyed_rows::KeyedRows;
use rustc_hash::FxHashMap;

/// Most feature vectors the memo of [`TileWeights::stored_tiles`] holds (about 11 MiB with its
/// hash map); past it, new feature vectors are coded every time they are seen.
const MAX_REMEMBERED_FEATURES: usize = 1 << 16;

/// A feature vector the memo remembers.
#[derive(Clone, Debug)]
struct RememberedFeatures {
    /// The feature vector's `f32` bits.
    bits: [u32; FEATURE_COUNT],
    /// The dense indices of its 6 tiles, tiling 0 first.
    tiles: [u32; TILING_COUNT],
    /// For each action, the position in the memo of the feature vector that followed it from
    /// this one the last time (if it is remembered).
    successors: [Option<u32>; ACTION_COUNT],
}

/// The dense indices of a feature vector's 6 stored tiles, and its position in the memo if it is
/// remembered there (from [`TileWeights::stored_tiles`] and [`TileWeights::stored_successor`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct StoredTiles {
    /// The dense indices, tiling 0 first.
    pub(crate) indices: [u32; TILING_COUNT],
    /// The feature vector's position in the memo.
    remembered: Option<u32>,
}

/// Tile key → the 5 action weights of that tile. Two policies are equal when they store the same
/// tiles with bit-identical weights (so equal policies, and only those, encode to equal bytes);
/// insertion order and the memo do not matter.
#[derive(Clone, Debug, Default)]
pub struct TileWeights {
    rows: KeyedRows<u64, ACTION_COUNT>,
    /// The remembered feature vectors, in the order first seen.
    remembered: Vec<RememberedFeatures>,
    /// A remembered feature vector's `f32` bits → its position in `remembered`.
    position_of_features: FxHashMap<[u32; FEATURE_COUNT], u32>,
}

impl PartialEq for TileWeights {
    fn eq(&self, other: &Self) -> bool {
        self.rows == other.rows
    }
}

impl Eq for TileWeights {}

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

    /// Every stored tile key, in no particular order.
    pub fn tile_keys(&self) -> impl Iterator<Item = u64> + '_ {
        self.rows.keys()
    }

    /// The weights of one tile, if it is stored.
    pub fn tile_values(&self, key: u64) -> Option<&[f32; ACTION_COUNT]> {
        self.rows.get(key)
    }

    /// The weights of one tile, inserting a zero row if it is not stored yet.
    pub fn tile_values_mut(&mut self, key: u64) -> &mut [f32; ACTION_COUNT] {
        self.rows.get_or_insert(key)
    }

    /// Every stored (tile key, weights) pair, sorted by key (the canonical order of the policy format).
    pub fn sorted_entries(&self) -> Vec<(u64, [f32; ACTION_COUNT])> {
        self.rows.sorted_entries()
    }

    /// The dense indices of the active tiles of `features`, tiling 0 first, storing the tiles not
    /// stored yet (there are at most 6 · 16⁸ < 2³² distinct keys, see the tile-key layout).
    pub(crate) fn stored_tiles(&mut self, features: &[f32; FEATURE_COUNT]) -> StoredTiles {
        let bits = features.map(f32::to_bits);
        if let Some(&position) = self.position_of_features.get(&bits) {
            return StoredTiles {
                indices: self.remembered[position as usize].tiles,
                remembered: Some(position),
            };
        }
        let indices = TileCoding::new()
            .active_tiles(features)
            .map(|key| self.rows.index_or_insert(key));
        let mut remembered = None;
        if self.remembered.len() < MAX_REMEMBERED_FEATURES {
            let position = self.remembered.len() as u32;
            self.remembered.push(RememberedFeatures {
                bits,
                tiles: indices,
                successors: [None; ACTION_COUNT],
            });
            self.position_of_features.insert(bits, position);
            remembered = Some(position);
        }
        StoredTiles {
            indices,
            remembered,
        }
    }

    /// [`TileWeights::stored_tiles`] of `features`, which followed `action` from the feature
    /// vector of `previous`: the successor remembered for that action if it has the same bits,
    /// else a lookup that remembers `features` as that successor.
    #[inline]
    pub(crate) fn stored_successor(
        &mut self,
        previous: &StoredTiles,
        action: usize,
        features: &[f32; FEATURE_COUNT],
    ) -> StoredTiles {
        let bits = features.map(f32::to_bits);
        let Some(previous) = previous.remembered else {
            return self.stored_tiles(features);
        };
        if let Some(position) = self.remembered[previous as usize].successors[action] {
            let successor = &self.remembered[position as usize];
            if successor.bits == bits {
                return StoredTiles {
                    indices: successor.tiles,
                    remembered: Some(position),
                };
            }
        }
        let stored = self.stored_tiles(features);
        if stored.remembered.is_some() {
            self.remembered[previous as usize].successors[action] = stored.remembered;
        }
        stored
    }

    /// The action values of the state whose active tiles have these dense indices.
    #[inline]
    pub(crate) fn values_at(&self, indices: &[u32; TILING_COUNT]) -> [f32; ACTION_COUNT] {
        let mut values = [0.0f32; ACTION_COUNT];
        for &index in indices {
            let row = self.rows.row(index);
            for (value, weight) in values.iter_mut().zip(row) {
                *value += weight;
            }
        }
        values
    }

    /// The value of `action` in the state whose active tiles have these dense indices: the same sum,
    /// in the same order, as that action's entry of [`TileWeights::values_at`].
    #[inline]
    pub(crate) fn value_at(&self, indices: &[u32; TILING_COUNT], action: usize) -> f32 {
        let mut value = 0.0f32;
        for &index in indices {
            value += self.rows.row(index)[action];
        }
        value
    }

    /// Every weight, the weight of (tile with dense index `index`, `action`) at
    /// `index · 5 + action`.
    pub(crate) fn flat_weights_mut(&mut self) -> &mut [f32] {
        self.rows.rows_mut().as_flattened_mut()
    }
}

/// Bytes per payload entry: `u64` tile key and 5 `f32`.
pub const TILE_ENTRY_LENGTH: usize = KeyedRows::<u64, ACTION_COUNT>::ENTRY_LENGTH;

impl TileWeights {
    /// The policy-codec payload: entries sorted by tile key (`docs/policy-format.md`).
    pub fn to_payload(&self) -> Vec<u8> {
        self.rows.to_payload()
    }

    /// Reads [`TileWeights::to_payload`], checking every entry.
    pub fn from_payload(payload: &[u8]) -> Result<Self, PolicyCodecError> {
        let tiling_in_range = |key: u64| {
            if (key >> (4 * FEATURE_COUNT)) < TILING_COUNT as u64 {
                Ok(())
            } else {
                Err(PolicyCodecError::Malformed {
                    what: "tile key names a tiling outside 0..6",
                })
            }
        };
        let rows = KeyedRows::from_payload(
            payload,
            tiling_in_range,
            "tile keys are not strictly increasing",
        )?;
        Ok(TileWeights {
            rows,
            ..TileWeights::default()
        })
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

    #[test]
    fn remembered_tiles_are_the_tiles_coded_and_equality_ignores_the_memo() {
        let features = [0.5f32, 0.0, 1.0, 0.0, 0.0, 0.0, 0.2, 0.9];
        let mut weights = TileWeights::new();
        let first = weights.stored_tiles(&features).indices;
        assert_eq!(weights.tile_count(), 6);
        assert_eq!(weights.stored_tiles(&features).indices, first, "remembered");
        let keys = TileCoding::new().active_tiles(&features);
        for (key, &index) in keys.iter().zip(&first) {
            *weights.tile_values_mut(*key) = [index as f32; ACTION_COUNT];
        }
        assert_eq!(weights.values_at(&first)[2], weights.value_at(&first, 2));
        assert_eq!(weights.value_at(&first, 2), (0..6).sum::<u32>() as f32);
        let mut without_memo = TileWeights::new();
        for (key, &index) in keys.iter().zip(&first) {
            *without_memo.tile_values_mut(*key) = [index as f32; ACTION_COUNT];
        }
        assert_eq!(weights, without_memo);
        assert_eq!(weights.to_payload(), without_memo.to_payload());
    }

    #[test]
    fn a_successor_has_the_stored_tiles_of_its_features_whatever_followed_before() {
        let [a, b, c] = [
            [0.5f32, 0.0, 1.0, 0.0, 0.0, 0.0, 0.2, 0.9],
            [0.0; 8],
            [1.0; 8],
        ];
        // The same feature vectors stored in the same order without successors: the same tiles
        // and memo positions.
        let mut plain = TileWeights::new();
        let [plain_a, plain_b, plain_c] = [a, b, c].map(|features| plain.stored_tiles(&features));

        let mut weights = TileWeights::new();
        let from_a = weights.stored_tiles(&a);
        assert_eq!(from_a, plain_a);
        assert_eq!(
            weights.stored_successor(&from_a, 3, &b),
            plain_b,
            "looked up"
        );
        assert_eq!(weights.tile_count(), 12);
        assert_eq!(
            weights.stored_successor(&from_a, 3, &b),
            plain_b,
            "remembered"
        );
        assert_eq!(
            weights.stored_successor(&from_a, 3, &c),
            plain_c,
            "another successor"
        );
        assert_eq!(weights.stored_successor(&from_a, 3, &c), plain_c);
        assert_eq!(
            weights.stored_successor(&from_a, 3, &b),
            plain_b,
            "the first again"
        );
        assert_eq!(
            weights.stored_successor(&from_a, 1, &c),
            plain_c,
            "another action"
        );
        assert_eq!(weights.tile_count(), 18);
        assert_eq!(weights, plain);
    }
}
