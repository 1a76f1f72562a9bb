//! The numbers of one node evaluation, everything but the policy: one struct for the evaluation
//! itself, the cache record, the wire and the results file (design.md §3), with the unit budgets
//! count them in.
//!
//! A result that comes from outside the process (a worker's reply, a record read back from the
//! cache) is checked with [`NodeResult::validate`]: score finite with |score| ≤ [`MAX_ABS_SCORE`]
//! (2^53); policy change in [0, 1]; every step and episode count ≤ [`MAX_COUNT`] (2^53: each is
//! exact as an f64, as JSON readers parse it, and a sum of two cannot overflow u64; longer sums
//! are checked, [`CostOverflow`]); capped configurations ≤ source episodes (each capped
//! configuration ran at least one episode); the score's standard error, when given, finite and
//! ≥ 0. [`NodeResult::check_score_seeds`] adds the rule of the run's K (design.md §5.1): a standard
//! error exactly when K ≥ 2.
//!
//! `score_stderr` (design.md §5.1.2: the sample standard deviation of the K scorings' scores over
//! √K) is present only when K ≥ 2; absent, it is left out of every serialised form, so a K = 1
//! result is what it was before the field existed.

use serde::{Deserialize, Serialize};

/// The largest step or episode count a node evaluation may report: 2^53, the largest integer up
/// to which every integer is exact in an f64 (JSON readers parse numbers as f64).
pub const MAX_COUNT: u64 = 1 << 53;

/// The largest |score| a node evaluation may report: 2^53 (a score is a mean of summed returns;
/// no shipped domain comes near it).
pub const MAX_ABS_SCORE: f64 = MAX_COUNT as f64;

/// A result outside the bounds of the module header: the field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct InvalidResult {
    /// The field.
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

/// The unit budgets and costs are counted in (design.md §1: steps by default; episodes allowed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum BudgetUnit {
    /// Environment steps (the default: independent of the machine).
    #[default]
    Steps,
    /// Episodes (what the dissertation's Block Dude numbers add up in).
    Episodes,
}

impl BudgetUnit {
    /// The name used in flags and files.
    pub fn name(self) -> &'static str {
        match self {
            BudgetUnit::Steps => "steps",
            BudgetUnit::Episodes => "episodes",
        }
    }
}

/// The numbers of one node evaluation (everything but the policy). The default is all zeros: a
/// node that scored 0 and cost nothing (tests and simulated searches start from it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct NodeResult {
    /// The node score (design.md §3.2): with K ≥ 2 scorings the mean of their scores (§5.1.2).
    pub score: f64,
    /// The standard error of `score` with K ≥ 2 scorings (their scores' sample standard deviation
    /// over √K, design.md §5.1.2); `None` for K = 1, and then left out of files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score_stderr: Option<f64>,
    /// PolicyChange heuristic value.
    pub policy_change: f64,
    /// Steps training on the appended task.
    pub source_steps: u64,
    /// Episodes training on the appended task.
    pub source_episodes: u64,
    /// Steps scoring on the target training set.
    pub target_steps: u64,
    /// Episodes scoring on the target training set.
    pub target_episodes: u64,
    /// Configurations whose training hit the episode cap.
    pub capped_configurations: u32,
}

/// A sum of costs that does not fit in u64 (only possible for results that were not validated, or
/// for the sum of very many nodes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a cost sum overflows: {left} + {right} {unit} does not fit in 64 bits", unit = .unit.name())]
pub struct CostOverflow {
    /// The sum so far.
    pub left: u64,
    /// What was added to it.
    pub right: u64,
    /// The unit.
    pub unit: BudgetUnit,
}

impl BudgetUnit {
    /// `left + right`, or the typed error instead of wrapping.
    pub fn add(self, left: u64, right: u64) -> Result<u64, CostOverflow> {
        left.checked_add(right).ok_or(CostOverflow {
            left,
            right,
            unit: self,
        })
    }
}

impl NodeResult {
    /// The field names in declaration order, but the optional [`NodeResult::score_stderr`]
    /// ([`NodeResult::SCORE_STDERR`], which follows `score` where it is written): the names in
    /// results files (JSON and CSV), on the wire and in [`InvalidResult`].
    pub const FIELDS: [&'static str; 7] = [
        "score",
        "policy_change",
        "source_steps",
        "source_episodes",
        "target_steps",
        "target_episodes",
        "capped_configurations",
    ];

    /// The name of [`NodeResult::score_stderr`] in files, on the wire and in [`InvalidResult`].
    pub const SCORE_STDERR: &'static str = "score_stderr";

    /// The node's cost κ in `unit` (checked: a result with counts beyond the validated bounds
    /// could overflow).
    pub fn cost(&self, unit: BudgetUnit) -> Result<u64, CostOverflow> {
        match unit {
            BudgetUnit::Steps => unit.add(self.source_steps, self.target_steps),
            BudgetUnit::Episodes => unit.add(self.source_episodes, self.target_episodes),
        }
    }

    /// κ in steps: source plus target steps (unchecked: for validated results).
    pub fn step_cost(&self) -> u64 {
        self.source_steps + self.target_steps
    }

    /// κ in episodes (unchecked: for validated results).
    pub fn episode_cost(&self) -> u64 {
        self.source_episodes + self.target_episodes
    }

    /// Checks the bounds of the module header: an error names the first field out of them.
    pub fn validate(&self) -> Result<(), InvalidResult> {
        let invalid = |field: &'static str, reason: String| Err(InvalidResult { field, reason });
        if !self.score.is_finite() {
            return invalid("score", format!("{} is not a finite number", self.score));
        }
        if self.score.abs() > MAX_ABS_SCORE {
            return invalid("score", format!("|{}| exceeds the bound 2^53", self.score));
        }
        if let Some(stderr) = self.score_stderr {
            if !stderr.is_finite() || stderr < 0.0 {
                return invalid(
                    Self::SCORE_STDERR,
                    format!("{stderr} is not a finite number >= 0"),
                );
            }
        }
        if !(0.0..=1.0).contains(&self.policy_change) {
            return invalid(
                "policy_change",
                format!("{} is not a fraction in [0, 1]", self.policy_change),
            );
        }
        for (field, value) in [
            ("source_steps", self.source_steps),
            ("source_episodes", self.source_episodes),
            ("target_steps", self.target_steps),
            ("target_episodes", self.target_episodes),
        ] {
            if value > MAX_COUNT {
                return invalid(field, format!("{value} exceeds the bound 2^53"));
            }
        }
        if u64::from(self.capped_configurations) > self.source_episodes {
            return invalid(
                "capped_configurations",
                format!(
                    "{} configurations hit the episode cap in only {} source episodes",
                    self.capped_configurations, self.source_episodes
                ),
            );
        }
        Ok(())
    }

    /// Checks that the result is one of a run scoring each node `score_seeds` times (design.md
    /// §5.1): a standard error is given exactly when K ≥ 2. (Its numbers are checked by
    /// [`NodeResult::validate`].)
    pub fn check_score_seeds(&self, score_seeds: u64) -> Result<(), InvalidResult> {
        match (self.score_stderr.is_some(), score_seeds >= 2) {
            (true, true) | (false, false) => Ok(()),
            (false, true) => Err(InvalidResult {
                field: Self::SCORE_STDERR,
                reason: format!(
                    "absent, but the run scores every node {score_seeds} times (score_seeds), so a result must give the standard error of its mean score"
                ),
            }),
            (true, false) => Err(InvalidResult {
                field: Self::SCORE_STDERR,
                reason: "given, but the run scores every node once (score_seeds = 1): a result must leave it out".into(),
            }),
        }
    }
}

/// An evaluated node as the coordinator keeps it: its numbers and its child policy's bytes (the
/// codec's encoding, shared without copying), in the policy cache and on their way to it.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeRecord {
    /// The numbers.
    pub result: NodeResult,
    /// The child policy, encoded by [`crate::agent::codec`].
    pub policy: std::sync::Arc<Vec<u8>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result() -> NodeResult {
        crate::testing::sample_result(-12.5)
    }

    #[test]
    fn the_field_names_are_the_serialised_keys_in_order() {
        let value = serde_json::to_value(result()).unwrap();
        let keys: Vec<&str> = value
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut sorted = NodeResult::FIELDS.to_vec();
        sorted.sort_unstable();
        assert_eq!(keys, sorted, "serde_json's map is sorted by key");
        let text = serde_json::to_string(&result()).unwrap();
        let positions: Vec<usize> = NodeResult::FIELDS
            .iter()
            .map(|field| text.find(&format!("\"{field}\":")).unwrap())
            .collect();
        assert!(positions.windows(2).all(|pair| pair[0] < pair[1]), "{text}");
    }

    #[test]
    fn costs_are_checked_sums() {
        assert_eq!(result().cost(BudgetUnit::Steps), Ok(40));
        assert_eq!(result().cost(BudgetUnit::Episodes), Ok(6));
        let huge = NodeResult {
            source_steps: u64::MAX,
            ..result()
        };
        let error = huge.cost(BudgetUnit::Steps).unwrap_err();
        assert_eq!((error.left, error.right), (u64::MAX, 30));
        assert!(error.to_string().contains("steps"), "{error}");
    }

    #[test]
    fn invalid_numbers_are_refused_naming_the_field() {
        assert_eq!(result().validate(), Ok(()));
        let cases = [
            (
                NodeResult {
                    score: f64::NAN,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    score: f64::INFINITY,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    score: -1e300,
                    ..result()
                },
                "score",
            ),
            (
                NodeResult {
                    policy_change: 1.5,
                    ..result()
                },
                "policy_change",
            ),
            (
                NodeResult {
                    policy_change: f64::NAN,
                    ..result()
                },
                "policy_change",
            ),
            (
                NodeResult {
                    target_steps: (1 << 53) + 1,
                    ..result()
                },
                "target_steps",
            ),
            (
                NodeResult {
                    source_episodes: u64::MAX,
                    ..result()
                },
                "source_episodes",
            ),
            (
                NodeResult {
                    capped_configurations: 3,
                    ..result()
                },
                "capped_configurations",
            ),
            (
                NodeResult {
                    score_stderr: Some(f64::NAN),
                    ..result()
                },
                "score_stderr",
            ),
            (
                NodeResult {
                    score_stderr: Some(-0.5),
                    ..result()
                },
                "score_stderr",
            ),
            (
                NodeResult {
                    score_stderr: Some(f64::INFINITY),
                    ..result()
                },
                "score_stderr",
            ),
        ];
        for (result, field) in cases {
            let error = result.validate().unwrap_err();
            assert_eq!(error.field, field, "{result:?}: {error}");
        }
    }

    #[test]
    fn the_standard_error_is_written_only_when_given_and_follows_the_score() {
        let once = serde_json::to_string(&result()).unwrap();
        assert!(!once.contains("score_stderr"), "{once}");
        let read: NodeResult = serde_json::from_str(&once).unwrap();
        assert_eq!(read, result());
        let repeated = NodeResult {
            score_stderr: Some(0.75),
            ..result()
        };
        let text = serde_json::to_string(&repeated).unwrap();
        assert!(
            text.starts_with(r#"{"score":-12.5,"score_stderr":0.75,"policy_change":"#),
            "{text}"
        );
        assert_eq!(serde_json::from_str::<NodeResult>(&text).unwrap(), repeated);
        assert_eq!(repeated.validate(), Ok(()));
        assert_eq!(
            NodeResult {
                score_stderr: Some(0.0),
                ..result()
            }
            .validate(),
            Ok(())
        );
    }

    #[test]
    fn the_standard_error_must_match_the_runs_score_seeds() {
        let repeated = NodeResult {
            score_stderr: Some(0.75),
            ..result()
        };
        assert_eq!(result().check_score_seeds(1), Ok(()));
        assert_eq!(repeated.check_score_seeds(2), Ok(()));
        let missing = result().check_score_seeds(3).unwrap_err();
        assert_eq!(missing.field, "score_stderr");
        assert!(missing.reason.contains("3 times"), "{missing}");
        let extra = repeated.check_score_seeds(1).unwrap_err();
        assert_eq!(extra.field, "score_stderr");
        assert!(extra.reason.contains("score_seeds = 1"), "{extra}");
    }
}
