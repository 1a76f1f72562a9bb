//! A table's row remembered beside an environment's cached observation, so that a tabular
//! learner need not hash the observation's key at every step.
//!
//! An environment that caches its observations (KeyCorridor keeps one per grid variant, cell and
//! direction) can also keep, beside each, the dense row index ([`super::keyed_rows::KeyedRows`])
//! that one table gave that observation. The table is named by its [`TableTag`], which no other
//! table value of the process shares (a clone gets a new one: two clones may give the same new
//! index to different observations). Rows are never removed from a table, so a remembered row
//! stays right for as long as the table lives, and a learner that finds none looks the key up
//! and inserts it exactly as it would have without the memo: the rows, their order and every
//! value are the same either way.

use std::sync::atomic::{AtomicU64, Ordering};

/// A tag no other table value of this process has.
#[derive(Debug, PartialEq, Eq, Clone, Copy)]
pub struct TableTag(u64);

/// The last tag handed out.
static LAST_TAG: AtomicU64 = AtomicU64::new(0);

impl TableTag {
    /// A tag never handed out before (2⁶⁴ tags last any process).
    pub fn fresh() -> Self {
        Self(LAST_TAG.fetch_add(1, Ordering::Relaxed) + 1)
    }
}

/// What an environment remembers of the rows of its current observation. An environment without
/// such a memo keeps the provided methods: it remembers nothing.
pub trait RowMemo {
    /// The row that the table tagged `table` gave the current observation, if it was remembered.
    fn remembered_row(&self, table: TableTag) -> Option<u32> {
        let _ = table;
        None
    }

    /// Remembers `row` as the current observation's row in the table tagged `table` (an
    /// environment may forget the rows of any other table then).
    fn remember_row(&mut self, table: TableTag, row: u32) {
        let _ = (table, row);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fresh_tag_differs_from_the_ones_before() {
        let tags: Vec<TableTag> = (0..1000).map(|_| TableTag::fresh()).collect();
        for (index, tag) in tags.iter().enumerate() {
            assert!(!tags[..index].contains(tag), "{tag:?} handed out twice");
        }
    }
}
