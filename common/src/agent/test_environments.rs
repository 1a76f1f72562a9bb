//! Toy environments for the learners' tests and throughput measurements (test builds only).
//!
//! - [`Corridor`]: cells `0..length`, start at 0, the exit at `length − 1`; actions 0 = left,
//!   1 = right, 2..5 = stay; reward −1 per step, +49 on the step reaching the exit (terminal); truncated
//!   after `step_cap` steps. Observed as Block Dude–like features or as a `u128` code.
//! - [`Scripted`]: a fixed sequence of observations and rewards whatever the actions, ending
//!   terminated or truncated — for hand-computed updates.
//!
//! And what the learners' corridor tests share: [`train`], [`assert_learned_the_corridor`] and
//! [`assert_training_follows_the_seed`].

use std::fmt::Debug;

use crate::agent::row_memo::RowMemo;
use crate::agent::EpisodeOutcome;
use crate::env::{Environment, Step};
use crate::rng::Rng;

/// Trains a fresh table on `env` for `episodes` episodes (episode `i` resets with seed `i`), all
/// drawing from one generator seeded by `seed`; `run_episode` is the learner's. Returns the table
/// and the outcome of every episode.
pub fn train<E, T: Default>(
    env: &mut E,
    seed: u64,
    episodes: usize,
    mut run_episode: impl FnMut(&mut E, u64, &mut T, &mut Rng) -> EpisodeOutcome,
) -> (T, Vec<EpisodeOutcome>) {
    let mut table = T::default();
    let mut rng = Rng::new(seed);
    let outcomes = (0..episodes)
        .map(|episode| run_episode(env, episode as u64, &mut table, &mut rng))
        .collect();
    (table, outcomes)
}

/// Asserts that training on a [`Corridor`] of length 10 has learned it: the last 50 episodes of
/// `outcomes` all reach the exit, in fewer than 12 steps on average (the optimum is 9).
pub fn assert_learned_the_corridor(outcomes: &[EpisodeOutcome]) {
    let recent = &outcomes[outcomes.len() - 50..];
    let mean_steps = recent.iter().map(|o| o.steps as f64).sum::<f64>() / 50.0;
    assert!(recent.iter().all(|o| o.terminated));
    assert!(mean_steps < 12.0, "mean steps {mean_steps} (optimum 9)");
}

/// Asserts that `train` (a seed to a trained table and its episode outcomes) gives the same table
/// and outcomes twice from `seed`, and another table from `seed + 1`.
pub fn assert_training_follows_the_seed<T: PartialEq + Debug>(
    train: impl Fn(u64) -> (T, Vec<EpisodeOutcome>),
    seed: u64,
) {
    let (first, first_outcomes) = train(seed);
    let (second, second_outcomes) = train(seed);
    assert_eq!(first, second);
    assert_eq!(first_outcomes, second_outcomes);
    let (other, _) = train(seed + 1);
    assert_ne!(first, other);
}

/// The corridor MDP (see the module header).
#[derive(Debug, Clone)]
pub struct Corridor {
    length: usize,
    step_cap: u64,
    position: usize,
    steps: u64,
}

impl Corridor {
    /// The action that moves towards the exit.
    pub const RIGHT: usize = 1;

    pub fn new(length: usize, step_cap: u64) -> Self {
        Self {
            length,
            step_cap,
            position: 0,
            steps: 0,
        }
    }

    /// The feature vector of a cell: position / (length − 1), distance to exit, then zeros.
    pub fn features(position: usize, length: usize) -> [f32; 8] {
        let fraction = position as f32 / (length - 1) as f32;
        [fraction, 1.0 - fraction, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    }

    /// One step of `action`, observed after the move by `observe` (both observations of the
    /// corridor step alike).
    fn move_agent<O>(&mut self, action: usize, observe: impl Fn(&Corridor) -> O) -> Step<O> {
        match action {
            0 => self.position = self.position.saturating_sub(1),
            1 => self.position = (self.position + 1).min(self.length - 1),
            _ => {}
        }
        self.steps += 1;
        let terminated = self.position == self.length - 1;
        Step {
            observation: observe(self),
            reward: if terminated { 49.0 } else { -1.0 },
            terminated,
            truncated: !terminated && self.steps >= self.step_cap,
        }
    }
}

impl Environment for Corridor {
    type Observation = [f32; 8];
    type State = usize;

    fn reset(&mut self, _seed: u64) -> [f32; 8] {
        self.position = 0;
        self.steps = 0;
        self.observe()
    }

    fn step(&mut self, action: usize) -> Step<[f32; 8]> {
        self.move_agent(action, Corridor::observe)
    }

    fn action_count(&self) -> usize {
        5
    }

    fn state(&self) -> usize {
        self.position
    }

    fn set_state(&mut self, state: &usize) {
        self.position = *state;
        self.steps = 0;
    }

    fn observe(&self) -> [f32; 8] {
        Self::features(self.position, self.length)
    }

    fn is_terminal(&self) -> bool {
        self.position == self.length - 1
    }
}

/// The corridor observed as a `u128` code (for tabular Q-learning).
#[derive(Debug, Clone)]
pub struct CodedCorridor(pub Corridor);

impl CodedCorridor {
    /// The code of a cell (spread over both halves of the `u128`).
    pub fn code(position: usize) -> u128 {
        (position as u128) << 70 | (position as u128 + 1)
    }
}

/// No memo: the learner looks every observation up.
impl RowMemo for CodedCorridor {}

impl Environment for CodedCorridor {
    type Observation = u128;
    type State = usize;

    fn reset(&mut self, seed: u64) -> u128 {
        self.0.reset(seed);
        self.observe()
    }

    fn step(&mut self, action: usize) -> Step<u128> {
        self.0
            .move_agent(action, |corridor| Self::code(corridor.position))
    }

    fn action_count(&self) -> usize {
        self.0.action_count()
    }

    fn state(&self) -> usize {
        self.0.position
    }

    fn set_state(&mut self, state: &usize) {
        self.0.set_state(state);
    }

    fn observe(&self) -> u128 {
        Self::code(self.0.position)
    }

    fn is_terminal(&self) -> bool {
        self.0.is_terminal()
    }
}

/// Observations `o0, o1, …, on` and rewards `r0 … r(n−1)`: step `i` moves to `o(i+1)` with reward
/// `ri` whatever the action; the last step terminates (`ends_terminal`) or truncates.
#[derive(Debug, Clone)]
pub struct Scripted<O> {
    observations: Vec<O>,
    rewards: Vec<f64>,
    ends_terminal: bool,
    position: usize,
}

impl<O: Clone> Scripted<O> {
    pub fn new(observations: Vec<O>, rewards: Vec<f64>, ends_terminal: bool) -> Self {
        assert_eq!(observations.len(), rewards.len() + 1);
        Self {
            observations,
            rewards,
            ends_terminal,
            position: 0,
        }
    }
}

/// No memo: the learner looks every observation up.
impl<O> RowMemo for Scripted<O> {}

impl<O: Clone> Environment for Scripted<O> {
    type Observation = O;
    type State = usize;

    fn reset(&mut self, _seed: u64) -> O {
        self.position = 0;
        self.observe()
    }

    fn step(&mut self, _action: usize) -> Step<O> {
        let reward = self.rewards[self.position];
        self.position += 1;
        let last = self.position == self.rewards.len();
        Step {
            observation: self.observe(),
            reward,
            terminated: last && self.ends_terminal,
            truncated: last && !self.ends_terminal,
        }
    }

    fn action_count(&self) -> usize {
        5
    }

    fn state(&self) -> usize {
        self.position
    }

    fn set_state(&mut self, state: &usize) {
        self.position = *state;
    }

    fn observe(&self) -> O {
        self.observations[self.position].clone()
    }

    fn is_terminal(&self) -> bool {
        self.ends_terminal && self.position == self.rewards.len()
    }
}
