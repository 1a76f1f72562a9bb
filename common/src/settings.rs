//! The evaluation settings: everything about the protocol and the agent that changes a node's result
//! (DESIGN §3, §9). They are serialisable (they go into the cache namespace and onto the wire) and each
//! domain has documented defaults.

use serde::{Deserialize, Serialize};

use crate::agent::q_learning::QLearningConfig;
use crate::agent::sarsa_lambda::SarsaLambdaConfig;
use crate::convergence::ConvergenceRule;

/// Which domain a task set belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DomainKind {
    /// Block Dude (DESIGN §9.1), SARSA(λ) over tile-coded features.
    BlockDude,
    /// KeyCorridor (DESIGN §9.2), tabular Q-learning.
    KeyCorridor,
    /// Scores from a formula or a table, no RL (DESIGN §9.3).
    Synthetic,
}

impl DomainKind {
    /// Every domain, in a fixed order.
    pub const ALL: [DomainKind; 3] = [
        DomainKind::BlockDude,
        DomainKind::KeyCorridor,
        DomainKind::Synthetic,
    ];

    /// The name used on the command line, in files and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            DomainKind::BlockDude => "blockdude",
            DomainKind::KeyCorridor => "keycorridor",
            DomainKind::Synthetic => "synthetic",
        }
    }

    /// Parses a name written by [`DomainKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|kind| kind.name() == name)
    }
}

/// The convergence rule of DESIGN §9.4, applied to every configuration of every source task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvergenceSettings {
    /// Episodes per window; the mean return of consecutive windows is compared.
    pub window: usize,
    /// Largest change of the window mean that still counts as "not changing".
    pub tolerance: f64,
    /// Consecutive unchanged windows needed to call the task converged.
    pub patience: usize,
    /// Episode cap per configuration; reaching it ends training (and is reported).
    pub max_episodes: usize,
}

impl ConvergenceSettings {
    /// The learner-side rule.
    pub fn rule(&self) -> ConvergenceRule {
        ConvergenceRule {
            window: self.window,
            tolerance: self.tolerance,
            patience: self.patience,
            max_episodes: self.max_episodes,
        }
    }
}

impl From<ConvergenceRule> for ConvergenceSettings {
    fn from(rule: ConvergenceRule) -> Self {
        ConvergenceSettings {
            window: rule.window,
            tolerance: rule.tolerance,
            patience: rule.patience,
            max_episodes: rule.max_episodes,
        }
    }
}

/// The agent and its hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AgentSettings {
    /// Gradient-descent SARSA(λ) over tile-coded features (Block Dude).
    SarsaLambda {
        /// Trace decay λ.
        lambda: f64,
        /// Learning rate α.
        alpha: f64,
        /// Discount γ.
        gamma: f64,
        /// Exploration rate ε (fixed).
        epsilon: f64,
        /// Traces below this are dropped.
        trace_threshold: f64,
    },
    /// Tabular Q-learning over the egocentric view (KeyCorridor).
    QLearning {
        /// Learning rate α.
        alpha: f64,
        /// Discount γ.
        gamma: f64,
        /// Exploration rate ε (fixed).
        epsilon: f64,
    },
    /// No learner (synthetic domain).
    None,
}

impl AgentSettings {
    /// SARSA(λ) configuration, if this is a SARSA(λ) agent.
    pub fn sarsa_lambda(&self) -> Option<SarsaLambdaConfig> {
        match *self {
            AgentSettings::SarsaLambda {
                lambda,
                alpha,
                gamma,
                epsilon,
                trace_threshold,
            } => Some(SarsaLambdaConfig {
                lambda,
                alpha,
                gamma,
                epsilon,
                trace_threshold,
            }),
            _ => None,
        }
    }

    /// Q-learning configuration, if this is a Q-learning agent.
    pub fn q_learning(&self) -> Option<QLearningConfig> {
        match *self {
            AgentSettings::QLearning {
                alpha,
                gamma,
                epsilon,
            } => Some(QLearningConfig {
                alpha,
                gamma,
                epsilon,
            }),
            _ => None,
        }
    }
}

/// Everything that changes the result of a node evaluation, besides the task set and the seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSettings {
    /// E: learning episodes per target training task when scoring a node (DESIGN §3.2).
    pub target_episodes: u64,
    /// E_test: learning episodes per target test task in the test phase (DESIGN §8).
    pub test_episodes: u64,
    /// Step cap of one episode (Block Dude 100, KeyCorridor 400); a capped episode is truncated.
    pub episode_step_cap: usize,
    /// When source training stops.
    pub convergence: ConvergenceSettings,
    /// The learner.
    pub agent: AgentSettings,
}

impl EvaluationSettings {
    /// The documented defaults of each domain (DESIGN §3, §9).
    pub fn default_for(domain: DomainKind) -> Self {
        match domain {
            DomainKind::BlockDude => {
                let sarsa = SarsaLambdaConfig::default();
                EvaluationSettings {
                    target_episodes: 400,
                    test_episodes: 1400,
                    episode_step_cap: 100,
                    convergence: ConvergenceSettings::from(ConvergenceRule::block_dude()),
                    agent: AgentSettings::SarsaLambda {
                        lambda: sarsa.lambda,
                        alpha: sarsa.alpha,
                        gamma: sarsa.gamma,
                        epsilon: sarsa.epsilon,
                        trace_threshold: sarsa.trace_threshold,
                    },
                }
            }
            DomainKind::KeyCorridor => {
                let q = QLearningConfig::default();
                EvaluationSettings {
                    target_episodes: 5_000,
                    test_episodes: 15_000,
                    episode_step_cap: 400,
                    convergence: ConvergenceSettings::from(ConvergenceRule::key_corridor()),
                    agent: AgentSettings::QLearning {
                        alpha: q.alpha,
                        gamma: q.gamma,
                        epsilon: q.epsilon,
                    },
                }
            }
            DomainKind::Synthetic => EvaluationSettings {
                target_episodes: 1,
                test_episodes: 1,
                episode_step_cap: 1,
                convergence: ConvergenceSettings {
                    window: 1,
                    tolerance: 0.0,
                    patience: 1,
                    max_episodes: 1,
                },
                agent: AgentSettings::None,
            },
        }
    }

    /// Checks the settings against the domain; the error names the field and the reason.
    pub fn validate(&self, domain: DomainKind) -> Result<(), SettingsError> {
        let invalid = |field: &'static str, reason: &str| {
            Err(SettingsError::Invalid {
                field,
                reason: reason.to_string(),
            })
        };
        if self.target_episodes == 0 {
            return invalid("target_episodes", "must be at least 1");
        }
        if self.test_episodes == 0 {
            return invalid("test_episodes", "must be at least 1");
        }
        if self.episode_step_cap == 0 {
            return invalid("episode_step_cap", "must be at least 1");
        }
        let convergence = &self.convergence;
        if convergence.window == 0 || convergence.patience == 0 || convergence.max_episodes == 0 {
            return invalid(
                "convergence",
                "window, patience and max_episodes must be at least 1",
            );
        }
        if !(convergence.tolerance >= 0.0 && convergence.tolerance.is_finite()) {
            return invalid("convergence.tolerance", "must be a finite number >= 0");
        }
        let expected = match domain {
            DomainKind::BlockDude => matches!(self.agent, AgentSettings::SarsaLambda { .. }),
            DomainKind::KeyCorridor => matches!(self.agent, AgentSettings::QLearning { .. }),
            DomainKind::Synthetic => matches!(self.agent, AgentSettings::None),
        };
        if !expected {
            return invalid("agent", "this agent kind does not fit the domain");
        }
        let rates_ok = |values: &[f64]| values.iter().all(|v| (0.0..=1.0).contains(v));
        let rates = match self.agent {
            AgentSettings::SarsaLambda {
                lambda,
                alpha,
                gamma,
                epsilon,
                trace_threshold,
            } => rates_ok(&[lambda, alpha, gamma, epsilon, trace_threshold]),
            AgentSettings::QLearning {
                alpha,
                gamma,
                epsilon,
            } => rates_ok(&[alpha, gamma, epsilon]),
            AgentSettings::None => true,
        };
        if !rates {
            return invalid(
                "agent",
                "rates (λ, α, γ, ε, trace threshold) must lie in [0, 1]",
            );
        }
        Ok(())
    }
}

/// A setting that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// `field` is out of range.
    #[error("setting {field}: {reason}")]
    Invalid {
        /// The offending field.
        field: &'static str,
        /// Why it is rejected.
        reason: String,
    },
}
