//! Minimum solution length of a task by breadth-first search over the full state.
//!
//! The search starts from `reset(seed)`, expands a state by restoring it with `set_state` and
//! applying every action, and stops at the first state for which `is_terminal()` holds. Terminal
//! states are not expanded. The environment's step cap plays no part (restoring a state restarts
//! the episode's step counter), so a minimum larger than the cap means the task cannot be solved
//! within one episode — callers compare the two. Works for any deterministic [`Environment`].

use crate::env::Environment;
use rustc_hash::FxHashSet;

/// What the search found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveOutcome {
    /// The fewest steps from the start to a terminal state.
    Solved {
        steps: usize,
        states_explored: usize,
    },
    /// Every reachable state was visited and none is terminal.
    Unsolvable { states_explored: usize },
    /// The search stopped after discovering `state_limit` distinct states.
    LimitReached { states_explored: usize },
}

impl SolveOutcome {
    /// The minimum number of steps, if the task was solved.
    pub fn steps(&self) -> Option<usize> {
        match *self {
            SolveOutcome::Solved { steps, .. } => Some(steps),
            _ => None,
        }
    }

    /// Distinct states discovered (the start included).
    pub fn states_explored(&self) -> usize {
        match *self {
            SolveOutcome::Solved {
                states_explored, ..
            }
            | SolveOutcome::Unsolvable { states_explored }
            | SolveOutcome::LimitReached { states_explored } => states_explored,
        }
    }
}

/// Breadth-first search for the fewest steps from `reset(seed)` to a terminal state, discovering
/// at most `state_limit` distinct states. Leaves `env` in an arbitrary state; reset it afterwards.
pub fn minimum_steps<E: Environment>(env: &mut E, seed: u64, state_limit: usize) -> SolveOutcome {
    env.reset(seed);
    if env.is_terminal() {
        return SolveOutcome::Solved {
            steps: 0,
            states_explored: 1,
        };
    }
    let start = env.state();
    let mut seen: FxHashSet<E::State> = FxHashSet::default();
    seen.insert(start.clone());
    let mut layer = vec![start];
    let mut depth = 0;
    while !layer.is_empty() {
        depth += 1;
        let mut next_layer = Vec::new();
        for state in &layer {
            for action in 0..env.action_count() {
                env.set_state(state);
                env.step(action);
                let successor = env.state();
                if seen.contains(&successor) {
                    continue;
                }
                if seen.len() >= state_limit {
                    return SolveOutcome::LimitReached {
                        states_explored: seen.len(),
                    };
                }
                let terminal = env.is_terminal();
                seen.insert(successor.clone());
                if terminal {
                    return SolveOutcome::Solved {
                        steps: depth,
                        states_explored: seen.len(),
                    };
                }
                next_layer.push(successor);
            }
        }
        layer = next_layer;
    }
    SolveOutcome::Unsolvable {
        states_explored: seen.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::blockdude::{BlockDude, DEFAULT_MAX_STEPS};
    use crate::env::Step;
    use crate::tasks::blockdude_file::{
        parse_blockdude_file, BlockDudeTask, SHIPPED_BLOCKDUDE_MAPS,
    };
    use std::path::Path;
    use std::sync::Arc;

    fn solve(task: BlockDudeTask, state_limit: usize) -> SolveOutcome {
        let mut env = BlockDude::new(Arc::new(task.map), DEFAULT_MAX_STEPS);
        minimum_steps(&mut env, 0, state_limit)
    }

    fn shipped(name: &str) -> BlockDudeTask {
        let tasks = parse_blockdude_file(SHIPPED_BLOCKDUDE_MAPS, Path::new("shipped")).unwrap();
        tasks.into_iter().find(|task| task.name == name).unwrap()
    }

    #[test]
    fn the_task_set_is_solvable_within_the_step_cap() {
        // Cross-checked by hand for 1_L (12 steps east), 3_min, 4 and pit: west, west, pickup,
        // east, east, putdown (the block falls into the pit), east, up, east, east.
        let expected = [
            ("1_L", 12),
            ("2_L2", 12),
            ("3_min", 7),
            ("4", 9),
            ("pit_min", 6),
            ("reverse_min", 2),
            ("step_min", 2),
            ("step", 4),
            ("useless_bc", 6),
            ("pit", 10),
        ];
        for (name, steps) in expected {
            let outcome = solve(shipped(name), 1_000_000);
            assert_eq!(outcome.steps(), Some(steps), "{name}: {outcome:?}");
            assert!(steps <= DEFAULT_MAX_STEPS);
        }
    }

    #[test]
    fn spare_maps_include_a_long_one_and_an_unsolvable_one() {
        assert_eq!(solve(shipped("reuse"), 1_000_000).steps(), Some(59));
        // blocks_pit has 4 blocks; crossing its wall takes 3 and leaving its pit 2.
        let outcome = solve(shipped("blocks_pit"), 1_000_000);
        assert!(
            matches!(outcome, SolveOutcome::Unsolvable { .. }),
            "{outcome:?}"
        );
    }

    #[test]
    fn a_walled_off_exit_is_unsolvable_after_visiting_every_reachable_state() {
        let text = "[u] width=5 height=3\n..#..\n<.#.E\n#####\n";
        let task = parse_blockdude_file(text, Path::new("<memory>"))
            .unwrap()
            .remove(0);
        // Facing west at x = 0 and facing east at x = 1; nothing else is reachable.
        assert_eq!(
            solve(task, 1_000),
            SolveOutcome::Unsolvable { states_explored: 2 }
        );
    }

    #[test]
    fn the_search_stops_at_the_state_limit() {
        assert_eq!(
            solve(shipped("pit"), 10),
            SolveOutcome::LimitReached {
                states_explored: 10
            }
        );
        assert_eq!(
            solve(shipped("pit"), 55).steps(),
            Some(10),
            "pit needs 55 states"
        );
    }

    /// A corridor of cells 0..=goal: action 0 goes left, 1 right, 2 jumps back to 0.
    struct Corridor {
        start: usize,
        goal: usize,
        position: usize,
    }

    impl Environment for Corridor {
        type Observation = usize;
        type State = usize;
        fn reset(&mut self, _seed: u64) -> usize {
            self.position = self.start;
            self.position
        }
        fn step(&mut self, action: usize) -> Step<usize> {
            self.position = match action {
                0 => self.position.saturating_sub(1),
                1 => (self.position + 1).min(self.goal),
                _ => 0,
            };
            Step {
                observation: self.position,
                reward: -1.0,
                terminated: self.is_terminal(),
                truncated: false,
            }
        }
        fn action_count(&self) -> usize {
            3
        }
        fn state(&self) -> usize {
            self.position
        }
        fn set_state(&mut self, state: &usize) {
            self.position = *state;
        }
        fn observe(&self) -> usize {
            self.position
        }
        fn is_terminal(&self) -> bool {
            self.position == self.goal
        }
    }

    #[test]
    fn works_for_any_environment() {
        let mut corridor = Corridor {
            start: 2,
            goal: 7,
            position: 0,
        };
        // From 2: cells 0..=7 are discovered in BFS order, 7 last.
        let outcome = minimum_steps(&mut corridor, 0, 100);
        assert_eq!(
            outcome,
            SolveOutcome::Solved {
                steps: 5,
                states_explored: 8
            }
        );
        corridor.start = 7;
        let outcome = minimum_steps(&mut corridor, 0, 100);
        assert_eq!(
            outcome,
            SolveOutcome::Solved {
                steps: 0,
                states_explored: 1
            }
        );
    }
}
