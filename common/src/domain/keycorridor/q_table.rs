//! The KeyCorridor policy: a table from the packed 5×5×3 observation (`u128`) to 5 `f32` action
//! values, every value 0 until the observation is first acted from.
//!
//! Layout: a map from observation to a dense index into a vector of rows, so the learner looks
//! each observation up once per step and keeps its index.

use crate::agent::action_selection::greedy;
use crate::agent::codec::PolicyCodecError;
use crate::agent::table_payload::{extend_with_values, read_values, table_entries, table_prefix};
use crate::agent::ACTION_COUNT;
use rustc_hash::FxHashMap;

/// Observation → the 5 action values.
#[derive(Clone, Debug, Default)]
pub struct QTable {
    index_of_observation: FxHashMap<u128, u32>,
    rows: Vec<[f32; ACTION_COUNT]>,
}

impl QTable {
    /// The freshly initialised table: every value 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// The 5 action values of an observation (zeros if it is not stored).
    pub fn action_values(&self, observation: u128) -> [f32; ACTION_COUNT] {
        self.index_of_observation
            .get(&observation)
            .map_or([0.0; ACTION_COUNT], |&index| self.rows[index as usize])
    }

    /// The greedy action of an observation (lowest index among ties).
    pub fn greedy_action(&self, observation: u128) -> usize {
        greedy(&self.action_values(observation))
    }

    /// Number of stored observations.
    pub fn state_count(&self) -> usize {
        self.rows.len()
    }

    /// The values of one observation, inserting a zero row if it is not stored yet.
    pub fn action_values_mut(&mut self, observation: u128) -> &mut [f32; ACTION_COUNT] {
        let index = self.index_or_insert(observation);
        &mut self.rows[index as usize]
    }

    /// Every stored (observation, values) pair, sorted by observation (the policy format's order).
    pub fn sorted_entries(&self) -> Vec<(u128, [f32; ACTION_COUNT])> {
        let mut entries: Vec<(u128, [f32; ACTION_COUNT])> = self
            .index_of_observation
            .iter()
            .map(|(&observation, &index)| (observation, self.rows[index as usize]))
            .collect();
        entries.sort_unstable_by_key(|&(observation, _)| observation);
        entries
    }

    /// The dense index of an observation, inserting a zero row if needed. The row count is bounded
    /// by the states a learner visits (or a decoded table's entries), far below 2³².
    pub(crate) fn index_or_insert(&mut self, observation: u128) -> u32 {
        let next_index = u32::try_from(self.rows.len()).expect("fewer than 2^32 stored states");
        let index = *self
            .index_of_observation
            .entry(observation)
            .or_insert(next_index);
        if index == next_index {
            self.rows.push([0.0; ACTION_COUNT]);
        }
        index
    }

    /// The row at a dense index.
    pub(crate) fn row(&self, index: u32) -> &[f32; ACTION_COUNT] {
        &self.rows[index as usize]
    }

    /// The row at a dense index, mutably.
    pub(crate) fn row_mut(&mut self, index: u32) -> &mut [f32; ACTION_COUNT] {
        &mut self.rows[index as usize]
    }
}

/// Two tables are equal when they store the same observations with bit-identical values (so equal
/// tables, and only those, encode to equal bytes). Insertion order does not matter.
impl PartialEq for QTable {
    fn eq(&self, other: &Self) -> bool {
        self.rows.len() == other.rows.len()
            && self
                .index_of_observation
                .iter()
                .all(|(&observation, &index)| {
                    other
                        .index_of_observation
                        .get(&observation)
                        .is_some_and(|&other_index| {
                            other.rows[other_index as usize].map(f32::to_bits)
                                == self.rows[index as usize].map(f32::to_bits)
                        })
                })
    }
}

impl Eq for QTable {}

/// Bytes per payload entry: `u128` observation and 5 `f32`.
pub const Q_ENTRY_LENGTH: usize = 16 + 4 * ACTION_COUNT;

impl QTable {
    /// The policy-codec payload: entries sorted by observation (`docs/policy-format.md`).
    pub fn to_payload(&self) -> Vec<u8> {
        let entries = self.sorted_entries();
        let mut payload = table_prefix(entries.len(), entries.len() * Q_ENTRY_LENGTH);
        for (observation, values) in entries {
            payload.extend_from_slice(&observation.to_le_bytes());
            extend_with_values(&mut payload, &values);
        }
        payload
    }

    /// Reads [`QTable::to_payload`], checking every entry.
    pub fn from_payload(payload: &[u8]) -> Result<Self, PolicyCodecError> {
        let entries = table_entries(payload, Q_ENTRY_LENGTH)?;
        let mut table = QTable::new();
        let mut previous_observation = None;
        for entry in entries.chunks_exact(Q_ENTRY_LENGTH) {
            let observation = u128::from_le_bytes(entry[..16].try_into().expect("16 bytes"));
            if previous_observation.is_some_and(|previous| previous >= observation) {
                return Err(PolicyCodecError::Malformed {
                    what: "observations are not strictly increasing",
                });
            }
            previous_observation = Some(observation);
            *table.action_values_mut(observation) = read_values(&entry[16..]);
        }
        Ok(table)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_observations_are_worth_zero_and_are_not_stored() {
        let table = QTable::new();
        assert_eq!(table.action_values(42), [0.0; 5]);
        assert_eq!(table.greedy_action(42), 0);
        assert_eq!(table.state_count(), 0);
    }

    #[test]
    fn stored_values_are_read_back_and_sorted_by_observation() {
        let mut table = QTable::new();
        table.action_values_mut(u128::MAX)[2] = 3.0;
        table.action_values_mut(5)[4] = -1.0;
        assert_eq!(table.action_values(u128::MAX), [0.0, 0.0, 3.0, 0.0, 0.0]);
        assert_eq!(table.greedy_action(u128::MAX), 2);
        assert_eq!(table.greedy_action(5), 0);
        assert_eq!(table.state_count(), 2);
        assert_eq!(
            table.sorted_entries(),
            vec![
                (5, [0.0, 0.0, 0.0, 0.0, -1.0]),
                (u128::MAX, [0.0, 0.0, 3.0, 0.0, 0.0])
            ]
        );
    }

    #[test]
    fn equality_ignores_insertion_order_but_not_bits() {
        let mut first = QTable::new();
        first.action_values_mut(1)[0] = 1.0;
        first.action_values_mut(2)[1] = 2.0;
        let mut second = QTable::new();
        second.action_values_mut(2)[1] = 2.0;
        second.action_values_mut(1)[0] = 1.0;
        assert_eq!(first, second);
        second.action_values_mut(1)[0] = -0.0;
        first.action_values_mut(1)[0] = 0.0;
        assert_ne!(first, second, "0.0 and -0.0 encode differently");
    }
}
