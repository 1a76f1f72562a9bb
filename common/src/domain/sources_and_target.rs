//! The task set of a learning domain whose every task is one configuration of its learner: source
//! tasks in index order and one target task, which is both the target training and the target
//! test set (Block Dude's maps, the chain's lines). The domain says what one of its tasks is
//! ([`OneConfiguration`]: its name, its learner's configuration, its environment's check) and
//! [`SourcesAndTarget`] of it gets [`LearningTasks`] and [`Tasks`] from here.

use std::fmt::Debug;
use std::sync::Arc;

use super::learning::{ConfigurationOf, LearningTasks};
use super::policy_check::ChildPolicyError;
use super::{pick, ParsedTasks, Tasks};
use crate::agent::codec::Policy;
use crate::curriculum::TaskIndex;
use crate::evaluation::Learner;
use crate::settings::EvaluationSettings;

/// Source tasks in index order and the target task.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourcesAndTarget<T> {
    /// Source tasks in index order.
    pub sources: Vec<T>,
    /// The target task.
    pub target: T,
}

/// A task that is one configuration of its domain's learner.
pub trait OneConfiguration: Clone + Debug + Send + Sync + 'static {
    /// The domain's learner.
    type Learner: Learner;

    /// The task's name in its file.
    fn name(&self) -> &str;

    /// The task as its learner's configuration, with the settings' step cap.
    fn configuration(&self, settings: &EvaluationSettings) -> <Self::Learner as Learner>::Config;

    /// The freshly initialised agent (the root's parent policy).
    fn fresh_policy() -> Policy;

    /// [`Tasks::check_policy`] for a set of these tasks.
    fn check_policy(set: &SourcesAndTarget<Self>, policy: &Policy) -> Result<(), ChildPolicyError>;

    /// Runs [`crate::env::conformance::check`] on the task's environment (panicking with the
    /// property that failed) and returns its action count.
    fn check_environment(&self) -> usize;
}

impl<T: OneConfiguration> SourcesAndTarget<T> {
    /// Every task: the sources in index order, then the target.
    pub fn tasks(&self) -> impl Iterator<Item = &T> {
        self.sources.iter().chain([&self.target])
    }

    /// The set as [`Domain::parse_tasks`](super::Domain::parse_tasks) returns it.
    pub fn into_parsed(self) -> ParsedTasks {
        let source_names = self.sources.iter().map(|task| task.name().into()).collect();
        ParsedTasks::new(source_names, self.target.name().to_string(), self)
    }
}

/// Each task is one configuration; the target is the target training and the test set.
impl<T: OneConfiguration> LearningTasks for SourcesAndTarget<T> {
    type Learner = T::Learner;

    fn source(&self, task: TaskIndex, settings: &EvaluationSettings) -> Vec<ConfigurationOf<Self>> {
        vec![self.sources[task as usize].configuration(settings)]
    }

    fn target_training(&self, settings: &EvaluationSettings) -> Vec<ConfigurationOf<Self>> {
        vec![self.target.configuration(settings)]
    }
}

impl<T: OneConfiguration> Tasks for SourcesAndTarget<T> {
    fn restricted_to(&self, indices: &[usize]) -> Arc<dyn Tasks> {
        Arc::new(SourcesAndTarget {
            sources: pick(&self.sources, indices),
            target: self.target.clone(),
        })
    }

    fn fresh_policy(&self) -> Policy {
        T::fresh_policy()
    }

    fn check_policy(&self, policy: &Policy) -> Result<(), ChildPolicyError> {
        T::check_policy(self, policy)
    }

    fn check_environments(&self) -> Vec<usize> {
        self.tasks().map(T::check_environment).collect()
    }
}
