//! External domains: the user's own environment and learner, evaluated by the user's workers (for
//! instance the Python SDK in `python/`), never in process. The task file ([`task_file`],
//! `docs/external-tasks.md`) names the tasks and the domain — its name and version — that the
//! workers declare when they register; the coordinator gives the run's jobs only to workers that
//! declare it, at that version. Cursus runs the same search, budget, commit order, cache and
//! results file as for its built-in domains; the policies are opaque bytes (the envelope of
//! `docs/policy-format.md`, kind 3), checked by digest and size and reused by prefix.
//!
//! The root's parent policy is the opaque envelope with an empty payload: it stands for "the
//! worker's initial policy".

pub mod task_file;

use std::sync::Arc;

use self::task_file::{opens_as_external_file, parse_external_file, ExternalTaskSet};
use super::policy_check::ChildPolicyError;
use super::{
    pick, Domain, DomainFacts, ParsedTasks, ServedDomain, TaskEvaluation, TaskFile, Tasks,
};
use crate::agent::codec::{Policy, PolicyKind};
use crate::curriculum::Curriculum;
use crate::evaluation::{EvaluationError, NodeEvaluation, TestOutcome};
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The example external task file shipped with Cursus (the FrozenLake example's tasks).
pub const SHIPPED_EXTERNAL_TASKS: &str = include_str!("../../../tasks/external-example.toml");

/// The external domain. Its task file names the user's own domain, which may not be a built-in
/// one: `is_built_in` answers that for a name (the registry above gives it, so that no domain
/// looks the registry up from below).
#[derive(Debug, Clone, Copy)]
pub struct ExternalDomain {
    /// Whether `name` is a built-in domain's.
    pub is_built_in: fn(&str) -> bool,
}

impl Domain for ExternalDomain {
    /// No environments of Cursus's; the default settings are generic protocol numbers the
    /// workers receive (their hooks decide what to do with them): 100 scoring episodes per target
    /// training task, 100 test episodes, 100 steps per episode, and a convergence rule for
    /// returns in about 0..1 (window 20, tolerance 0.05, patience 3, at most 2000 episodes per
    /// task).
    fn facts(&self) -> DomainFacts {
        DomainFacts {
            name: "external",
            action_count: 0,
            default_budget: 100_000,
            default_settings: EvaluationSettings {
                target_episodes: 100,
                test_episodes: 100,
                episode_step_cap: 100,
                convergence: ConvergenceSettings {
                    window: 20,
                    tolerance: 0.05,
                    patience: 3,
                    max_episodes: 2000,
                },
                agent: AgentSettings::None,
                score_seeds: 1,
            },
            shipped_tasks: SHIPPED_EXTERNAL_TASKS,
            task_file_opening: "the line `format = \"cursus-external-tasks\"`",
            recognises: opens_as_external_file,
        }
    }

    fn evaluated_in_process(&self) -> bool {
        false
    }

    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError> {
        let set = parse_external_file(file.text, file.path, self.is_built_in)?;
        Ok(ParsedTasks::new(
            set.sources.clone(),
            set.target_training.join(","),
            set,
        ))
    }

    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        _budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        let set = parse_external_file(file.text, file.path, self.is_built_in)?;
        let task = |name: &String, role: String| CheckedTask {
            name: name.clone(),
            role,
            size: "-".into(),
            solution: None,
        };
        let sources = set
            .sources
            .iter()
            .enumerate()
            .map(|(index, name)| task(name, format!("source {index}")));
        let training = set
            .target_training
            .iter()
            .map(|name| task(name, "target training".into()));
        let test = set
            .target_test
            .iter()
            .map(|name| task(name, "target test".into()));
        Ok(sources.chain(training).chain(test).collect())
    }
}

impl Tasks for ExternalTaskSet {
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks> {
        Arc::new(ExternalTaskSet {
            sources: pick(&self.sources, indices),
            ..self.clone()
        })
    }

    fn fresh_policy(&self) -> Policy {
        Policy::opaque(Vec::new())
    }

    /// Any opaque policy: its payload is the user's workers' own format, so only the envelope is
    /// Cursus's to check.
    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError> {
        policy.payload_for("external", PolicyKind::OPAQUE)?;
        Ok(())
    }

    fn served_domain(&self) -> Option<ServedDomain> {
        Some(ServedDomain {
            name: self.domain.clone(),
            version: self.domain_version,
        })
    }
}

impl TaskEvaluation for ExternalTaskSet {
    fn evaluate(
        &self,
        _settings: &EvaluationSettings,
        _node: &Curriculum,
        _parent: &Policy,
        _seed: u64,
    ) -> Result<NodeEvaluation, EvaluationError> {
        Err(EvaluationError::External {
            domain: self.domain.clone(),
        })
    }

    fn test(
        &self,
        _settings: &EvaluationSettings,
        _policy: &Policy,
        _seed: u64,
    ) -> Result<TestOutcome, EvaluationError> {
        Err(EvaluationError::External {
            domain: self.domain.clone(),
        })
    }
}
