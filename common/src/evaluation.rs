//! Node evaluation (design.md §3) and the test phase (design.md §8).
//!
//! Evaluating node n = parent p + appended task m, with node seed s:
//! 1. copy p's child policy and train it on each configuration of m, in order, until the convergence
//!    rule fires (or its episode cap); the result is n's child policy; source steps are counted;
//! 2. score: for each target training task, from a fresh copy of the child policy, run E learning
//!    episodes and sum their returns; the score is the mean of these sums; target steps are counted;
//! 3. the step cost is source + target steps; the child policy is the one after step 1.
//!
//! The root (no appended task) skips step 1. Every random draw comes from generators seeded by
//! `mix_seed(s, ·)`, so the result is a pure function of (task set, settings, parent policy, s).
//!
//! Repeated scoring (design.md §5.1, `score_seeds` = K): step 2 runs K times, scoring k on target
//! training task j seeded `mix_seed(mix_seed(s, 1000 + k·2^32), j)` ([`scoring_seed`]); the score is
//! the mean of the K scorings' scores and `score_stderr` their sample standard deviation over √K
//! ([`mean_and_stderr`]; absent for K = 1); target steps and episodes are summed over the K
//! scorings. K = 1 is steps 1–3 above, bit for bit.
//!
//! The protocol is written once, [`evaluate_with`], over any [`Learner`]; each learning domain in
//! [`crate::domain`] supplies its learner and its configurations
//! ([`LearningTasks`](crate::domain::learning::LearningTasks)), which call it. Evaluating a node
//! of a task set, on decoded or encoded policies, is [`crate::task_set_evaluation`]'s, above the
//! domains.

use crate::agent::codec::{Policy, WrongKind};
use crate::agent::EpisodeOutcome;
use crate::convergence::{ConvergenceStatus, ConvergenceTracker};
use crate::curriculum::{Curriculum, TaskIndex};
use crate::node_result::NodeResult;
use crate::rng::{mix_seed, Rng};
use crate::settings::EvaluationSettings;

/// The result of one node evaluation: its numbers and the child policy.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeEvaluation {
    /// Score, costs, policy change and capped configurations.
    pub result: NodeResult,
    /// The policy after training on the appended task (the parent's, unchanged, for the root).
    pub child_policy: Policy,
}

/// Why a node could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvaluationError {
    /// The parent policy is of another kind than the domain's learner.
    #[error(
        "the parent policy is a {} policy, but the {} domain needs a {} policy",
        .0.found,
        .0.domain,
        .0.expected
    )]
    PolicyKind(WrongKind),
    /// The parent policy is of the domain's kind, but its payload breaks the kind's rules.
    #[error("the parent policy's payload does not decode: {0}")]
    Payload(#[from] crate::agent::codec::PolicyCodecError),
    /// The appended task is not in the task set.
    #[error("task index {task} is out of range: the task set has {count} sources")]
    UnknownTask {
        /// The index.
        task: TaskIndex,
        /// How many sources there are.
        count: usize,
    },
    /// The settings do not fit the domain.
    #[error("{0}")]
    Settings(#[from] crate::settings::SettingsError),
    /// A synthetic table lacks the node.
    #[error("the synthetic table has no row for curriculum {0}")]
    MissingRow(Curriculum),
    /// An external domain's node: only its workers evaluate it.
    #[error("the external domain `{domain}` is evaluated by the workers that declare it, not in this process")]
    External {
        /// The domain the task file names.
        domain: String,
    },
}

impl From<WrongKind> for EvaluationError {
    fn from(wrong: WrongKind) -> Self {
        EvaluationError::PolicyKind(wrong)
    }
}

/// The test-phase result of one policy.
#[derive(Debug, Clone, PartialEq)]
pub struct TestOutcome {
    /// Mean over test tasks of the summed returns.
    pub score: f64,
    /// Mean return of each learning episode over the test tasks.
    pub curve: Vec<f64>,
    /// Steps spent.
    pub steps: u64,
    /// Episodes run: the curve's length × the test tasks.
    pub episodes: u64,
}

/// One configuration of a task: something the learner can build an environment for.
pub trait Configuration {
    /// The environment.
    type Env;
    /// A fresh environment and the seed to pass to `reset` every episode.
    fn environment(&self) -> (Self::Env, u64);
}

/// A domain's learner, seen by the generic protocol below.
pub trait Learner: Sized {
    /// The policy it learns (a table of action values).
    type Table: Clone;
    /// One configuration of a task.
    type Config: Configuration;
    /// The states visited while training, for the policy change.
    type Visited: Default;
    /// One learning episode from `reset_seed`, updating `table`; records visited states if asked.
    fn episode(
        &mut self,
        env: &mut <Self::Config as Configuration>::Env,
        reset_seed: u64,
        table: &mut Self::Table,
        rng: &mut Rng,
        visited: Option<&mut Self::Visited>,
    ) -> EpisodeOutcome;
    /// Fraction of the `visited` states whose greedy action differs between the two tables.
    fn policy_change(parent: &Self::Table, child: &Self::Table, visited: &Self::Visited) -> f64;
    /// The table as a policy: its kind and the payload the learner writes.
    fn into_policy(table: Self::Table) -> Policy;
    /// The table a policy carries (the inverse of [`Learner::into_policy`]: the learner reads its
    /// own kind's payload), or the error naming the policy kind that came instead.
    fn table(policy: &Policy) -> Result<Self::Table, EvaluationError>;
    /// The learner of validated settings (their agent is this domain's).
    fn new(settings: &EvaluationSettings) -> Self;
    /// Called before the learner's episodes on `configuration`: each source configuration before
    /// it is trained, each target before its learning curve (once per scoring and per test). A
    /// learner that keeps state of its own across episodes (an exploration schedule, an
    /// optimiser's moments, a replay buffer) resets it here, so no task sees what the learner
    /// did on the one before; the table is not the learner's state and is handed to `episode`.
    /// The built-in learners keep no such state, and the default does nothing.
    fn start_task(&mut self, configuration: &Self::Config) {
        let _ = configuration;
    }
}

/// design.md §3 for any learner: train on the source configurations, score on the targets.
pub fn evaluate_with<L: Learner>(
    mut learner: L,
    settings: &EvaluationSettings,
    parent: &L::Table,
    source: Option<&[L::Config]>,
    targets: &[L::Config],
    seed: u64,
) -> NodeEvaluation {
    let mut child = parent.clone();
    let mut visited = L::Visited::default();
    let (mut source_steps, mut source_episodes, mut capped) = (0u64, 0u64, 0u32);
    let rule = settings.convergence.rule();
    for (index, configuration) in source.unwrap_or_default().iter().enumerate() {
        let mut rng = Rng::new(mix_seed(seed, 1 + index as u64));
        let (mut env, reset_seed) = configuration.environment();
        let mut tracker = ConvergenceTracker::new(rule);
        learner.start_task(configuration);
        loop {
            let outcome = learner.episode(
                &mut env,
                reset_seed,
                &mut child,
                &mut rng,
                Some(&mut visited),
            );
            source_steps += outcome.steps;
            source_episodes += 1;
            match tracker.record_outcome(&outcome) {
                ConvergenceStatus::Continue => {}
                ConvergenceStatus::Converged => break,
                ConvergenceStatus::CapReached => {
                    capped += 1;
                    break;
                }
            }
        }
    }
    let policy_change = if source.is_some() {
        L::policy_change(parent, &child, &visited)
    } else {
        0.0
    };
    let mut scores = Vec::with_capacity(settings.score_seeds as usize);
    let mut target_steps = 0u64;
    for scoring in 0..settings.score_seeds {
        let outcome = learning_curves(
            &mut learner,
            &child,
            targets,
            settings.target_episodes,
            scoring_seed(seed, scoring),
        );
        scores.push(outcome.score);
        target_steps = target_steps.saturating_add(outcome.steps);
    }
    let (score, score_stderr) = mean_and_stderr(&scores);
    NodeEvaluation {
        result: NodeResult {
            score,
            score_stderr,
            policy_change,
            source_steps,
            source_episodes,
            target_steps,
            target_episodes: settings.target_episodes * targets.len() as u64 * settings.score_seeds,
            capped_configurations: capped,
        },
        child_policy: L::into_policy(child),
    }
}

/// The seed of scoring `k` (from 0) of a node with seed `node_seed` (design.md §5.1.1):
/// `mix_seed(node_seed, 1000 + k·2^32)`, from which target training task j's generator is seeded
/// `mix_seed(·, j)`. Scoring 0's is design.md §3's `mix_seed(node_seed, 1000)`, and no scoring's
/// equals a source configuration's `mix_seed(node_seed, 1 + i)`.
pub fn scoring_seed(node_seed: u64, k: u64) -> u64 {
    mix_seed(node_seed, 1000u64.wrapping_add(k << 32))
}

/// The mean of the K scorings' scores and, for K ≥ 2, its standard error: the sample standard
/// deviation (divisor K − 1) over √K (design.md §5.1.2). Summed in order, so a worker in another
/// language that sums in the same order gets the same bits. One score is returned as it is, with
/// no standard error.
pub fn mean_and_stderr(scores: &[f64]) -> (f64, Option<f64>) {
    match scores {
        [] => (0.0, None),
        [score] => (*score, None),
        _ => {
            let count = scores.len() as f64;
            let mean = scores.iter().sum::<f64>() / count;
            let squares: f64 = scores
                .iter()
                .map(|score| (score - mean) * (score - mean))
                .sum();
            let deviation = (squares / (count - 1.0)).sqrt();
            (mean, Some(deviation / count.sqrt()))
        }
    }
}

/// For each target, from a fresh copy of `policy`, `episodes` learning episodes; mean summed return.
pub fn learning_curves<L: Learner>(
    learner: &mut L,
    policy: &L::Table,
    targets: &[L::Config],
    episodes: u64,
    seed: u64,
) -> TestOutcome {
    let mut curve = vec![0.0; episodes as usize];
    let (mut total, mut steps) = (0.0, 0u64);
    for (index, configuration) in targets.iter().enumerate() {
        let mut table = policy.clone();
        let mut rng = Rng::new(mix_seed(seed, index as u64));
        let (mut env, reset_seed) = configuration.environment();
        learner.start_task(configuration);
        for point in curve.iter_mut() {
            let outcome = learner.episode(&mut env, reset_seed, &mut table, &mut rng, None);
            total += outcome.total_return;
            *point += outcome.total_return / targets.len() as f64;
            steps += outcome.steps;
        }
    }
    TestOutcome {
        score: total / targets.len().max(1) as f64,
        curve,
        steps,
        episodes: episodes * targets.len() as u64,
    }
}

/// Fraction of `states` for which `changed` holds (0 for no states).
pub fn changed_fraction<S>(states: impl Iterator<Item = S>, changed: impl Fn(&S) -> bool) -> f64 {
    let (mut total, mut differing) = (0usize, 0usize);
    for state in states {
        total += 1;
        differing += usize::from(changed(&state));
    }
    if total == 0 {
        0.0
    } else {
        differing as f64 / total as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scoring_zero_is_the_single_scoring_and_no_scoring_meets_a_source_seed() {
        for seed in [0, 1, 0x1234_5678_9abc_def0, u64::MAX] {
            assert_eq!(scoring_seed(seed, 0), mix_seed(seed, 1000));
            let sources: Vec<u64> = (0..64).map(|i| mix_seed(seed, 1 + i)).collect();
            for k in 0..1000 {
                assert!(!sources.contains(&scoring_seed(seed, k)), "k = {k}");
            }
            assert_ne!(scoring_seed(seed, 1), scoring_seed(seed, 2));
        }
        // The values python/tests/test_seeds.py expects of the SDK's seeds.scoring_seed.
        assert_eq!(scoring_seed(42, 1), 5857529110036730941);
        assert_eq!(scoring_seed(42, 999), 17327241635992840443);
        assert_eq!(mix_seed(scoring_seed(42, 1), 1), 18108168094315869943);
    }

    /// A learner that writes down what it is asked to do, in a log its caller keeps: `start t`
    /// for [`Learner::start_task`] on task `t`, `t` for an episode on it. Every episode takes 1
    /// step, returns 1 and terminates.
    struct Recorder(std::rc::Rc<std::cell::RefCell<Vec<String>>>);

    /// Task `t`'s one configuration: its environment is its number.
    struct Numbered(u32);

    impl Configuration for Numbered {
        type Env = u32;
        fn environment(&self) -> (u32, u64) {
            (self.0, 0)
        }
    }

    impl Learner for Recorder {
        type Table = ();
        type Config = Numbered;
        type Visited = ();
        fn episode(
            &mut self,
            env: &mut u32,
            _reset_seed: u64,
            _table: &mut (),
            _rng: &mut Rng,
            _visited: Option<&mut ()>,
        ) -> EpisodeOutcome {
            self.0.borrow_mut().push(env.to_string());
            EpisodeOutcome {
                total_return: 1.0,
                steps: 1,
                terminated: true,
            }
        }
        fn policy_change(_parent: &(), _child: &(), _visited: &()) -> f64 {
            0.0
        }
        fn into_policy(_table: ()) -> Policy {
            Policy::opaque(Vec::new())
        }
        fn table(_policy: &Policy) -> Result<(), EvaluationError> {
            Ok(())
        }
        fn new(_settings: &EvaluationSettings) -> Self {
            Recorder(Default::default())
        }
        fn start_task(&mut self, configuration: &Numbered) {
            self.0
                .borrow_mut()
                .push(format!("start {}", configuration.0));
        }
    }

    #[test]
    fn every_task_is_started_before_its_episodes() {
        let mut settings = EvaluationSettings::default_for(crate::registry::DomainKind::Chain);
        settings.convergence.window = 1;
        settings.convergence.patience = 1;
        settings.target_episodes = 2;
        settings.score_seeds = 2;
        let log = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        let targets = [Numbered(1), Numbered(2)];
        let outcome = evaluate_with(
            Recorder(log.clone()),
            &settings,
            &(),
            Some(&[Numbered(7)]),
            &targets,
            3,
        );
        // The source converges after its second episode (window 1, patience 1: the second
        // window's mean equals the first's); then each of the K = 2 scorings runs 2 episodes on
        // each target, every target started anew.
        assert_eq!(outcome.result.source_episodes, 2);
        let expected = [
            "start 7", "7", "7", // the source
            "start 1", "1", "1", "start 2", "2", "2", // scoring 1
            "start 1", "1", "1", "start 2", "2", "2", // scoring 2
        ];
        assert_eq!(*log.borrow(), expected);
        // The test phase's learning curves start each test task too.
        log.borrow_mut().clear();
        learning_curves(&mut Recorder(log.clone()), &(), &targets, 1, 5);
        assert_eq!(*log.borrow(), ["start 1", "1", "start 2", "2"]);
    }

    #[test]
    fn the_mean_and_its_standard_error() {
        assert_eq!(mean_and_stderr(&[-3.25]), (-3.25, None));
        // Scores 1, 2, 6: mean 3, squares 4 + 1 + 9 = 14, sample variance 7, sd √7, over √3.
        let (mean, stderr) = mean_and_stderr(&[1.0, 2.0, 6.0]);
        assert_eq!(mean, 3.0);
        assert!((stderr.unwrap() - (7.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // Equal scores: no spread.
        assert_eq!(mean_and_stderr(&[5.0, 5.0]), (5.0, Some(0.0)));
    }
}
