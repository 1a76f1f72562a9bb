//! Cursus common: the domains, learners and node evaluation shared by coordinator and workers.
//!
//! Layout:
//! - [`rng`]: the seeded generator behind every random choice.
//! - [`curriculum`]: curricula (search-tree nodes) and per-node seed derivation.
//! - [`domain`]: the registry of domains, one folder each (Block Dude, KeyCorridor, synthetic):
//!   environment, task-file format, learner and defaults behind the `Domain` trait.
//! - [`env`](mod@env): the Gymnasium-style environment trait and its conformance suite.
//! - [`tasks`]: what every task-file format shares (located errors, `tasks check`, the solver).
//! - [`agent`]: what every learner shares (action selection, episodes) and the policy codec.
//! - [`config_file`]: the versioned TOML configuration files of every command, one reader.
//! - [`help_heading`]: the headings every command's `--help` groups its flags under.
//! - [`convergence`]: the "trained to convergence" rule (design.md §9.4).
//! - [`settings`]: evaluation settings (protocol and agent) with per-domain defaults.
//! - [`task_set`]: a run's task set (sources, target training and test sets) for any domain.
//! - [`evaluation`]: node evaluation (design.md §3) and the test phase (design.md §8).
//! - [`node_result`]: the numbers of one node evaluation (one struct for evaluation, cache, wire,
//!   results), their bounds, and the budget unit.
//! - `testing` (feature `testing`, for other crates' tests): shared test fixtures.
//! - [`evaluation_threads`]: the dedicated threads evaluations run on (coordinator and worker).

pub mod agent;
pub mod config_file;
pub mod convergence;
pub mod curriculum;
pub mod domain;
pub mod entry_future;
pub mod env;
pub mod evaluation;
pub mod evaluation_threads;
pub mod help_heading;
pub mod node_result;
pub mod registry;
pub mod rng;
pub mod settings;
pub mod task_set;
pub mod task_set_error;
pub mod task_set_evaluation;
pub mod tasks;
#[cfg(any(test, feature = "testing"))]
pub mod testing;

/// `docs/adding-a-domain.md`, whose Rust example is compiled and run as a doc-test.
#[cfg(doctest)]
#[doc = include_str!("../../docs/adding-a-domain.md")]
pub struct AddingADomainGuide;
