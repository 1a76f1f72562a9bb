//! Learning agents and their policies.
//!
//! - [`action_selection`]: ε-greedy and greedy action choice over the 5 action values.
//! - [`episode`]: what one learning episode reports ([`EpisodeOutcome`]).
//! - [`tile_coding`]: collision-free tile coding of Block Dude's 8 features (6 tilings, width 0.1).
//! - [`tile_weights`]: the Block Dude policy, one weight per (tile, action).
//! - [`sarsa_lambda`]: gradient-descent SARSA(λ), linear in tile features (BURLAP's GradientDescentSarsaLam).
//! - [`q_table`]: the KeyCorridor policy, one row of action values per observation.
//! - [`q_learning`]: tabular Q-learning over KeyCorridor observations.
//! - [`codec`]: the policy byte format (magic, version, kind, checksum, compression) and its typed errors;
//!   the format itself is specified in `docs/policy-format.md`.
//!
//! Both domains have [`ACTION_COUNT`] actions; action values are `f32`. The learners never allocate
//! per step once their tables and trace buffers have grown to the task's size.

pub mod action_selection;
pub mod codec;
pub mod episode;
pub mod q_learning;
pub mod q_table;
pub mod sarsa_lambda;
#[cfg(test)]
mod test_environments;
pub mod tile_coding;
pub mod tile_weights;

/// Number of discrete actions in both domains (Block Dude and KeyCorridor).
pub const ACTION_COUNT: usize = 5;

pub use action_selection::{epsilon_greedy, greedy};

pub use codec::{
    decode_policy, decode_tagged_policy, encode_policy, policy_format_tag, Policy, PolicyCodecError,
};
pub use episode::EpisodeOutcome;
pub use q_learning::{QLearning, QLearningConfig};
pub use q_table::QTable;
pub use sarsa_lambda::{SarsaLambda, SarsaLambdaConfig};
pub use tile_coding::TileCoding;
pub use tile_weights::TileWeights;
