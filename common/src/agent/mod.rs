//! What every learner shares, the built-in tabular Q-learning, and the policy codec.
//!
//! - [`q_learning`], [`q_table`](mod@q_table): tabular Q-learning and its table, generic over the
//!   observation key and the action count: KeyCorridor's learner and the chain's, and any
//!   domain's whose observations are integer keys (`docs/adding-a-domain.md`).
//! - [`action_selection`]: ε-greedy and greedy action choice over a row of action values.
//! - [`episode`]: what one learning episode reports ([`EpisodeOutcome`]).
//! - [`keyed_rows`]: the key → row storage the built-in tables share, and their payload entries.
//! - [`row_memo`]: a table's row remembered beside an environment's cached observation.
//! - [`sarsa_lambda_config`]: SARSA(λ)'s hyperparameters, as the settings carry them.
//! - [`table_payload`]: the payload layout the built-in tables share.
//! - [`codec`]: the policy byte format (magic, version, kind, checksum, compression) and its typed errors;
//!   the format itself is specified in `docs/policy-format.md`.
//!
//! Everything here is generic over the action count `A` (a const parameter: a row of action values
//! is an `[f32; A]`); each domain names its own (`env::ACTION_COUNT` in its folder: 5 for Block
//! Dude and KeyCorridor, 2 for the chain). Action values are `f32`. The learners never allocate
//! per step once their tables and trace buffers have grown to the task's size.
//!
//! Block Dude's SARSA(λ) stays in `domain::blockdude`: it is linear in Block Dude's own tile
//! coding of its own 8 features, which no other domain shares; its hyperparameters are here, with
//! Q-learning's, because the settings carry both.

pub mod action_selection;
pub mod codec;
pub mod episode;
pub mod keyed_rows;
pub mod q_learning;
pub mod q_table;
pub mod row_memo;
pub mod sarsa_lambda_config;
pub mod table_payload;
#[cfg(test)]
pub(crate) mod test_environments;

pub use action_selection::{epsilon_greedy, greedy};

pub use codec::{
    decode_policy, decode_tagged_policy, encode_policy, Policy, PolicyCodecError, PolicyKind,
};
pub use episode::EpisodeOutcome;
