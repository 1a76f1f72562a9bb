//! Test support: a small hand-made synthetic domain (design.md §9.3), a driver that runs a search
//! with unlimited budget and returns its evaluation order, and `order_tests!`, which writes each
//! traversal's tests of its orders on the table.
//!
//! The table: 3 sources, L = 3 (16 nodes). Scores were chosen so that the five traversals give
//! different orders, with two exact ties that exercise the tie-break: Regret [0,2] = [1,2] = 4, and
//! RegretChange [1,2] = (4 − 8)/8 = [2,1] = (1 − 2)/2 = −0.5.
//!
//! | node    | score | policy change |   | node    | score |
//! |---------|-------|---------------|---|---------|-------|
//! | []      | 0     | (0.99)        |   | [0,1,2] | 3     |
//! | [0]     | 5     | 0.2           |   | [0,2,1] | 20    |
//! | [1]     | 8     | 0.6           |   | [1,0,2] | 10    |
//! | [2]     | 2     | 0.9           |   | [1,2,0] | 13    |
//! | [0,1]   | 9     | 0.5           |   | [2,0,1] | −1    |
//! | [0,2]   | 4     | 0.1           |   | [2,1,0] | 14    |
//! | [1,0]   | 3     | 0.3           |   |         |       |
//! | [1,2]   | 4     | 0.4           |   |         |       |
//! | [2,0]   | 6     | 0.7           |   |         |       |
//! | [2,1]   | 1     | 0.8           |   |         |       |
//!
//! Depth-3 nodes have policy change 0.5. The root's 0.99 is never read (a choice design.md leaves open: 0).

use cursus_common::curriculum::Curriculum;

use super::{Generator, NodeValue, Search};

pub const SOURCE_COUNT: usize = 3;
pub const MAX_LENGTH: usize = 3;

/// The table's value of `node`.
pub fn table_value(node: &Curriculum) -> NodeValue {
    let (score, policy_change) = match node.tasks() {
        [] => (0.0, 0.99),
        [0] => (5.0, 0.2),
        [1] => (8.0, 0.6),
        [2] => (2.0, 0.9),
        [0, 1] => (9.0, 0.5),
        [0, 2] => (4.0, 0.1),
        [1, 0] => (3.0, 0.3),
        [1, 2] => (4.0, 0.4),
        [2, 0] => (6.0, 0.7),
        [2, 1] => (1.0, 0.8),
        [0, 1, 2] => (3.0, 0.5),
        [0, 2, 1] => (20.0, 0.5),
        [1, 0, 2] => (10.0, 0.5),
        [1, 2, 0] => (13.0, 0.5),
        [2, 0, 1] => (-1.0, 0.5),
        [2, 1, 0] => (14.0, 0.5),
        _ => panic!("{node} is not in the 3-source, L = 3 table"),
    };
    NodeValue {
        score,
        policy_change,
    }
}

/// Runs `search` to the end with `value_of` as the domain; returns every evaluation in commit order.
pub fn evaluation_order(
    mut search: Search,
    value_of: impl Fn(&Curriculum) -> NodeValue,
) -> Vec<Curriculum> {
    let mut order = Vec::new();
    while let Some(batch) = search.next_batch() {
        for node in batch {
            search.commit(&node, value_of(&node));
            order.push(node);
        }
    }
    order
}

/// The evaluation order of the generator named `name` on the table.
pub fn table_order(name: &str) -> Vec<Curriculum> {
    let generator: Generator = name.parse().expect("a generator name");
    evaluation_order(
        Search::new(generator, SOURCE_COUNT, MAX_LENGTH),
        table_value,
    )
}

/// The evaluation order of `name` on the table with an explicit beam width.
pub fn table_order_with_beam_width(name: &str, beam_width: usize) -> Vec<Curriculum> {
    let generator: Generator = name.parse().expect("a generator name");
    let search = Search::with_beam_width(generator, SOURCE_COUNT, MAX_LENGTH, beam_width);
    evaluation_order(search, table_value)
}

/// Curricula written as they display, space-separated: `nodes("[] [0] [0,1]")`.
pub fn nodes(written: &str) -> Vec<Curriculum> {
    written
        .split_whitespace()
        .map(|node| {
            let inner = node
                .strip_prefix('[')
                .and_then(|rest| rest.strip_suffix(']'));
            let inner = inner.unwrap_or_else(|| panic!("{node} is not written as [a,b,..]"));
            let tasks = inner
                .split(',')
                .filter(|task| !task.is_empty())
                .map(|task| task.parse().expect("a task index"))
                .collect();
            let curriculum = Curriculum::from_tasks(tasks).expect("distinct tasks");
            assert_eq!(curriculum.to_string(), node, "written as it displays");
            curriculum
        })
        .collect()
}

/// Writes a traversal file's `mod tests`: one `#[test]` per entry, checking a generator's evaluation
/// order on the table. An entry is its hand derivation as doc comments, then
/// `test_name: "GeneratorName" => "expected order";` in the notation of [`nodes`]; `, beam width N`
/// after the name runs BeamSearch N wide instead of one node per source. A failing test names the
/// generator and shows the expected and the actual order.
macro_rules! order_tests {
    ($(
        $(#[$derivation:meta])*
        $test:ident: $generator:literal $(, beam width $width:literal)? => $expected:literal;
    )+) => {
        mod tests {$(
            $(#[$derivation])*
            #[test]
            fn $test() {
                let actual = $crate::test_table::order_tests!(@order $generator $(, $width)?);
                let expected = $crate::test_table::nodes($expected);
                assert_eq!(actual, expected, "the evaluation order of {}", $generator);
            }
        )+}
    };
    (@order $generator:literal) => {
        $crate::test_table::table_order($generator)
    };
    (@order $generator:literal, $width:literal) => {
        $crate::test_table::table_order_with_beam_width($generator, $width)
    };
}
pub(crate) use order_tests;
