//! Budget-aware selection rules compared in the chapter-6 study (`cursus experiment --rules`,
//! issue 22 item 4; design.md §5.2 and §8).
//!
//! A rule is a variant of the dissertation's generator, SourceTaskUtilityLazyDFS, that chooses its
//! answer at the fixed budget δ by verification at the end of the run (design.md §5.2) instead of
//! by the single noisy search score of each node:
//! - [`SelectionRule::Verified`] (`verified`): §5.2 as `cursus run --verify-top 3` applies it: the
//!   search replayed from the seed's tree with δ − ⌈F·δ⌉ (F = 0.2), candidates = the top N = 3 by
//!   search score and the root, up to R = 4 rounds on the shared round seeds, each round §3 step 2
//!   on the candidate's child policy, charged as §5.2.4; the answer is the highest verified mean.
//!   It is [`cursus_coordinator::verification::verify`] itself, so the answer is exactly what
//!   `cursus run --verify-top 3` returns for that seed, budget and domain.
//! - [`SelectionRule::VerifiedTestHorizon`] (`verified-test-horizon`): the same, but each round
//!   scores with the test horizon (`target_episodes = test_episodes`) on the target *training*
//!   tasks (never the test tasks), charged at its real cost (§5.2.4 keeps a round only if its
//!   actual cost fits): exactly `cursus run --verify-top 3 --verify-horizon test` (§5.2.7). In
//!   Block Dude the training and the test target are the same map scored with 400 and 1 400
//!   episodes; in KeyCorridor 5 000 and 15 000.
//!
//! - [`SelectionRule::VerifiedFreshTargets`] (`verified-fresh-targets`): the same as `verified`,
//!   but each round scores on fresh configurations of the target class instead of the file's
//!   target training ones (KeyCorridor: as many fresh layouts as the file's training ones, none of
//!   them a layout of the file, drawn from `mix_seed(seed, FRESH_TARGETS_SALT)`;
//!   [`Tasks::with_fresh_target_training`](cursus_common::domain::Tasks::with_fresh_target_training)),
//!   with the search's horizon E. It aims at the train/test mismatch — the search scores on 5
//!   layouts, the test on 15 others — without touching a test layout. Experiment-only: domains
//!   whose target is one configuration (Block Dude) refuse it.
//!
//! Each rule's answer joins the §8 verified candidates (role = the rule's name), so it gets a
//! verified test score from the same K fresh test seeds as every compared generator's answer;
//! [`super::rule_comparison`] then compares it with SourceTaskUtilityLazyDFS's. With no rule (the
//! default) nothing here runs.

use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use cursus_common::curriculum::{Curriculum, TaskIndex};
use cursus_common::node_result::BudgetUnit;
use cursus_common::rng::mix_seed;
use cursus_common::task_set::TaskSet;
use cursus_coordinator::driver::{run_search, SearchContext, SpeculationPolicy};
use cursus_coordinator::evaluator::Evaluator;
use cursus_coordinator::local_evaluator::LocalEvaluator;
use cursus_coordinator::verification::{verify, Horizon, Verification, VerificationSettings};
use cursus_search::Generator;
use cursus_search::SearchSpec;
use serde::Serialize;

use super::error::ExperimentError;

/// The generator every rule is a variant of, and the one it is compared with.
pub const BASE_GENERATOR: &str = "SourceTaskUtilityLazyDFS";
/// N: the leaders verified (`--verify-top 3`).
pub const RULE_TOP: usize = 3;
/// Mixed into the run seed to draw `verified-fresh-targets`' fresh target configurations
/// ("freshtgt").
pub const FRESH_TARGETS_SALT: u64 = 0x6672_6573_6874_6774;

/// A selection rule (see the module header).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SelectionRule {
    /// §5.2 with N = 3, F = 0.2, R = 4 on the search's own scoring.
    Verified,
    /// The same, each round scored with the test horizon on the target training tasks.
    VerifiedTestHorizon,
    /// The same as `Verified`, each round scored on fresh configurations of the target class.
    VerifiedFreshTargets,
}

impl SelectionRule {
    /// Every rule, in report order.
    pub const ALL: [SelectionRule; 3] = [
        SelectionRule::Verified,
        SelectionRule::VerifiedTestHorizon,
        SelectionRule::VerifiedFreshTargets,
    ];

    /// The `--rules` name.
    pub fn name(&self) -> &'static str {
        match self {
            SelectionRule::Verified => "verified",
            SelectionRule::VerifiedTestHorizon => "verified-test-horizon",
            SelectionRule::VerifiedFreshTargets => "verified-fresh-targets",
        }
    }

    /// Its series name in the verified tables: `rule:<name>`, never a generator's name.
    pub fn series(&self) -> String {
        format!("rule:{}", self.name())
    }

    /// §5.2's settings: N = 3, the default share F and rounds R, and the rule's horizon
    /// (§5.2.7): the search's, or the test horizon.
    pub fn verification_settings(&self) -> VerificationSettings {
        VerificationSettings {
            top: RULE_TOP,
            horizon: match self {
                SelectionRule::Verified | SelectionRule::VerifiedFreshTargets => Horizon::Search,
                SelectionRule::VerifiedTestHorizon => Horizon::Test,
            },
            ..VerificationSettings::OFF
        }
    }
}

impl fmt::Display for SelectionRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SelectionRule {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        SelectionRule::ALL
            .into_iter()
            .find(|rule| rule.name() == text)
            .ok_or_else(|| {
                format!("unknown rule `{text}` (known: verified, verified-test-horizon, verified-fresh-targets)")
            })
    }
}

/// Parses `--rules`: comma-separated names, without duplicates, in the order given; `none` or
/// an empty text = no rule.
pub fn parse_rules(text: &str) -> Result<Vec<SelectionRule>, String> {
    let mut rules = Vec::new();
    for part in text
        .split(',')
        .map(str::trim)
        .filter(|part| !part.is_empty())
    {
        if part == "none" {
            continue;
        }
        let rule: SelectionRule = part.parse()?;
        if !rules.contains(&rule) {
            rules.push(rule);
        }
    }
    Ok(rules)
}

/// One rule's answer on one seed at the fixed budget.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuleAnswer {
    /// The rule's name.
    pub rule: String,
    /// The answer.
    pub curriculum: Vec<TaskIndex>,
    /// What the search spent (≤ δ − ⌈F·δ⌉).
    pub search_spent: u64,
    /// What the kept verification rounds spent.
    pub verification_spent: u64,
    /// Rounds kept.
    pub rounds_kept: usize,
    /// Candidates verified.
    pub candidates: usize,
    /// The answer's verified mean (its rounds' scores; `None` without a kept round).
    pub verified_mean: Option<f64>,
}

/// Runs `rule` on one seed: SourceTaskUtilityLazyDFS replayed against the seed's warm tree with
/// the search budget of §5.2.1, then [`verify`] with the rule's settings, on the context's
/// evaluator. `None` when nothing fits the budget.
pub async fn rule_answer<E: Evaluator>(
    context: &SearchContext<'_, E>,
    rule: SelectionRule,
    spec: RuleSpec,
) -> Result<Option<RuleAnswer>, ExperimentError> {
    let generator: Generator = BASE_GENERATOR.parse().expect("a known generator");
    let settings = rule.verification_settings();
    let whole = SearchSpec {
        generator,
        max_length: spec.max_length,
        budget: Some(spec.budget),
        unit: spec.unit,
        run_seed: spec.seed,
    };
    let search_only = SearchSpec {
        budget: settings.search_budget(whole.budget),
        ..whole
    };
    let outcome = run_search(context, &search_only, SpeculationPolicy::OFF, |_| {})
        .await?
        .outcome;
    if outcome.trained > 0 {
        return Err(ExperimentError::ReplayTrained {
            seed: spec.seed,
            generator: rule.series(),
            trained: outcome.trained,
        });
    }
    let failed = |source| ExperimentError::Rule {
        seed: spec.seed,
        rule: rule.name(),
        source,
    };
    let verification: Verification = match rule {
        SelectionRule::VerifiedFreshTargets => {
            // The candidates' policies are looked up under the run's own task set (its
            // namespace); only the evaluator scores on the fresh target configurations.
            let fresh = context
                .task_set
                .tasks
                .with_fresh_target_training(mix_seed(spec.seed, FRESH_TARGETS_SALT))
                .expect("the configuration refused domains without fresh target configurations");
            let fresh_set = TaskSet {
                tasks: fresh,
                ..context.task_set.clone()
            };
            let evaluator =
                LocalEvaluator::new(Arc::new(fresh_set), context.settings.clone(), spec.workers);
            let fresh_context = SearchContext {
                evaluator: &evaluator,
                task_set: context.task_set,
                settings: context.settings,
                cache: context.cache,
                run_id: context.run_id,
            };
            verify(&fresh_context, settings, &whole, &outcome, |_| {})
                .await
                .map_err(failed)?
        }
        _ => verify(context, settings, &whole, &outcome, |_| {})
            .await
            .map_err(failed)?,
    };
    Ok(verification.answer().map(|answer| RuleAnswer {
        rule: rule.name().to_string(),
        curriculum: answer.candidate.node.tasks().to_vec(),
        search_spent: outcome.spent(),
        verification_spent: verification.spent,
        rounds_kept: verification.rounds_kept,
        candidates: verification.candidates.len(),
        verified_mean: answer.estimate.map(|estimate| estimate.mean),
    }))
}

/// What [`rule_answer`] needs besides the context.
#[derive(Debug, Clone, Copy)]
pub struct RuleSpec {
    /// The run seed.
    pub seed: u64,
    /// L.
    pub max_length: usize,
    /// The budget unit.
    pub unit: BudgetUnit,
    /// δ, the fixed budget.
    pub budget: u64,
    /// Threads that score `verified-fresh-targets`' rounds.
    pub workers: usize,
}

impl RuleAnswer {
    /// The answer as a curriculum.
    pub fn node(&self) -> Curriculum {
        Curriculum::from_tasks(self.curriculum.clone()).expect("an answer of the tree")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_parse_without_duplicates_and_unknown_names_fail() {
        assert_eq!(
            parse_rules("verified,verified-test-horizon,verified").unwrap(),
            vec![SelectionRule::Verified, SelectionRule::VerifiedTestHorizon]
        );
        assert!(parse_rules("none").unwrap().is_empty());
        assert!(parse_rules("racing").unwrap_err().contains("unknown rule"));
    }

    #[test]
    fn each_rule_is_verify_top_3_at_its_horizon() {
        let verified = SelectionRule::Verified.verification_settings();
        let horizon = SelectionRule::VerifiedTestHorizon.verification_settings();
        assert_eq!(
            verified,
            VerificationSettings {
                top: 3,
                ..VerificationSettings::OFF
            }
        );
        assert_eq!(
            horizon,
            VerificationSettings {
                horizon: Horizon::Test,
                ..verified
            }
        );
    }
}
