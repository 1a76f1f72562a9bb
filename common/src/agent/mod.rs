//! Learning agents and their policies.
//!
//! - [`tile_coding`]: collision-free tile coding of Block Dude's 8 features (6 tilings, width 0.1).
//! - [`sarsa_lambda`]: gradient-descent SARSA(λ), linear in tile features (BURLAP's GradientDescentSarsaLam).
//! - [`q_learning`]: tabular Q-learning over KeyCorridor observations.
//! - [`codec`]: the policy byte format (tag, version, checksum, compression) and its typed errors.

pub mod codec;
pub mod q_learning;
pub mod sarsa_lambda;
pub mod tile_coding;
