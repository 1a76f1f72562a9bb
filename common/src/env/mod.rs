//! The environment interface (the Gymnasium contract); the environments live with their domains
//! ([`crate::domain`]).
//!
//! - [`conformance`]: the suite every environment of every shipped task must pass.

pub mod conformance;

/// What one call of [`Environment::step`] returns, as in Gymnasium's `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct Step<O> {
    /// The observation after the action.
    pub observation: O,
    /// The reward for the transition.
    pub reward: f64,
    /// The episode ended in a terminal state of the MDP (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut off by the step cap; the state is not terminal.
    pub truncated: bool,
}

/// A reinforcement-learning environment following the Gymnasium contract.
///
/// All randomness comes from the environment's own RNG, seeded by `reset`. The full
/// state can be read and restored, which the breadth-first solver and the tests use.
pub trait Environment {
    /// What the agent sees.
    type Observation: Clone;
    /// The full state of the MDP (what the solver searches over).
    type State: Clone + Eq + std::hash::Hash;

    /// Starts a new episode; the same seed gives the same start.
    fn reset(&mut self, seed: u64) -> Self::Observation;
    /// Applies `action` (an index below [`Environment::action_count`]).
    fn step(&mut self, action: usize) -> Step<Self::Observation>;
    /// Number of discrete actions.
    fn action_count(&self) -> usize;
    /// The full current state.
    fn state(&self) -> Self::State;
    /// Restores a state returned by [`Environment::state`] (the episode step counter restarts at 0).
    fn set_state(&mut self, state: &Self::State);
    /// The observation of the current state.
    fn observe(&self) -> Self::Observation;
    /// True if the current state is terminal (goal reached).
    fn is_terminal(&self) -> bool;
}
