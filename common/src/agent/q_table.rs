//! The built-in Q-table: a table from an observation key `K` (an unsigned integer: KeyCorridor's
//! packed 5×5×3 view is a `u128`, the chain's position a `u64`) to `A` `f32` action values, `A`
//! the domain's action count, every value 0 until the observation is first acted from.
//!
//! Layout: a map from observation to a dense index into a vector of rows ([`KeyedRows`]), so the
//! learner looks each observation up once per step and keeps its index; and a [`TableTag`] naming this table value, under which an
//! environment may remember the rows of its observations ([`super::row_memo`]), so that the
//! learner need not look them up at all.

use super::action_selection::{greedy, Greedy};
use super::codec::PolicyCodecError;
use super::keyed_rows::{KeyedRows, RowKey};
use super::row_memo::TableTag;

/// Observation → its `A` action values. Two tables are equal when they store the same
/// observations with bit-identical values (so equal tables, and only those, encode to equal
/// bytes); insertion order and tags do not matter.
#[derive(Debug)]
pub struct QTable<K, const A: usize> {
    rows: KeyedRows<K, A>,
    /// Each row's [`Greedy`] summary, by dense index, kept equal to the row's by every change.
    greedy: Vec<Greedy>,
    tag: TableTag,
}

impl<K, const A: usize> Default for QTable<K, A> {
    fn default() -> Self {
        Self {
            rows: KeyedRows::default(),
            greedy: Vec::new(),
            tag: TableTag::fresh(),
        }
    }
}

/// A clone is another table value: same rows, a fresh tag (the two may store different
/// observations under the same new index from then on).
impl<K: Clone, const A: usize> Clone for QTable<K, A> {
    fn clone(&self) -> Self {
        Self {
            rows: self.rows.clone(),
            greedy: self.greedy.clone(),
            tag: TableTag::fresh(),
        }
    }
}

impl<K: RowKey, const A: usize> PartialEq for QTable<K, A> {
    fn eq(&self, other: &Self) -> bool {
        self.rows == other.rows
    }
}

impl<K: RowKey, const A: usize> Eq for QTable<K, A> {}

impl<K: RowKey, const A: usize> QTable<K, A> {
    fn with_rows(rows: KeyedRows<K, A>) -> Self {
        Self {
            greedy: rows.rows().iter().map(Greedy::of).collect(),
            rows,
            tag: TableTag::fresh(),
        }
    }
}

impl<K: RowKey, const A: usize> QTable<K, A> {
    /// The freshly initialised table: every value 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// The tag of this table value, under which environments remember its rows.
    pub(crate) fn tag(&self) -> TableTag {
        self.tag
    }

    /// The action values of an observation (zeros if it is not stored).
    pub fn action_values(&self, observation: K) -> [f32; A] {
        self.rows.get(observation).map_or([0.0; A], |row| *row)
    }

    /// The greedy action of an observation (lowest index among ties).
    pub fn greedy_action(&self, observation: K) -> usize {
        greedy(&self.action_values(observation))
    }

    /// Number of stored observations.
    pub fn state_count(&self) -> usize {
        self.rows.len()
    }

    /// Every stored observation, in no particular order.
    pub fn observations(&self) -> impl Iterator<Item = K> + '_ {
        self.rows.keys()
    }

    /// Sets the values of one observation, inserting its row if it is not stored yet.
    pub fn set_action_values(&mut self, observation: K, values: [f32; A]) {
        let index = self.index_or_insert(observation);
        *self.rows.row_mut(index) = values;
        self.greedy[index as usize] = Greedy::of(&values);
    }

    /// Sets one action's value of one observation, inserting its row (zeros) if it is not stored
    /// yet.
    pub fn set_action_value(&mut self, observation: K, action: usize, value: f32) {
        let index = self.index_or_insert(observation);
        self.set(index, action, value);
    }

    /// Every stored (observation, values) pair, sorted by observation (the policy format's order).
    pub fn sorted_entries(&self) -> Vec<(K, [f32; A])> {
        self.rows.sorted_entries()
    }

    /// The dense index of an observation, inserting a zero row if needed.
    pub(crate) fn index_or_insert(&mut self, observation: K) -> u32 {
        let index = self.rows.index_or_insert(observation);
        if index as usize == self.greedy.len() {
            self.greedy.push(Greedy::of(&[0.0; A]));
        }
        index
    }

    /// The row at a dense index.
    pub(crate) fn row(&self, index: u32) -> &[f32; A] {
        self.rows.row(index)
    }

    /// The [`Greedy`] summary of the row at a dense index: what choosing from it needs, without
    /// reading it.
    #[inline]
    pub(crate) fn greedy(&self, index: u32) -> Greedy {
        self.greedy[index as usize]
    }

    /// Sets one value of the row at a dense index, and the row's summary with it.
    #[inline]
    pub(crate) fn set(&mut self, index: u32, action: usize, value: f32) {
        let row = self.rows.row_mut(index);
        row[action] = value;
        let greedy = &mut self.greedy[index as usize];
        *greedy = greedy.after_set(row, action, value);
    }

    /// Bytes per payload entry: the observation's bytes and `A` `f32` (KeyCorridor: 16 + 20).
    pub const ENTRY_LENGTH: usize = KeyedRows::<K, A>::ENTRY_LENGTH;

    /// The table payload (`docs/policy-format.md`): entry count, action count `A`, then the
    /// entries sorted by observation. The codec's Q-table kind is KeyCorridor's table in it.
    pub fn to_payload(&self) -> Vec<u8> {
        self.rows.to_payload()
    }

    /// Reads [`QTable::to_payload`], checking the action count (it must be `A`) and every entry.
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

    /// KeyCorridor's table: `u128` observations, 5 actions.
    type Table = QTable<u128, 5>;

    #[test]
    fn unknown_observations_are_worth_zero_and_are_not_stored() {
        let table = Table::new();
        assert_eq!(table.action_values(42), [0.0; 5]);
        assert_eq!(table.greedy_action(42), 0);
        assert_eq!(table.state_count(), 0);
    }

    #[test]
    fn stored_values_are_read_back_and_sorted_by_observation() {
        let mut table = Table::new();
        table.set_action_value(u128::MAX, 2, 3.0);
        table.set_action_value(5, 4, -1.0);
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
    fn every_row_keeps_its_greedy_summary() {
        let mut table = Table::new();
        let index = table.index_or_insert(9);
        assert_eq!(table.greedy(index), Greedy::of(&[0.0; 5]));
        table.set(index, 2, 1.0);
        table.set(index, 4, 1.0);
        assert_eq!(table.greedy(index).ties, 0b10100);
        table.set(index, 2, -1.0);
        table.set(index, 4, -2.0);
        assert_eq!(
            table.greedy(index),
            Greedy::of(&[0.0, 0.0, -1.0, 0.0, -2.0])
        );
        table.set_action_values(9, [3.0, 1.0, 3.0, 0.0, 0.0]);
        assert_eq!(table.greedy(index).ties, 0b101);
        let read_back = Table::from_payload(&table.to_payload()).unwrap();
        let clone = table.clone();
        for copy in [read_back, clone] {
            assert_eq!(copy.greedy(0), Greedy::of(&[3.0, 1.0, 3.0, 0.0, 0.0]));
        }
    }

    #[test]
    fn equality_ignores_insertion_order_but_not_bits() {
        let mut first = Table::new();
        first.set_action_value(1, 0, 1.0);
        first.set_action_value(2, 1, 2.0);
        let mut second = Table::new();
        second.set_action_value(2, 1, 2.0);
        second.set_action_value(1, 0, 1.0);
        assert_eq!(first, second);
        second.set_action_value(1, 0, -0.0);
        first.set_action_value(1, 0, 0.0);
        assert_ne!(first, second, "0.0 and -0.0 encode differently");
    }

    #[test]
    fn a_clone_is_equal_but_has_its_own_tag() {
        let mut table = Table::new();
        table.set_action_value(3, 1, 2.0);
        let clone = table.clone();
        assert_eq!(clone, table);
        assert_ne!(clone.tag(), table.tag());
        assert_ne!(Table::new().tag(), Table::new().tag());
    }

    #[test]
    fn a_table_of_another_key_and_action_count_round_trips_through_its_payload() {
        // u64 keys and 3 actions: entries of 8 + 12 bytes; a 5-action table refuses the payload.
        let mut table = QTable::<u64, 3>::new();
        table.set_action_value(7, 2, 1.5);
        table.set_action_value(2, 0, -4.0);
        assert_eq!(QTable::<u64, 3>::ENTRY_LENGTH, 20);
        assert_eq!(table.greedy_action(7), 2);
        let payload = table.to_payload();
        assert_eq!(payload.len(), 8 + 2 * 20);
        assert_eq!(QTable::<u64, 3>::from_payload(&payload), Ok(table));
        assert!(matches!(
            QTable::<u64, 5>::from_payload(&payload),
            Err(PolicyCodecError::Malformed { .. })
        ));
    }
}
