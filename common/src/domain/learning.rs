//! The tasks of a learning domain, as the node evaluation protocol (design.md §3, written once in
//! [`evaluate_with`]) and the test phase (design.md §8, [`learning_curves`]) see them: a learner,
//! and the configurations of a source task, of the target training tasks and of the target test
//! tasks. A domain that implements [`LearningTasks`] gets its [`TaskEvaluation`] from the one
//! implementation below, so every learning domain evaluates a node the same way; a domain without
//! a learner (synthetic, external) implements [`TaskEvaluation`] itself.

use crate::agent::codec::Policy;
use crate::curriculum::{Curriculum, TaskIndex};
use crate::evaluation::{
    evaluate_with, learning_curves, EvaluationError, Learner, NodeEvaluation, TestOutcome,
};
use crate::settings::EvaluationSettings;

use super::TaskEvaluation;

/// One configuration of a learning domain's tasks.
pub type ConfigurationOf<T> = <<T as LearningTasks>::Learner as Learner>::Config;

/// What design.md §3 and §8 need from a learning domain's parsed tasks.
pub trait LearningTasks {
    /// The domain's learner.
    type Learner: Learner;

    /// The configurations of source `task`, in training order, with the settings' step cap.
    fn source(&self, task: TaskIndex, settings: &EvaluationSettings) -> Vec<ConfigurationOf<Self>>;

    /// The target training tasks every node is scored on.
    fn target_training(&self, settings: &EvaluationSettings) -> Vec<ConfigurationOf<Self>>;

    /// The target test tasks of the test phase: by default the target training tasks (as in
    /// Block Dude, whose target map is both).
    fn target_test(&self, settings: &EvaluationSettings) -> Vec<ConfigurationOf<Self>> {
        self.target_training(settings)
    }
}

impl<T: LearningTasks> TaskEvaluation for T {
    fn evaluate(
        &self,
        settings: &EvaluationSettings,
        node: &Curriculum,
        parent: &Policy,
        seed: u64,
    ) -> Result<NodeEvaluation, EvaluationError> {
        let parent = T::Learner::table(parent)?;
        let source = node.last().map(|task| self.source(task, settings));
        Ok(evaluate_with(
            T::Learner::new(settings),
            settings,
            &*parent,
            source.as_deref(),
            &self.target_training(settings),
            seed,
        ))
    }

    fn test(
        &self,
        settings: &EvaluationSettings,
        policy: &Policy,
        seed: u64,
    ) -> Result<TestOutcome, EvaluationError> {
        Ok(learning_curves(
            &mut T::Learner::new(settings),
            &*T::Learner::table(policy)?,
            &self.target_test(settings),
            settings.test_episodes,
            seed,
        ))
    }
}
