//! The KeyCorridor policy: a table from the packed 5×5×3 observation (`u128`) to 5 `f32` action
//! values, every value 0 until the observation is first acted from.
//!
//! Layout: a map from observation to a dense index into a vector of rows, so the learner looks
//! each observation up once per step and keeps its index; and a [`TableTag`] naming this table
//! value, under which an environment may remember the rows of its observations
//! ([`crate::agent::row_memo`]), so that the learner need not look them up at all.

use super::env::ACTION_COUNT;
use crate::agent::action_selection::greedy;
use crate::agent::codec::PolicyCodecError;
use crate::agent::keyed_rows::KeyedRows;
use crate::agent::row_memo::TableTag;

/// Observation → the 5 action values. Two tables are equal when they store the same observations
/// with bit-identical values (so equal tables, and only those, encode to equal bytes); insertion
/// order and tags do not matter.
#[derive(Debug)]
pub struct QTable {
    rows: KeyedRows<u128, ACTION_COUNT>,
    tag: TableTag,
}

impl Default for QTable {
    fn default() -> Self {
        Self::with_rows(KeyedRows::default())
    }
}

/// A clone is another table value: same rows, a fresh tag (the two may store different
/// observations under the same new index from then on).
impl Clone for QTable {
    fn clone(&self) -> Self {
        Self::with_rows(self.rows.clone())
    }
}

impl PartialEq for QTable {
    fn eq(&self, other: &Self) -> bool {
        self.rows == other.rows
    }
}

impl Eq for QTable {}

impl QTable {
    /// The freshly initialised table: every value 0.
    pub fn new() -> Self {
        Self::default()
    }

    fn with_rows(rows: KeyedRows<u128, ACTION_COUNT>) -> Self {
        Self {
            rows,
            tag: TableTag::fresh(),
        }
    }

    /// The tag of this table value, under which environments remember its rows.
    pub(crate) fn tag(&self) -> TableTag {
        self.tag
    }

    /// The 5 action values of an observation (zeros if it is not stored).
    pub fn action_values(&self, observation: u128) -> [f32; ACTION_COUNT] {
        self.rows
            .get(observation)
            .map_or([0.0; ACTION_COUNT], |row| *row)
    }

    /// The greedy action of an observation (lowest index among ties).
    pub fn greedy_action(&self, observation: u128) -> usize {
        greedy(&self.action_values(observation))
    }

    /// Number of stored observations.
    pub fn state_count(&self) -> usize {
        self.rows.len()
    }

    /// Every stored observation, in no particular order.
    pub fn observations(&self) -> impl Iterator<Item = u128> + '_ {
        self.rows.keys()
    }

    /// The values of one observation, inserting a zero row if it is not stored yet.
    pub fn action_values_mut(&mut self, observation: u128) -> &mut [f32; ACTION_COUNT] {
        self.rows.get_or_insert(observation)
    }

    /// Every stored (observation, values) pair, sorted by observation (the policy format's order).
    pub fn sorted_entries(&self) -> Vec<(u128, [f32; ACTION_COUNT])> {
        self.rows.sorted_entries()
    }

    /// The dense index of an observation, inserting a zero row if needed.
    pub(crate) fn index_or_insert(&mut self, observation: u128) -> u32 {
        self.rows.index_or_insert(observation)
    }

    /// The row at a dense index.
    pub(crate) fn row(&self, index: u32) -> &[f32; ACTION_COUNT] {
        self.rows.row(index)
    }

    /// The row at a dense index, mutably.
    pub(crate) fn row_mut(&mut self, index: u32) -> &mut [f32; ACTION_COUNT] {
        self.rows.row_mut(index)
    }
}

/// Bytes per payload entry: `u128` observation and 5 `f32`.
pub const Q_ENTRY_LENGTH: usize = KeyedRows::<u128, ACTION_COUNT>::ENTRY_LENGTH;

impl QTable {
    /// The policy-codec payload: entries sorted by observation (`docs/policy-format.md`).
    pub fn to_payload(&self) -> Vec<u8> {
        self.rows.to_payload()
    }

    /// Reads [`QTable::to_payload`], checking every entry.
    pub fn from_payload(payload: &[u8]) -> Result<Self, PolicyCodecError> {
        let rows = KeyedRows::from_payload(
            payload,
            |_| Ok(()),
            "observations are not strictly increasing",
        )?;
        Ok(QTable::with_rows(rows))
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

    #[test]
    fn a_clone_is_equal_but_has_its_own_tag() {
        let mut table = QTable::new();
        table.action_values_mut(3)[1] = 2.0;
        let clone = table.clone();
        assert_eq!(clone, table);
        assert_ne!(clone.tag(), table.tag());
        assert_ne!(QTable::new().tag(), QTable::new().tag());
    }
}
