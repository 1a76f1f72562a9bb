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
            &parent,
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
            &T::Learner::table(policy)?,
            &self.target_test(settings),
            settings.test_episodes,
            seed,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::blockdude::BlockDudeTasks;
    use crate::domain::keycorridor::task_file::KeyCorridorTaskSet;
    use crate::evaluation::scoring_seed;
    use crate::registry::DomainKind;
    use crate::task_set::TaskSet;
    use crate::task_set_evaluation::{evaluate_node, fresh_policy};

    /// design.md §5.1 on `domain`'s shipped tasks (few scoring episodes, to stay quick): with K = 2
    /// the child policy, source costs and policy change are K = 1's; the score is the mean of two
    /// scorings made by hand from the child policy with seeds `scoring_seed(s, 0)` and
    /// `scoring_seed(s, 1)` (scoring 0 being K = 1's score itself); the standard error of two
    /// scores a, b is sd/√2 = (|a − b|/√2)/√2 = |a − b|/2; target steps are the two scorings' sum
    /// and target episodes twice K = 1's.
    fn two_scorings_are_the_mean_of_two_single_scorings<T: LearningTasks + 'static>(
        domain: DomainKind,
        target_episodes: u64,
    ) {
        let task_set = TaskSet::shipped(domain);
        let mut settings = EvaluationSettings::default_for(domain);
        settings.target_episodes = target_episodes;
        let node = Curriculum::from_tasks(vec![0]).unwrap();
        let seed = node.node_seed(7);
        let root = fresh_policy(&task_set);
        let once = evaluate_node(&task_set, &settings, &node, &root, seed).unwrap();
        assert_eq!(once.result.score_stderr, None);
        settings.score_seeds = 2;
        let twice = evaluate_node(&task_set, &settings, &node, &root, seed).unwrap();
        assert_eq!(twice.child_policy, once.child_policy);
        let (a, b) = (once.result, twice.result);
        assert_eq!(
            (a.source_steps, a.source_episodes, a.capped_configurations),
            (b.source_steps, b.source_episodes, b.capped_configurations)
        );
        assert_eq!(a.policy_change, b.policy_change);

        let tasks = task_set.tasks.as_any().downcast_ref::<T>().unwrap();
        let table = T::Learner::table(&twice.child_policy).unwrap();
        let targets = tasks.target_training(&settings);
        let scorings: Vec<TestOutcome> = (0..2)
            .map(|k| {
                learning_curves(
                    &mut T::Learner::new(&settings),
                    &table,
                    &targets,
                    settings.target_episodes,
                    scoring_seed(seed, k),
                )
            })
            .collect();
        let (first, second) = (scorings[0].score, scorings[1].score);
        assert_eq!(first, a.score, "scoring 0 is design.md §3's scoring");
        assert_ne!(
            (first, scorings[0].steps),
            (second, scorings[1].steps),
            "the two scorings draw other seeds"
        );
        assert_eq!(b.score, (first + second) / 2.0);
        let stderr = b.score_stderr.expect("a standard error for K = 2");
        let expected = (first - second).abs() / 2.0;
        assert!(
            (stderr - expected).abs() <= 1e-9 * expected.max(1.0),
            "{stderr} != {expected}"
        );
        assert_eq!(b.target_steps, scorings[0].steps + scorings[1].steps);
        assert_eq!(b.target_episodes, 2 * a.target_episodes);
        assert_eq!(b.validate(), Ok(()));
        assert_eq!(b.check_score_seeds(2), Ok(()));
    }

    #[test]
    fn block_dude_two_scorings_are_the_mean_of_two_single_scorings() {
        two_scorings_are_the_mean_of_two_single_scorings::<BlockDudeTasks>(
            DomainKind::BlockDude,
            30,
        );
    }

    #[test]
    fn keycorridor_two_scorings_are_the_mean_of_two_single_scorings() {
        // Enough episodes that some reach the goal (the first ones of an untrained agent all
        // time out alike).
        two_scorings_are_the_mean_of_two_single_scorings::<KeyCorridorTaskSet>(
            DomainKind::KeyCorridor,
            300,
        );
    }
}
