//! Domains: each one a folder holding its environment, its task-file format, its learner and its
//! defaults, seen by the rest of Cursus only through the [`Domain`] and [`Tasks`] traits and found
//! through one registry above them, [`DomainKind`](crate::registry::DomainKind).
//!
//! - [`blockdude`]: Block Dude with BURLAP 3 dynamics and SARSA(λ) over tile coding (design.md §9.1).
//! - [`keycorridor`]: the dissertation's KeyCorridor variant of MiniGrid with tabular Q-learning
//!   (design.md §9.2).
//! - [`synthetic`]: scores from a formula or a table, no RL (design.md §9.3).
//! - [`chain`]: a walk along a line, the smallest learning domain and the worked example of
//!   `docs/adding-a-domain.md`.
//! - [`external`]: the user's own domain, named by its task file and evaluated only by workers
//!   that declare it (`docs/external-tasks.md`, the Python SDK in `python/`).
//!
//! The node evaluation protocol of design.md §3 is written once, in [`crate::evaluation`], against
//! the [`Learner`](crate::evaluation::Learner) trait each learning domain implements; a learning
//! domain's tasks say which configurations to train and score on ([`learning::LearningTasks`])
//! and get their [`TaskEvaluation`] from that; a task set of sources and one target, each task
//! one configuration, gets both from [`sources_and_target`]. A domain states its fixed facts
//! once, as one [`DomainFacts`] value. Adding a
//! domain is one new folder and one line in the registry ([`crate::registry`]);
//! `docs/adding-a-domain.md` walks through it, and [`conformance`]'s test runs every registered
//! domain through the same checks.

pub mod blockdude;
pub mod chain;
pub mod conformance;
pub mod external;
pub mod keycorridor;
pub mod learning;
pub mod policy_check;
#[cfg(test)]
mod policy_payloads;
pub mod sources_and_target;
pub mod synthetic;

use std::any::Any;
use std::fmt::Debug;
use std::path::Path;
use std::sync::Arc;

use crate::agent::codec::Policy;
use crate::curriculum::{Curriculum, TaskIndex};
use crate::evaluation::{EvaluationError, NodeEvaluation, TestOutcome};
use crate::settings::{AgentKind, DomainFit, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;
use policy_check::ChildPolicyError;

/// A domain's fixed facts: what every domain states once, as one value, and the [`Domain`]
/// trait's provided methods read.
#[derive(Debug, Clone)]
pub struct DomainFacts {
    /// The name used on the command line, in files, in digests and on the wire (never changes:
    /// it is part of every cache namespace).
    pub name: &'static str,
    /// How many discrete actions its environments have: 0 for a domain without environments. The
    /// conformance test checks every environment of the shipped tasks against it.
    pub action_count: usize,
    /// The default budget of a run, in steps: about a minute on two cores.
    pub default_budget: u64,
    /// Its documented default evaluation settings (design.md §3, §9).
    pub default_settings: EvaluationSettings,
    /// The text of the task file shipped with Cursus.
    pub shipped_tasks: &'static str,
    /// What its task files' opening statement is, in words, for the error of a file that no
    /// domain recognises (e.g. "a `sources` line").
    pub task_file_opening: &'static str,
    /// True if a text opens like its task-file format (its first statement is the format's); the
    /// formats' openings differ, so at most one domain recognises a file.
    pub recognises: fn(&str) -> bool,
}

/// A task file: its text, and the path it was read from, by which errors are located (with line
/// and column).
#[derive(Debug, Clone, Copy)]
pub struct TaskFile<'a> {
    /// The file's content.
    pub text: &'a str,
    /// Where it was read from.
    pub path: &'a Path,
}

/// What a domain's settings must fit ([`EvaluationSettings::validate`]).
impl From<&dyn Domain> for DomainFit {
    fn from(domain: &dyn Domain) -> Self {
        DomainFit {
            name: domain.name(),
            agent: domain.agent_kind(),
            repeats_scoring: domain.repeats_scoring(),
            defaults: domain.default_settings(),
        }
    }
}

/// What a domain provides: its facts (name, actions, defaults, shipped task file), how it is
/// evaluated, and its task files.
pub trait Domain: Sync {
    /// Its fixed facts, which the provided methods below read.
    fn facts(&self) -> DomainFacts;

    /// The name used on the command line, in files, in digests and on the wire
    /// ([`DomainFacts::name`]).
    fn name(&self) -> &'static str {
        self.facts().name
    }

    /// The version of the domain's behaviour (environment, task format, learner): a worker
    /// serving another version would give other results for the same node, so the coordinator
    /// refuses it. Raise it with any change that changes a result.
    fn version(&self) -> u32 {
        1
    }

    /// How many discrete actions its environments have ([`DomainFacts::action_count`]).
    fn action_count(&self) -> usize {
        self.facts().action_count
    }

    /// The default budget of a run, in steps ([`DomainFacts::default_budget`]).
    fn default_budget(&self) -> u64 {
        self.facts().default_budget
    }

    /// The agent its learner is: the `agent.kind` its settings must name (the kind of its default
    /// settings' agent).
    fn agent_kind(&self) -> AgentKind {
        self.default_settings().agent.kind()
    }

    /// Its documented default evaluation settings ([`DomainFacts::default_settings`]).
    fn default_settings(&self) -> EvaluationSettings {
        self.facts().default_settings
    }

    /// The text of the task file shipped with Cursus ([`DomainFacts::shipped_tasks`]).
    fn shipped_tasks(&self) -> &'static str {
        self.facts().shipped_tasks
    }

    /// What its task files' opening statement is, in words
    /// ([`DomainFacts::task_file_opening`]).
    fn task_file_opening(&self) -> &'static str {
        self.facts().task_file_opening
    }

    /// False for a domain whose score is not a measurement to repeat (the synthetic domain: a
    /// row or formula of its task file): it refuses `score_seeds` ≥ 2 (design.md §5.1.5).
    fn repeats_scoring(&self) -> bool {
        true
    }

    /// False for a domain that only workers which declare it can evaluate (an external domain):
    /// `cursus run` refuses it and a coordinator waits for such workers. Such a domain's task
    /// file must be given (its shipped file is an example).
    fn evaluated_in_process(&self) -> bool {
        true
    }

    /// True if `text` opens like this domain's task-file format ([`DomainFacts::recognises`]).
    fn recognises(&self, text: &str) -> bool {
        (self.facts().recognises)(text)
    }

    /// Parses a task file.
    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError>;

    /// `cursus tasks check`: every task of the file, each solved by breadth-first search within
    /// `budget` ([`FileBudget::solve`]) where the domain has an environment.
    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors>;
}

/// A parsed task file: the names the search uses and the domain's own tasks.
#[derive(Debug, Clone)]
pub struct ParsedTasks {
    /// Source task names in index order.
    pub source_names: Vec<String>,
    /// The target class's name.
    pub target_name: String,
    /// The domain's tasks.
    pub tasks: Arc<dyn Tasks>,
}

impl ParsedTasks {
    /// The source names in index order, the target's name and the domain's tasks.
    pub fn new(
        source_names: Vec<String>,
        target_name: impl Into<String>,
        tasks: impl Tasks + 'static,
    ) -> Self {
        ParsedTasks {
            source_names,
            target_name: target_name.into(),
            tasks: Arc::new(tasks),
        }
    }
}

/// How a domain's parsed tasks evaluate a node and test a policy. A learning domain gets it from
/// [`LearningTasks`](learning::LearningTasks); a domain without a learner writes its own.
pub trait TaskEvaluation {
    /// Evaluates `node` (design.md §3) from `parent` with node seed `seed`. The caller has
    /// checked the settings against the domain and the node's tasks against the source count.
    fn evaluate(
        &self,
        settings: &EvaluationSettings,
        node: &Curriculum,
        parent: &Policy,
        seed: u64,
    ) -> Result<NodeEvaluation, EvaluationError>;

    /// The test phase (design.md §8) of `policy` on the target test tasks.
    fn test(
        &self,
        settings: &EvaluationSettings,
        policy: &Policy,
        seed: u64,
    ) -> Result<TestOutcome, EvaluationError>;
}

/// A domain's parsed tasks: what node evaluation and the test phase run on.
pub trait Tasks: TaskEvaluation + Debug + Send + Sync + AsAny {
    /// The tasks with only the sources at `indices`, in that order (they become 0..).
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks>;

    /// How many configurations source `task` has (design.md §3 trains on each in turn): one, by
    /// default.
    fn configuration_count(&self, _task: TaskIndex) -> u64 {
        1
    }

    /// The freshly initialised agent (the root's parent policy).
    fn fresh_policy(&self) -> Policy;

    /// These tasks with the target *training* configurations replaced by fresh ones drawn from
    /// `seed`: as many as the file's target training tasks (so a score costs about what the
    /// search's does), none of them a configuration of the file (no source, training or test
    /// one), for a score on other configurations of the target class than the ones the search
    /// selected on, without touching the test ones (design.md §8, `verified-fresh-targets`). `None`, by default, for a domain whose target is one fixed
    /// configuration (Block Dude's map) or that has no environments.
    fn with_fresh_target_training(&self, _seed: u64) -> Option<Arc<dyn Tasks>> {
        None
    }

    /// Whether `policy` is one these tasks' learner could have produced as a child policy: its
    /// kind, and its table's shape and size. Every policy from outside the evaluation (a worker's
    /// result, a cache entry) passes it, after decoding, through
    /// [`policy_check::check_child_policy`]; a refused one is never stored or trained on.
    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError>;

    /// The domain workers must declare to be given these tasks' jobs, when it is not the
    /// registered domain itself at its [`Domain::version`] (an external task file names its own).
    fn served_domain(&self) -> Option<ServedDomain> {
        None
    }

    /// Runs [`crate::env::conformance::check`] on an environment of every task (panicking with
    /// the property that failed) and returns the action count of each environment checked; none,
    /// by default, for a domain without environments.
    fn check_environments(&self) -> Vec<usize> {
        Vec::new()
    }
}

/// A domain as workers declare it when they register (design.md §10): a name and the version of
/// its behaviour.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ServedDomain {
    /// The name on the wire and in digests.
    pub name: String,
    /// The version of its behaviour.
    pub version: u32,
}

/// The concrete type behind a `dyn Tasks`, for a domain's own code (the lab's domain-specific
/// measurements; [`crate::task_set::TaskSet::tasks_as`]). Every type has it.
pub trait AsAny {
    /// `self` as `Any`.
    fn as_any(&self) -> &dyn Any;
}

impl<T: Any> AsAny for T {
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The items at `indices`, in that order (for [`Tasks::restricted_to`]).
pub fn pick<T: Clone>(items: &[T], indices: &[usize]) -> Vec<T> {
    indices.iter().map(|&index| items[index].clone()).collect()
}
