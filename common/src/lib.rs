//! Cursus common: the domains, learners and node evaluation shared by coordinator and workers.
//!
//! Layout:
//! - [`rng`]: the seeded generator behind every random choice.
//! - [`curriculum`]: curricula (search-tree nodes) and per-node seed derivation.
//! - [`env`](mod@env): the Gymnasium-style environment trait, Block Dude, KeyCorridor, the conformance suite.
//! - [`tasks`]: task files (parsing with located errors) and the breadth-first solver.
//! - [`agent`]: tile coding, SARSA(λ), Q-learning and the policy codec.
//! - [`config_file`]: the versioned TOML configuration files of every command, one reader.
//! - [`convergence`]: the "trained to convergence" rule (design.md §9.4).
//! - [`settings`]: evaluation settings (protocol and agent) with per-domain defaults.
//! - [`synthetic`]: the synthetic domain (design.md §9.3).
//! - [`task_set`]: a run's task set (sources, target training and test sets) for any domain.
//! - [`evaluation`]: node evaluation (design.md §3) and the test phase (design.md §8).
//! - [`evaluation_threads`]: the dedicated threads evaluations run on (coordinator and worker).

pub mod agent;
pub mod config_file;
pub mod convergence;
pub mod curriculum;
pub mod env;
pub mod evaluation;
pub mod evaluation_threads;
pub mod rng;
pub mod settings;
pub mod synthetic;
pub mod task_set;
pub mod tasks;
