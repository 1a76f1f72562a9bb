//! The chain: positions 0..length−1 on a line, the agent starting at 0 and the exit at the far
//! end. Two actions, 0 left and 1 right (left at 0 stays at 0). Each step gives −1; the step onto
//! the exit gives +10 and terminates the episode; `max_steps` steps truncate it. The state is the
//! position, so the breadth-first solver finds the shortest walk, length − 1 steps.

use crate::env::{Environment, Step};

/// Names of the actions, by index.
pub const ACTION_NAMES: [&str; 2] = ["left", "right"];
/// Number of actions: the length of every row of the learner's table.
pub const ACTION_COUNT: usize = ACTION_NAMES.len();
/// Reward of every step but the last.
pub const STEP_REWARD: f64 = -1.0;
/// Reward of the step onto the exit.
pub const EXIT_REWARD: f64 = 10.0;

/// One chain environment.
#[derive(Debug, Clone)]
pub struct Chain {
    length: usize,
    max_steps: usize,
    position: usize,
    steps: usize,
}

impl Chain {
    /// A chain of `length` positions (at least 2) whose episodes are cut at `max_steps`.
    pub fn new(length: usize, max_steps: usize) -> Self {
        assert!(length >= 2, "a chain has at least 2 positions");
        Self {
            length,
            max_steps,
            position: 0,
            steps: 0,
        }
    }
}

impl Environment for Chain {
    type Observation = u64;
    type State = usize;

    fn reset(&mut self, _seed: u64) -> u64 {
        self.position = 0;
        self.steps = 0;
        self.observe()
    }

    fn step(&mut self, action: usize) -> Step<u64> {
        assert!(!self.is_terminal(), "step after the episode terminated");
        self.position = match action {
            0 => self.position.saturating_sub(1),
            1 => self.position + 1,
            _ => panic!("action {action} is not an action of the chain (0 left, 1 right)"),
        };
        self.steps += 1;
        let terminated = self.is_terminal();
        Step {
            observation: self.observe(),
            reward: if terminated { EXIT_REWARD } else { STEP_REWARD },
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
        }
    }

    fn action_count(&self) -> usize {
        ACTION_COUNT
    }

    fn state(&self) -> usize {
        self.position
    }

    fn set_state(&mut self, state: &usize) {
        self.position = *state;
        self.steps = 0;
    }

    fn observe(&self) -> u64 {
        self.position as u64
    }

    fn is_terminal(&self) -> bool {
        self.position == self.length - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::solver::{minimum_steps, SolveOutcome, SolverLimits};

    #[test]
    fn walking_right_reaches_the_exit_in_length_minus_one_steps() {
        let mut chain = Chain::new(4, 10);
        chain.reset(0);
        let rewards: Vec<f64> = (0..3).map(|_| chain.step(1).reward).collect();
        assert_eq!(rewards, [-1.0, -1.0, 10.0]);
        assert!(chain.is_terminal());
        let outcome = minimum_steps(&mut Chain::new(6, 50), 0, SolverLimits::default());
        assert!(
            matches!(outcome, SolveOutcome::Solved { steps: 5, .. }),
            "{outcome:?}"
        );
    }

    #[test]
    fn left_at_the_start_stays_and_the_cap_truncates() {
        let mut chain = Chain::new(3, 2);
        chain.reset(0);
        let first = chain.step(0);
        assert_eq!((first.observation, first.truncated), (0, false));
        assert!(chain.step(0).truncated);
    }
}
