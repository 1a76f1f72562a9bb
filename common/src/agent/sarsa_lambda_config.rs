//! SARSA(λ)'s hyperparameters, as the settings carry them (`crate::settings::AgentSettings`). The
//! learner itself is Block Dude's (`domain::blockdude::sarsa_lambda`): it is linear in Block
//! Dude's own tile coding.

/// Hyperparameters of SARSA(λ); the defaults are the dissertation's Block Dude settings. Written
/// in files and the cache namespace as `agent.*` (`crate::settings::AgentSettings`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SarsaLambdaConfig {
    /// Trace decay λ. Default 0.5.
    pub lambda: f64,
    /// Learning rate α (per weight; 6 active tiles make the effective step 6α). Default 0.02.
    pub alpha: f64,
    /// Discount γ. Default 1.0 (episodes are capped, so returns stay finite).
    pub gamma: f64,
    /// Exploration rate ε of the fixed ε-greedy policy. Default 0.1.
    pub epsilon: f64,
    /// Traces whose eligibility falls below this are dropped (BURLAP's `minEligibityForUpdate`). Default 0.01.
    pub trace_threshold: f64,
}

impl Default for SarsaLambdaConfig {
    fn default() -> Self {
        Self {
            lambda: 0.5,
            alpha: 0.02,
            gamma: 1.0,
            epsilon: 0.1,
            trace_threshold: 0.01,
        }
    }
}
