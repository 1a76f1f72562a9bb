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
use crate::agent::keyed_rows::KeyedRows;
use crate::agent::ACTION_COUNT;

/// Tile key → the 5 action weights of that tile. Two policies are equal when they store the same
/// tiles with bit-identical weights (so equal policies, and only those, encode to equal bytes);
/// insertion order does not matter.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TileWeights {
    rows: KeyedRows<u64>,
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

    /// The dense index of a tile, inserting a zero row if needed (there are at most
    /// 6 · 16⁸ < 2³² distinct keys, see the tile-key layout).
    pub(crate) fn index_or_insert(&mut self, key: u64) -> u32 {
        self.rows.index_or_insert(key)
    }

    /// The action values of the state whose active tiles have these dense indices.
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

    /// The weight of (tile with dense index `index`, `action`).
    pub(crate) fn weight_mut(&mut self, index: u32, action: usize) -> &mut f32 {
        &mut self.rows.row_mut(index)[action]
    }
}

/// Bytes per payload entry: `u64` tile key and 5 `f32`.
pub const TILE_ENTRY_LENGTH: usize = KeyedRows::<u64>::ENTRY_LENGTH;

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
        Ok(TileWeights { rows })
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
