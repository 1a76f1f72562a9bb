//! Cursus common: the domains, learners and node evaluation shared by coordinator and workers.
//!
//! Layout:
//! - [`rng`]: the seeded generator behind every random choice.
//! - [`curriculum`]: curricula (search-tree nodes) and per-node seed derivation.
//! - [`env`]: the Gymnasium-style environment trait, Block Dude, KeyCorridor, the conformance suite.
//! - [`tasks`]: task files (parsing with located errors), the task-set model and the breadth-first solver.
//! - [`agent`]: tile coding, SARSA(λ), Q-learning and the policy codec.
//! - [`convergence`]: the "trained to convergence" rule (windows of mean return, patience, episode cap).

pub mod agent;
pub mod convergence;
pub mod curriculum;
pub mod env;
pub mod rng;
pub mod tasks;
