//! What `cursus tasks check` reports of one task: each domain's `Domain::check_tasks` makes these,
//! [`super::check`] prints them.

use super::solver::SolveOutcome;

/// One checked task (a map, or one KeyCorridor layout).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedTask {
    /// Name (KeyCorridor: class and seed).
    pub name: String,
    /// Its role in the task set.
    pub role: String,
    /// `W×H`.
    pub size: String,
    /// The solver's answer (`None` for the synthetic domain, which has no environment).
    pub solution: Option<SolveOutcome>,
}
