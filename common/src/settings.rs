//! The evaluation settings: everything about the protocol and the agent that changes a node's result
//! (design.md §3, §9). They are serialisable (they go into the cache namespace and onto the wire) and each
//! domain has documented defaults. A configuration file's `[evaluation]` table is read as
//! [`EvaluationOverrides`]: every field optional, each one given replaces the domain's default.
//!
//! Ranges (checked by [`EvaluationSettings::validate`], inclusive):
//!
//! | field | range | Block Dude | KeyCorridor |
//! |---|---|---|---|
//! | `target_episodes` | 1..=1000000 | 400 | 5000 |
//! | `test_episodes` | 1..=1000000 | 1400 | 15000 |
//! | `episode_step_cap` | 1..=1000000 | 100 | 400 |
//! | `convergence.window` | 1..=100000 | 10 | 50 |
//! | `convergence.tolerance` | 0..=1000000000 (finite) | 2.0 | 2.0 |
//! | `convergence.patience` | 1..=10000 | 3 | 3 |
//! | `convergence.max_episodes` | 1..=10000000 | 1000 | 5000 |
//! | `agent.kind` | the domain's: `sarsa-lambda`, `q-learning`, `none` (synthetic) | `sarsa-lambda` | `q-learning` |
//! | `agent.lambda`, `agent.trace_threshold` (SARSA(λ) only) | 0..=1 | 0.5, 0.01 | — |
//! | `agent.alpha`, `agent.gamma`, `agent.epsilon` | 0..=1 | 0.02, 1.0, 0.1 | 0.1, 0.99, 0.1 |
//! | `score_seeds` (K, design.md §5.1; the run option `--score-seeds`) | 1..=1000 | 1 | 1 |
//!
//! `score_seeds` is left out of the serialised settings when it is 1 (and read as 1 when absent),
//! so that every file, cache namespace and run id of a K = 1 run is what it was before the field
//! existed. A domain with no scoring to repeat (the synthetic one) refuses K ≥ 2
//! ([`DomainFit::repeats_scoring`]).

use serde::{Deserialize, Serialize};

use crate::agent::q_learning::QLearningConfig;
use crate::agent::sarsa_lambda_config::SarsaLambdaConfig;
use crate::convergence::ConvergenceRule;

/// The convergence rule of design.md §9.4, applied to every configuration of every source task.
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

/// The agent and its hyperparameters: each learner's own configuration struct, tagged by `kind`
/// (`kind = "sarsa-lambda"` and the [`SarsaLambdaConfig`] fields, and so on). The settings are
/// `Clone`, not `Copy`, so a learner's configuration may own structured data (a list of layer
/// sizes, a schedule): a new learner adds its variant here with its own struct.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AgentSettings {
    /// Gradient-descent SARSA(λ) over tile-coded features (Block Dude).
    SarsaLambda(SarsaLambdaConfig),
    /// Tabular Q-learning (KeyCorridor, chain).
    QLearning(QLearningConfig),
    /// No learner (synthetic domain).
    None,
}

impl AgentSettings {
    /// SARSA(λ) configuration, if this is a SARSA(λ) agent.
    pub fn sarsa_lambda(&self) -> Option<SarsaLambdaConfig> {
        match *self {
            AgentSettings::SarsaLambda(config) => Some(config),
            _ => None,
        }
    }

    /// Q-learning configuration, if this is a Q-learning agent.
    pub fn q_learning(&self) -> Option<QLearningConfig> {
        match *self {
            AgentSettings::QLearning(config) => Some(config),
            _ => None,
        }
    }
}

/// Everything that changes the result of a node evaluation, besides the task set and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSettings {
    /// E: learning episodes per target training task when scoring a node (design.md §3.2).
    pub target_episodes: u64,
    /// E_test: learning episodes per target test task in the test phase (design.md §8).
    pub test_episodes: u64,
    /// Step cap of one episode (Block Dude 100, KeyCorridor 400); a capped episode is truncated.
    pub episode_step_cap: usize,
    /// When source training stops.
    pub convergence: ConvergenceSettings,
    /// The learner.
    pub agent: AgentSettings,
    /// K: independent scorings of every node, whose mean is its score (design.md §5.1); 1, the
    /// default, is design.md §3 unchanged. Not serialised when 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub score_seeds: u64,
}

/// The default of [`EvaluationSettings::score_seeds`].
fn one() -> u64 {
    1
}

/// True for the default [`EvaluationSettings::score_seeds`] (left out of files).
fn is_one(value: &u64) -> bool {
    *value == 1
}

/// What settings must fit: a domain, as far as its settings see it. Every domain gives one
/// (`From<&dyn Domain>`, in `crate::domain`), and so does every registered kind
/// (`From<DomainKind>`, in `crate::registry`), so the settings name neither.
#[derive(Debug, Clone, PartialEq)]
pub struct DomainFit {
    /// The domain's name, for messages.
    pub name: &'static str,
    /// The agent its learner takes.
    pub agent: AgentKind,
    /// Whether its score is measured by learning, so that repeating it (`score_seeds` > 1)
    /// means something.
    pub repeats_scoring: bool,
    /// Its documented default settings (design.md §3, §9), kept with the domain.
    pub defaults: EvaluationSettings,
}

impl EvaluationSettings {
    /// The documented defaults of `domain` (design.md §3, §9), kept with the domain.
    pub fn default_for(domain: impl Into<DomainFit>) -> Self {
        domain.into().defaults
    }

    /// Checks the settings against `domain` and the ranges of the module header; the error
    /// names the field, the value and the range.
    pub fn validate(&self, domain: impl Into<DomainFit>) -> Result<(), SettingsError> {
        let domain = domain.into();
        check_count("target_episodes", self.target_episodes, MAX_EPISODES)?;
        check_count("test_episodes", self.test_episodes, MAX_EPISODES)?;
        check_count(
            "episode_step_cap",
            self.episode_step_cap as u64,
            MAX_EPISODE_STEP_CAP,
        )?;
        let convergence = &self.convergence;
        check_count(
            "convergence.window",
            convergence.window as u64,
            MAX_CONVERGENCE_WINDOW,
        )?;
        check_count(
            "convergence.patience",
            convergence.patience as u64,
            MAX_CONVERGENCE_PATIENCE,
        )?;
        check_count(
            "convergence.max_episodes",
            convergence.max_episodes as u64,
            MAX_EPISODE_CAP,
        )?;
        if !(0.0..=MAX_TOLERANCE).contains(&convergence.tolerance) {
            return Err(SettingsError::Invalid {
                field: "convergence.tolerance",
                reason: format!(
                    "{} is out of range: expected a number in 0..={MAX_TOLERANCE}",
                    convergence.tolerance
                ),
            });
        }
        let expected = domain.agent;
        if self.agent.kind() != expected {
            return Err(SettingsError::Invalid {
                field: "agent.kind",
                reason: format!(
                    "`{}` does not fit the {} domain, whose agent is `{}`",
                    self.agent.kind().name(),
                    domain.name,
                    expected.name()
                ),
            });
        }
        for (rate, value) in self.agent.rates() {
            if !(0.0..=1.0).contains(&value) {
                return Err(SettingsError::Invalid {
                    field: rate.field(),
                    reason: format!("{value} is out of range: expected a number in 0..=1"),
                });
            }
        }
        check_count("score_seeds", self.score_seeds, MAX_SCORE_SEEDS)?;
        if self.score_seeds > 1 && !domain.repeats_scoring {
            return Err(SettingsError::Invalid {
                field: "score_seeds",
                reason: format!(
                    "{} scorings asked for (--score-seeds), but the {} domain has no scoring to repeat (its score is a row or formula of its task file): use 1",
                    self.score_seeds,
                    domain.name
                ),
            });
        }
        Ok(())
    }
}

/// Largest `score_seeds` (K of design.md §5.1).
pub const MAX_SCORE_SEEDS: u64 = 1000;

/// Largest `target_episodes` and `test_episodes`.
pub const MAX_EPISODES: u64 = 1_000_000;
/// Largest `episode_step_cap`.
pub const MAX_EPISODE_STEP_CAP: u64 = 1_000_000;
/// Largest `convergence.window`.
pub const MAX_CONVERGENCE_WINDOW: u64 = 100_000;
/// Largest `convergence.patience`.
pub const MAX_CONVERGENCE_PATIENCE: u64 = 10_000;
/// Largest `convergence.max_episodes`.
pub const MAX_EPISODE_CAP: u64 = 10_000_000;
/// Largest `convergence.tolerance`.
pub const MAX_TOLERANCE: f64 = 1e9;

/// `value` must lie in `1..=max`.
fn check_count(field: &'static str, value: u64, max: u64) -> Result<(), SettingsError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(SettingsError::Invalid {
            field,
            reason: format!("{value} is out of range: expected a whole number in 1..={max}"),
        })
    }
}

/// The kind of an [`AgentSettings`], as written in `agent.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentKind {
    /// [`AgentSettings::SarsaLambda`].
    SarsaLambda,
    /// [`AgentSettings::QLearning`].
    QLearning,
    /// [`AgentSettings::None`].
    None,
}

impl AgentKind {
    /// The name written in files.
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::SarsaLambda => "sarsa-lambda",
            AgentKind::QLearning => "q-learning",
            AgentKind::None => "none",
        }
    }
}

impl AgentSettings {
    /// Its kind.
    pub fn kind(&self) -> AgentKind {
        match self {
            AgentSettings::SarsaLambda(_) => AgentKind::SarsaLambda,
            AgentSettings::QLearning(_) => AgentKind::QLearning,
            AgentSettings::None => AgentKind::None,
        }
    }

    /// The agent with each of its rates replaced by `f(rate, value)`, called in the order of its
    /// configuration's fields: the one place that says which rates each agent has.
    fn map_rates(&self, mut f: impl FnMut(Rate, f64) -> f64) -> AgentSettings {
        match self {
            AgentSettings::SarsaLambda(config) => AgentSettings::SarsaLambda(SarsaLambdaConfig {
                lambda: f(Rate::Lambda, config.lambda),
                alpha: f(Rate::Alpha, config.alpha),
                gamma: f(Rate::Gamma, config.gamma),
                epsilon: f(Rate::Epsilon, config.epsilon),
                trace_threshold: f(Rate::TraceThreshold, config.trace_threshold),
            }),
            AgentSettings::QLearning(config) => AgentSettings::QLearning(QLearningConfig {
                alpha: f(Rate::Alpha, config.alpha),
                gamma: f(Rate::Gamma, config.gamma),
                epsilon: f(Rate::Epsilon, config.epsilon),
            }),
            AgentSettings::None => AgentSettings::None,
        }
    }

    /// Its rates (each in 0..=1), in the order of its configuration's fields.
    fn rates(&self) -> Vec<(Rate, f64)> {
        let mut rates = Vec::new();
        self.map_rates(|rate, value| {
            rates.push((rate, value));
            value
        });
        rates
    }

    /// Its value of `rate`, if it has that rate.
    fn rate(&self, rate: Rate) -> Option<f64> {
        self.rates()
            .into_iter()
            .find(|&(its, _)| its == rate)
            .map(|(_, value)| value)
    }
}

/// A rate of an agent (a number in 0..=1), as `[evaluation.agent]` has them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rate {
    /// Trace decay λ (SARSA(λ)).
    Lambda,
    /// Learning rate α.
    Alpha,
    /// Discount γ.
    Gamma,
    /// Exploration rate ε.
    Epsilon,
    /// Trace threshold (SARSA(λ)).
    TraceThreshold,
}

impl Rate {
    /// Every rate, in the order of [`AgentOverrides`]' fields (the first foreign one is named).
    const ALL: [Rate; 5] = [
        Rate::Lambda,
        Rate::Alpha,
        Rate::Gamma,
        Rate::Epsilon,
        Rate::TraceThreshold,
    ];

    /// The field, as errors name it.
    fn field(self) -> &'static str {
        match self {
            Rate::Lambda => "agent.lambda",
            Rate::Alpha => "agent.alpha",
            Rate::Gamma => "agent.gamma",
            Rate::Epsilon => "agent.epsilon",
            Rate::TraceThreshold => "agent.trace_threshold",
        }
    }
}

/// A configuration file's `[evaluation]` table: every field optional; each one given replaces
/// the domain's default ([`EvaluationOverrides::over`]), nested tables field by field too.
/// K (`score_seeds`) is not among them: it is the run option `--score-seeds` (a top-level key of
/// the file), set on the settings after the overrides.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationOverrides {
    /// E: learning episodes per target training task.
    pub target_episodes: Option<u64>,
    /// E_test: learning episodes per target test task.
    pub test_episodes: Option<u64>,
    /// Step cap of one episode.
    pub episode_step_cap: Option<usize>,
    /// `[evaluation.convergence]`.
    pub convergence: Option<ConvergenceOverrides>,
    /// `[evaluation.agent]`.
    pub agent: Option<AgentOverrides>,
}

/// `[evaluation.convergence]`: every field optional.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvergenceOverrides {
    /// Episodes per window.
    pub window: Option<usize>,
    /// Largest change of the window mean still counted as stable.
    pub tolerance: Option<f64>,
    /// Stable windows in a row needed.
    pub patience: Option<usize>,
    /// Episode cap per configuration.
    pub max_episodes: Option<usize>,
}

/// `[evaluation.agent]`: every field optional; `kind`, if given, must be the domain's agent, and
/// only that agent's fields may be set.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentOverrides {
    /// The agent kind (`sarsa-lambda`, `q-learning` or `none`).
    pub kind: Option<AgentKind>,
    /// Trace decay λ (SARSA(λ)).
    pub lambda: Option<f64>,
    /// Learning rate α.
    pub alpha: Option<f64>,
    /// Discount γ.
    pub gamma: Option<f64>,
    /// Exploration rate ε.
    pub epsilon: Option<f64>,
    /// Traces below this are dropped (SARSA(λ)).
    pub trace_threshold: Option<f64>,
}

impl From<EvaluationSettings> for EvaluationOverrides {
    /// Overrides that set every field to `settings`' (`score_seeds` is a run option, not a field
    /// of `[evaluation]`: [`EvaluationOverrides::over`] keeps the base's).
    fn from(settings: EvaluationSettings) -> Self {
        let rate = |rate| settings.agent.rate(rate);
        let agent = AgentOverrides {
            kind: Some(settings.agent.kind()),
            lambda: rate(Rate::Lambda),
            alpha: rate(Rate::Alpha),
            gamma: rate(Rate::Gamma),
            epsilon: rate(Rate::Epsilon),
            trace_threshold: rate(Rate::TraceThreshold),
        };
        let convergence = settings.convergence;
        EvaluationOverrides {
            target_episodes: Some(settings.target_episodes),
            test_episodes: Some(settings.test_episodes),
            episode_step_cap: Some(settings.episode_step_cap),
            convergence: Some(ConvergenceOverrides {
                window: Some(convergence.window),
                tolerance: Some(convergence.tolerance),
                patience: Some(convergence.patience),
                max_episodes: Some(convergence.max_episodes),
            }),
            agent: Some(agent),
        }
    }
}

impl EvaluationOverrides {
    /// `base` with every field set here replaced. Fails if `agent.kind` is not `base`'s agent or
    /// a field of another agent is set; the result is not validated (see
    /// [`EvaluationSettings::validate`]).
    pub fn over(&self, base: EvaluationSettings) -> Result<EvaluationSettings, SettingsError> {
        let mut settings = base;
        settings.target_episodes = self.target_episodes.unwrap_or(settings.target_episodes);
        settings.test_episodes = self.test_episodes.unwrap_or(settings.test_episodes);
        settings.episode_step_cap = self.episode_step_cap.unwrap_or(settings.episode_step_cap);
        if let Some(over) = self.convergence {
            let c = &mut settings.convergence;
            c.window = over.window.unwrap_or(c.window);
            c.tolerance = over.tolerance.unwrap_or(c.tolerance);
            c.patience = over.patience.unwrap_or(c.patience);
            c.max_episodes = over.max_episodes.unwrap_or(c.max_episodes);
        }
        if let Some(over) = self.agent {
            settings.agent = over.over(settings.agent.clone())?;
        }
        Ok(settings)
    }
}

impl AgentOverrides {
    fn over(&self, base: AgentSettings) -> Result<AgentSettings, SettingsError> {
        if let Some(kind) = self.kind.filter(|&kind| kind != base.kind()) {
            return Err(SettingsError::Invalid {
                field: "agent.kind",
                reason: format!(
                    "`{}` does not fit the domain, whose agent is `{}`",
                    kind.name(),
                    base.kind().name()
                ),
            });
        }
        let foreign = Rate::ALL
            .into_iter()
            .find(|&rate| self.rate(rate).is_some() && base.rate(rate).is_none());
        if let Some(rate) = foreign {
            return Err(SettingsError::Invalid {
                field: rate.field(),
                reason: format!("the `{}` agent has no such setting", base.kind().name()),
            });
        }
        Ok(base.map_rates(|rate, value| self.rate(rate).unwrap_or(value)))
    }

    /// The value given for `rate`, if any.
    fn rate(&self, rate: Rate) -> Option<f64> {
        match rate {
            Rate::Lambda => self.lambda,
            Rate::Alpha => self.alpha,
            Rate::Gamma => self.gamma,
            Rate::Epsilon => self.epsilon,
            Rate::TraceThreshold => self.trace_threshold,
        }
    }
}

/// A setting that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// `field` (of the `[evaluation]` table) is out of range.
    #[error("evaluation.{field}: {reason}")]
    Invalid {
        /// The offending field.
        field: &'static str,
        /// Why it is rejected.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::DomainKind;

    #[test]
    fn every_domain_default_is_valid() {
        for &domain in DomainKind::ALL {
            assert_eq!(
                EvaluationSettings::default_for(domain).validate(domain),
                Ok(())
            );
        }
    }

    #[test]
    fn one_overridden_field_keeps_every_other_default() {
        let base = EvaluationSettings::default_for(DomainKind::KeyCorridor);
        let overrides = EvaluationOverrides {
            target_episodes: Some(7),
            convergence: Some(ConvergenceOverrides {
                patience: Some(5),
                ..Default::default()
            }),
            agent: Some(AgentOverrides {
                epsilon: Some(0.3),
                ..Default::default()
            }),
            ..Default::default()
        };
        let mut expected = base.clone();
        expected.target_episodes = 7;
        expected.convergence.patience = 5;
        expected.agent = AgentSettings::QLearning(QLearningConfig {
            alpha: 0.1,
            gamma: 0.99,
            epsilon: 0.3,
        });
        assert_eq!(overrides.over(base), Ok(expected.clone()));
        // All fields set: the overrides are the settings themselves.
        let full = EvaluationOverrides::from(expected.clone());
        assert_eq!(
            full.over(EvaluationSettings::default_for(DomainKind::KeyCorridor)),
            Ok(expected)
        );
    }

    #[test]
    fn another_agent_or_its_fields_are_refused_by_name() {
        let base = EvaluationSettings::default_for(DomainKind::KeyCorridor);
        let lambda = EvaluationOverrides {
            agent: Some(AgentOverrides {
                lambda: Some(0.5),
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(
            lambda.over(base.clone()).unwrap_err().to_string(),
            "evaluation.agent.lambda: the `q-learning` agent has no such setting"
        );
        let kind = EvaluationOverrides {
            agent: Some(AgentOverrides {
                kind: Some(AgentKind::SarsaLambda),
                ..Default::default()
            }),
            ..Default::default()
        };
        assert!(kind
            .over(base)
            .unwrap_err()
            .to_string()
            .starts_with("evaluation.agent.kind: `sarsa-lambda` does not fit"));
    }

    #[test]
    fn out_of_range_values_name_the_field_and_the_range() {
        let domain = DomainKind::BlockDude;
        let error = |change: fn(&mut EvaluationSettings)| {
            let mut settings = EvaluationSettings::default_for(domain);
            change(&mut settings);
            settings.validate(domain).unwrap_err().to_string()
        };
        assert_eq!(
            error(|s| s.test_episodes = u64::MAX),
            "evaluation.test_episodes: 18446744073709551615 is out of range: expected a whole number in 1..=1000000"
        );
        assert_eq!(
            error(|s| s.convergence.window = 0),
            "evaluation.convergence.window: 0 is out of range: expected a whole number in 1..=100000"
        );
        assert!(error(|s| s.convergence.tolerance = f64::INFINITY)
            .starts_with("evaluation.convergence.tolerance: inf is out of range"));
        assert!(
            error(|s| s.agent = AgentSettings::QLearning(QLearningConfig {
                alpha: 0.1,
                gamma: 0.9,
                epsilon: 0.1
            }))
            .starts_with("evaluation.agent.kind: `q-learning` does not fit the blockdude domain")
        );
        assert!(error(|s| {
            if let AgentSettings::SarsaLambda(config) = &mut s.agent {
                config.alpha = f64::NAN;
            }
        })
        .starts_with("evaluation.agent.alpha: NaN is out of range"));
    }

    #[test]
    fn score_seeds_are_left_out_of_files_when_one_and_read_as_one_when_absent() {
        let once = EvaluationSettings::default_for(DomainKind::BlockDude);
        assert_eq!(once.score_seeds, 1);
        let text = serde_json::to_string(&once).unwrap();
        assert!(!text.contains("score_seeds"), "{text}");
        assert_eq!(
            serde_json::from_str::<EvaluationSettings>(&text).unwrap(),
            once
        );
        let thrice = EvaluationSettings {
            score_seeds: 3,
            ..once
        };
        let text = serde_json::to_string(&thrice).unwrap();
        assert!(text.ends_with(r#","score_seeds":3}"#), "{text}");
        assert_eq!(
            serde_json::from_str::<EvaluationSettings>(&text).unwrap(),
            thrice
        );
    }

    #[test]
    fn score_seeds_have_a_range_and_the_synthetic_domain_refuses_more_than_one() {
        for &domain in DomainKind::ALL {
            let settings = |score_seeds| EvaluationSettings {
                score_seeds,
                ..EvaluationSettings::default_for(domain)
            };
            assert_eq!(settings(1).validate(domain), Ok(()));
            assert_eq!(
                settings(0).validate(domain).unwrap_err().to_string(),
                "evaluation.score_seeds: 0 is out of range: expected a whole number in 1..=1000"
            );
            assert!(settings(1001).validate(domain).is_err());
            let repeated = settings(MAX_SCORE_SEEDS).validate(domain);
            if domain == DomainKind::Synthetic {
                let error = repeated.unwrap_err().to_string();
                assert!(
                    error.starts_with("evaluation.score_seeds: 1000 scorings asked for (--score-seeds), but the synthetic domain has no scoring to repeat"),
                    "{error}"
                );
            } else {
                assert_eq!(repeated, Ok(()), "{}", domain.name());
            }
        }
    }
}
