//! Cursus coordinator: runs the curriculum search under a budget.
//!
//! Layout:
//! - [`search`]: the search tree, heuristics and traversals — pure, synchronous code (DESIGN §2, §4, §5).

pub mod search;
