//! Minimum solution length of a task by breadth-first search over the full state.
//!
//! The search starts from `reset(seed)`, expands a state by restoring it with `set_state` and
//! applying every action, and stops at the first state for which `is_terminal()` holds. Terminal
//! states are not expanded. The environment's step cap plays no part (restoring a state restarts
//! the episode's step counter), so a minimum larger than the cap means the task cannot be solved
//! within one episode — callers compare the two. Works for any deterministic [`Environment`].
//!
//! The search is bounded ([`SolverLimits`]): it stops after discovering `max_states` distinct
//! states, or when its estimate of the memory the discovered states take reaches `max_memory`
//! bytes (see [`state_footprint`]), whichever comes first. A 255 × 255 Block Dude map with thousands of
//! blocks has states of tens of KiB, so the memory bound is the one that stops it.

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
    /// The search stopped at one of its [`SolverLimits`] after discovering `states_explored`
    /// distinct states, taking about `memory_bytes`.
    LimitReached {
        states_explored: usize,
        memory_bytes: usize,
        limit: SolverLimit,
    },
    /// Not searched: the file's searches had spent its
    /// [`crate::tasks::file_budget::FileBudget`] before this task.
    NotSearched,
}

/// Which bound stopped a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverLimit {
    /// [`SolverLimits::max_states`].
    States,
    /// [`SolverLimits::max_memory`].
    Memory,
    /// What was left of the file's states ([`crate::tasks::file_budget::FileBudget`]).
    FileStates,
}

/// The bounds of one search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SolverLimits {
    /// The most distinct states discovered (the start included).
    pub max_states: usize,
    /// The most bytes the discovered states may take, as estimated by [`state_footprint`].
    pub max_memory: usize,
}

impl SolverLimits {
    /// 20 M states.
    pub const DEFAULT_MAX_STATES: usize = 20_000_000;
    /// 512 MiB.
    pub const DEFAULT_MAX_MEMORY: usize = 512 << 20;
}

impl Default for SolverLimits {
    /// [`SolverLimits::DEFAULT_MAX_STATES`] and [`SolverLimits::DEFAULT_MAX_MEMORY`].
    fn default() -> Self {
        Self {
            max_states: Self::DEFAULT_MAX_STATES,
            max_memory: Self::DEFAULT_MAX_MEMORY,
        }
    }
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
            | SolveOutcome::LimitReached {
                states_explored, ..
            } => states_explored,
            SolveOutcome::NotSearched => 0,
        }
    }
}

/// The heap bytes a state owns besides its inline size (what the memory bound counts).
pub trait HeapSize {
    /// Bytes owned on the heap.
    fn heap_bytes(&self) -> usize;
}

impl HeapSize for usize {
    fn heap_bytes(&self) -> usize {
        0
    }
}

/// The bytes one discovered state is charged: three times its inline and heap size — one copy in
/// the seen set, one in a frontier layer, and the slack of both (the hash set's free slots, the
/// frontier copy's spare capacity, up to its size again).
pub fn state_footprint<S: HeapSize>(state: &S) -> usize {
    3 * (std::mem::size_of::<S>() + state.heap_bytes())
}

/// Breadth-first search for the fewest steps from `reset(seed)` to a terminal state, within
/// `limits`. Leaves `env` in an arbitrary state; reset it afterwards.
pub fn minimum_steps<E>(env: &mut E, seed: u64, limits: SolverLimits) -> SolveOutcome
where
    E: Environment,
    E::State: HeapSize,
{
    env.reset(seed);
    if env.is_terminal() {
        return SolveOutcome::Solved {
            steps: 0,
            states_explored: 1,
        };
    }
    let start = env.state();
    let mut memory = state_footprint(&start);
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
                let footprint = state_footprint(&successor);
                let limit = if seen.len() >= limits.max_states {
                    Some(SolverLimit::States)
                } else if memory.saturating_add(footprint) > limits.max_memory {
                    Some(SolverLimit::Memory)
                } else {
                    None
                };
                if let Some(limit) = limit {
                    return SolveOutcome::LimitReached {
                        states_explored: seen.len(),
                        memory_bytes: memory,
                        limit,
                    };
                }
                memory += footprint;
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
    use crate::domain::blockdude::env::{BlockDude, DEFAULT_MAX_STEPS};
    use crate::domain::blockdude::task_file::{
        parse_blockdude_file, BlockDudeTask, SHIPPED_BLOCKDUDE_MAPS,
    };
    use crate::env::Step;
    use std::path::Path;
    use std::sync::Arc;

    fn solve(task: BlockDudeTask, state_limit: usize) -> SolveOutcome {
        let mut env = BlockDude::new(Arc::new(task.map), DEFAULT_MAX_STEPS);
        let limits = SolverLimits {
            max_states: state_limit,
            max_memory: usize::MAX,
        };
        minimum_steps(&mut env, 0, limits)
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
        let SolveOutcome::LimitReached {
            states_explored,
            memory_bytes,
            limit,
        } = solve(shipped("pit"), 10)
        else {
            panic!("pit needs more than 10 states");
        };
        assert_eq!((states_explored, limit), (10, SolverLimit::States));
        // pit has one block: every state has the same footprint.
        let footprint = state_footprint(shipped("pit").map.initial_state());
        assert_eq!(memory_bytes, 10 * footprint);
        assert_eq!(
            solve(shipped("pit"), 55).steps(),
            Some(10),
            "pit needs 55 states"
        );
    }

    #[test]
    fn the_search_stops_at_the_memory_limit() {
        // A usize state owns nothing on the heap: 3 × 8 = 24 bytes each. From 2 (24 bytes), depth
        // 1 discovers 1, 3 and 0 (96 bytes); depth 2 finds 4 next, which would make 120 > 96.
        let mut corridor = Corridor {
            start: 2,
            goal: 7,
            position: 0,
        };
        assert_eq!(state_footprint(&0usize), 24);
        let limits = SolverLimits {
            max_states: 1_000,
            max_memory: 96,
        };
        assert_eq!(
            minimum_steps(&mut corridor, 0, limits),
            SolveOutcome::LimitReached {
                states_explored: 4,
                memory_bytes: 96,
                limit: SolverLimit::Memory
            }
        );
    }

    #[test]
    fn a_huge_map_with_thousands_of_blocks_stops_at_the_memory_limit_quickly() {
        // 255 × 255, a brick floor, 16 000 blocks in the air above it, the agent far from the
        // exit: every state holds 16 000 block positions (32 000 heap bytes), so 8 MiB hold
        // fewer than 100 states.
        let mut text = String::from("[huge] width=255 height=255\n");
        let mut blocks = 0;
        for row in 0..255 {
            let line: String = (0..255)
                .map(|x| match (row, x) {
                    (254, _) => '#',
                    (253, 0) => '>',
                    (253, 254) => 'E',
                    (r, _) if r < 253 && blocks < 16_000 && (r * 255 + x) % 4 == 0 => {
                        blocks += 1;
                        'B'
                    }
                    _ => '.',
                })
                .collect();
            text.push_str(&line);
            text.push('\n');
        }
        assert_eq!(blocks, 16_000);
        let task = parse_blockdude_file(&text, Path::new("<memory>"))
            .unwrap()
            .remove(0);
        let mut env = BlockDude::new(Arc::new(task.map), DEFAULT_MAX_STEPS);
        let limits = SolverLimits {
            max_states: SolverLimits::DEFAULT_MAX_STATES,
            max_memory: 8 << 20,
        };
        let outcome = minimum_steps(&mut env, 0, limits);
        let SolveOutcome::LimitReached {
            states_explored,
            memory_bytes,
            limit: SolverLimit::Memory,
        } = outcome
        else {
            panic!("{outcome:?}");
        };
        assert!(memory_bytes <= 8 << 20);
        assert!((1..100).contains(&states_explored), "{states_explored}");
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
        let limits = SolverLimits {
            max_states: 100,
            max_memory: usize::MAX,
        };
        let outcome = minimum_steps(&mut corridor, 0, limits);
        assert_eq!(
            outcome,
            SolveOutcome::Solved {
                steps: 5,
                states_explored: 8
            }
        );
        corridor.start = 7;
        let outcome = minimum_steps(&mut corridor, 0, limits);
        assert_eq!(
            outcome,
            SolveOutcome::Solved {
                steps: 0,
                states_explored: 1
            }
        );
    }
}
