//! Toy environments for the learners' tests and throughput measurements (test builds only).
//!
//! - [`Corridor`]: cells `0..length`, start at 0, the exit at `length − 1`; actions 0 = left,
//!   1 = right, 2..5 = stay; reward −1 per step, +49 on the step reaching the exit (terminal); truncated
//!   after `step_cap` steps. Observed as Block Dude–like features or as a `u128` code.
//! - [`Scripted`]: a fixed sequence of observations and rewards whatever the actions, ending
//!   terminated or truncated — for hand-computed updates.

use crate::env::{Environment, Step};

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

    fn move_agent(&mut self, action: usize) -> (f64, bool, bool) {
        match action {
            0 => self.position = self.position.saturating_sub(1),
            1 => self.position = (self.position + 1).min(self.length - 1),
            _ => {}
        }
        self.steps += 1;
        let terminated = self.position == self.length - 1;
        let reward = if terminated { 49.0 } else { -1.0 };
        (
            reward,
            terminated,
            !terminated && self.steps >= self.step_cap,
        )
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
        let (reward, terminated, truncated) = self.move_agent(action);
        Step {
            observation: self.observe(),
            reward,
            terminated,
            truncated,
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

impl Environment for CodedCorridor {
    type Observation = u128;
    type State = usize;

    fn reset(&mut self, seed: u64) -> u128 {
        self.0.reset(seed);
        self.observe()
    }

    fn step(&mut self, action: usize) -> Step<u128> {
        let (reward, terminated, truncated) = self.0.move_agent(action);
        Step {
            observation: self.observe(),
            reward,
            terminated,
            truncated,
        }
    }

    fn action_count(&self) -> usize {
        5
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
