//! What one learning episode reports: its undiscounted return, its length and how it ended.

/// The result of one learning episode (`run_episode` of a learner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOutcome {
    /// Sum of the episode's rewards, undiscounted (the regret metric sums these).
    pub total_return: f64,
    /// Environment steps taken (each counts towards the step cost κ).
    pub steps: u64,
    /// True if the episode ended in a terminal state (goal reached); false if it was truncated.
    pub terminated: bool,
}
