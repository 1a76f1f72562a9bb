//! The bound of one file's `cursus tasks check`: every task's search within the per-search
//! [`SolverLimits`], and all of them together within [`FileBudget::max_file_states`] discovered
//! states, so that a file of many tasks (a KeyCorridor source with thousands of seeds) is checked
//! in bounded time. Once the file's states are spent, each remaining task is reported
//! [`SolveOutcome::NotSearched`] instead of searched.

use std::cell::Cell;

use crate::env::Environment;
use crate::tasks::solver::{minimum_steps, HeapSize, SolveOutcome, SolverLimit, SolverLimits};

/// The states one file's searches may discover together, and what they have discovered so far.
#[derive(Debug)]
pub struct FileBudget {
    /// Each search's own bounds.
    limits: SolverLimits,
    /// The most states all searches of the file discover together.
    max_file_states: usize,
    /// States discovered so far.
    spent: Cell<usize>,
}

impl FileBudget {
    /// 200 M states: the shipped files take well under a tenth of it; a KeyCorridor file of
    /// thousands of seeds stops here instead of running for hours.
    pub const DEFAULT_MAX_FILE_STATES: usize = 200_000_000;

    /// A budget of `max_file_states` for the file, each search within `limits`.
    pub fn new(limits: SolverLimits, max_file_states: usize) -> Self {
        FileBudget {
            limits,
            max_file_states,
            spent: Cell::new(0),
        }
    }

    /// Each search's bounds.
    pub fn limits(&self) -> SolverLimits {
        self.limits
    }

    /// The file's bound.
    pub fn max_file_states(&self) -> usize {
        self.max_file_states
    }

    /// States discovered so far by the file's searches.
    pub fn spent(&self) -> usize {
        self.spent.get()
    }

    /// [`minimum_steps`] within what is left of the file's states (and the per-search bounds);
    /// [`SolveOutcome::NotSearched`] once nothing is left. A search stopped by the file's bound
    /// reports [`SolverLimit::FileStates`].
    pub fn solve<E>(&self, env: &mut E, seed: u64) -> SolveOutcome
    where
        E: Environment,
        E::State: HeapSize,
    {
        let left = self.max_file_states.saturating_sub(self.spent.get());
        if left == 0 {
            return SolveOutcome::NotSearched;
        }
        let file_bound_is_tighter = left < self.limits.max_states;
        let limits = SolverLimits {
            max_states: self.limits.max_states.min(left),
            ..self.limits
        };
        let outcome = minimum_steps(env, seed, limits);
        self.spent
            .set(self.spent.get().saturating_add(outcome.states_explored()));
        match outcome {
            SolveOutcome::LimitReached {
                states_explored,
                memory_bytes,
                limit: SolverLimit::States,
            } if file_bound_is_tighter => SolveOutcome::LimitReached {
                states_explored,
                memory_bytes,
                limit: SolverLimit::FileStates,
            },
            outcome => outcome,
        }
    }
}

impl Default for FileBudget {
    /// The default per-search limits and [`FileBudget::DEFAULT_MAX_FILE_STATES`].
    fn default() -> Self {
        Self::new(SolverLimits::default(), Self::DEFAULT_MAX_FILE_STATES)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::chain::env::Chain;

    #[test]
    fn searches_share_the_files_states_and_later_ones_are_not_searched() {
        // A chain of length 6 is solved in 5 steps, discovering 6 states (positions 0 to 5; the
        // backward action from 0 stays at 0). A file bound of 14: the first two searches take
        // 6 each (12), the third is left 2 and stops there, the fourth is not searched.
        let budget = FileBudget::new(SolverLimits::default(), 14);
        let mut outcomes = Vec::new();
        for _ in 0..4 {
            outcomes.push(budget.solve(&mut Chain::new(6, 50), 0));
        }
        assert_eq!(
            outcomes[..2],
            [SolveOutcome::Solved {
                steps: 5,
                states_explored: 6
            }; 2]
        );
        assert!(
            matches!(
                outcomes[2],
                SolveOutcome::LimitReached {
                    states_explored: 2,
                    limit: SolverLimit::FileStates,
                    ..
                }
            ),
            "{:?}",
            outcomes[2]
        );
        assert_eq!(outcomes[3], SolveOutcome::NotSearched);
        assert_eq!(budget.spent(), 14);
    }

    #[test]
    fn a_per_search_bound_tighter_than_the_files_is_reported_as_itself() {
        let limits = SolverLimits {
            max_states: 3,
            max_memory: usize::MAX,
        };
        let budget = FileBudget::new(limits, 1_000);
        assert!(matches!(
            budget.solve(&mut Chain::new(6, 50), 0),
            SolveOutcome::LimitReached {
                states_explored: 3,
                limit: SolverLimit::States,
                ..
            }
        ));
    }
}
