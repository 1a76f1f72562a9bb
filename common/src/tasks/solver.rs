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
