//! Section 1's floor: the cheapest learner a KeyCorridor step could cost, a plain tabular
//! Q-learner over a dense array on a grid of KeyCorridor S4R3's size, for a learning step's cost
//! to be read against.
//!
//! The grid is 10 × 10 cells (S4R3's), walls on the border, the agent starting in the cell
//! (1, 1) facing right and the exit at (8, 8). A state is (cell, direction), its index
//! `cell · 4 + direction` into a dense array of 5 `f32` action values (400 rows, no hashing).
//! Actions as KeyCorridor's: 0 forward (onto any cell but a wall), 1 left, 2 right; 3 and 4 do
//! nothing (there is no key and no door). Reward −1 per step, +50 on reaching the exit, which
//! terminates; truncated at 400 steps. The learner is KeyCorridor's: the same ε-greedy choice
//! ([`epsilon_greedy`]) and the same update in `f64`, with the default hyperparameters.

use cursus_common::agent::epsilon_greedy;
use cursus_common::agent::q_learning::QLearningConfig;
use cursus_common::domain::keycorridor::env::ACTION_COUNT;
use cursus_common::rng::Rng;

/// Side of the grid in cells (KeyCorridor S4R3: 3 rooms of side 4 sharing walls).
pub const SIDE: usize = 10;
/// Episode step cap (KeyCorridor's 400).
pub const MAX_STEPS: u64 = 400;
/// The start cell and direction (0 right, 1 down, 2 left, 3 up).
const START: (usize, usize, usize) = (1, 1, 0);
/// The exit cell.
const EXIT: (usize, usize) = (SIDE - 2, SIDE - 2);
/// Cell index offset of the cell in front, per direction.
const FRONT_OFFSETS: [isize; 4] = [1, SIDE as isize, -1, -(SIDE as isize)];

/// The dense Q-learner and its grid.
#[derive(Debug, Clone)]
pub struct FloorLearner {
    config: QLearningConfig,
    /// `walls[cell]`: the cell is a wall.
    walls: Vec<bool>,
    /// `values[cell · 4 + direction]`: the 5 action values.
    values: Vec<[f32; ACTION_COUNT]>,
}

impl Default for FloorLearner {
    fn default() -> Self {
        let walls = (0..SIDE * SIDE)
            .map(|cell| {
                let (x, y) = (cell % SIDE, cell / SIDE);
                x == 0 || y == 0 || x == SIDE - 1 || y == SIDE - 1
            })
            .collect();
        Self {
            config: QLearningConfig::default(),
            walls,
            values: vec![[0.0; ACTION_COUNT]; SIDE * SIDE * 4],
        }
    }
}

impl FloorLearner {
    /// One learning episode from the start; returns its steps and whether it reached the exit.
    pub fn run_episode(&mut self, rng: &mut Rng) -> (u64, bool) {
        let QLearningConfig {
            alpha,
            gamma,
            epsilon,
        } = self.config;
        let exit = EXIT.1 * SIDE + EXIT.0;
        let mut cell = START.1 * SIDE + START.0;
        let mut direction = START.2;
        let mut steps = 0;
        loop {
            let state = cell * 4 + direction;
            let action = epsilon_greedy(&self.values[state], epsilon, rng);
            match action {
                0 => {
                    let front = (cell as isize + FRONT_OFFSETS[direction]) as usize;
                    if !self.walls[front] {
                        cell = front;
                    }
                }
                1 => direction = (direction + 3) % 4,
                2 => direction = (direction + 1) % 4,
                _ => {}
            }
            steps += 1;
            let terminated = cell == exit;
            let truncated = !terminated && steps >= MAX_STEPS;
            let reward = if terminated { 50.0 } else { -1.0 };
            let next_state = cell * 4 + direction;
            let bootstrap = if terminated {
                0.0
            } else {
                self.values[next_state]
                    .iter()
                    .copied()
                    .fold(f32::NEG_INFINITY, f32::max)
            };
            let value = &mut self.values[state][action];
            let target = reward + gamma * f64::from(bootstrap);
            *value = (f64::from(*value) + alpha * (target - f64::from(*value))) as f32;
            if terminated || truncated {
                return (steps, terminated);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_learner_learns_the_way_to_the_exit() {
        // The shortest way from (1, 1) facing right to (8, 8): 7 forward, a right turn, 7
        // forward = 15 steps; with ε = 0.1 the learned episodes take a little longer.
        let mut learner = FloorLearner::default();
        let mut rng = Rng::new(3);
        let outcomes: Vec<(u64, bool)> = (0..2000).map(|_| learner.run_episode(&mut rng)).collect();
        let recent = &outcomes[outcomes.len() - 100..];
        assert!(recent.iter().all(|&(_, reached)| reached), "{recent:?}");
        let mean = recent.iter().map(|&(steps, _)| steps as f64).sum::<f64>() / 100.0;
        assert!((15.0..25.0).contains(&mean), "mean steps {mean}");
        assert!(outcomes.iter().all(|&(steps, _)| steps <= MAX_STEPS));
    }
}
