//! Learning sanity (issue 2, item 9): after training, the greedy policy solves `pit` (Block Dude,
//! SARSA(λ) over tile codes) and an S3R1 layout (KeyCorridor, tabular Q-learning). Also: node
//! evaluation is deterministic for a given seed, and training on a good curriculum transfers.

use std::sync::Arc;

use cursus_common::agent::codec::PolicyKind;
use cursus_common::agent::q_learning::{QLearning, QLearningConfig};
use cursus_common::agent::sarsa_lambda_config::SarsaLambdaConfig;
use cursus_common::curriculum::Curriculum;
use cursus_common::domain::blockdude::env::BlockDude;
use cursus_common::domain::blockdude::sarsa_lambda::{SarsaLambda, TileWeights};
use cursus_common::domain::blockdude::BlockDudeTasks;
use cursus_common::domain::keycorridor::env::{KeyCorridor, KeyCorridorConfig};
use cursus_common::domain::keycorridor::learner::KeyCorridorLearner;
use cursus_common::domain::keycorridor::QTable;
use cursus_common::env::Environment;
use cursus_common::evaluation::Learner;
use cursus_common::registry::DomainKind;
use cursus_common::rng::Rng;
use cursus_common::settings::EvaluationSettings;
use cursus_common::task_set::TaskSet;
use cursus_common::task_set_evaluation::{evaluate_node, fresh_policy};

/// Follows `choose` from reset until the episode ends; returns the steps if it reached the goal.
fn greedy_rollout<E: Environment>(
    env: &mut E,
    seed: u64,
    mut choose: impl FnMut(&E::Observation) -> usize,
) -> Option<usize> {
    let mut observation = env.reset(seed);
    for step in 1.. {
        let outcome = env.step(choose(&observation));
        if outcome.terminated {
            return Some(step);
        }
        if outcome.truncated {
            return None;
        }
        observation = outcome.observation;
    }
    unreachable!()
}

#[test]
fn sarsa_lambda_learns_to_solve_pit() {
    let task_set = TaskSet::shipped(DomainKind::BlockDude);
    let BlockDudeTasks { target, .. } = task_set.tasks_as().expect("a Block Dude set");
    let mut env = BlockDude::new(Arc::clone(target), 100);
    let mut learner = SarsaLambda::new(SarsaLambdaConfig::default());
    let mut weights = TileWeights::new();
    let mut rng = Rng::new(11);
    let untrained = greedy_rollout(&mut env, 0, |features| weights.greedy_action(features));
    assert_eq!(untrained, None, "an untrained agent should not solve pit");
    for _ in 0..1500 {
        learner.run_episode(&mut env, 0, &mut weights, &mut rng, None);
    }
    let steps = greedy_rollout(&mut env, 0, |features| weights.greedy_action(features))
        .expect("the greedy policy solves pit after training");
    assert!(
        (10..=20).contains(&steps),
        "pit solved in {steps} steps; the optimum is 10"
    );
}

#[test]
fn q_learning_learns_to_solve_an_s3r1_layout() {
    let config = KeyCorridorConfig {
        room_size: 3,
        num_rows: 1,
        max_steps: 400,
    };
    let layout_seed = 1101;
    let mut env = KeyCorridor::new(config);
    let mut learner = QLearning::new(QLearningConfig::default());
    let mut table = QTable::new();
    let mut rng = Rng::new(5);
    for _ in 0..3000 {
        learner.run_episode(&mut env, layout_seed, &mut table, &mut rng, None);
    }
    let steps = greedy_rollout(&mut env, layout_seed, |&observation| {
        table.greedy_action(observation)
    })
    .expect("the greedy policy solves the S3R1 layout after training");
    assert!(
        steps <= 20,
        "S3R1 layout solved in {steps} steps; the optimum is 9"
    );
}

#[test]
fn node_evaluation_is_deterministic_for_a_seed_and_changes_with_it() {
    let task_set = TaskSet::shipped(DomainKind::BlockDude);
    let settings = EvaluationSettings::default_for(DomainKind::BlockDude);
    let root = fresh_policy(&task_set);
    let node = Curriculum::from_tasks(vec![3]).unwrap();
    let first = evaluate_node(&task_set, &settings, &node, &root, 42).unwrap();
    let again = evaluate_node(&task_set, &settings, &node, &root, 42).unwrap();
    assert_eq!(first, again);
    let other = evaluate_node(&task_set, &settings, &node, &root, 43).unwrap();
    assert_ne!(first.result.score, other.result.score);
    assert!(first.result.source_steps > 0 && first.result.target_steps > 0);
    assert_eq!(first.result.target_episodes, 400);
    assert!((0.0..=1.0).contains(&first.result.policy_change) && first.result.policy_change > 0.0);
    // Its child extends to a grandchild from the stored policy.
    let child = Curriculum::from_tasks(vec![3, 4]).unwrap();
    let grandchild = evaluate_node(&task_set, &settings, &child, &first.child_policy, 7).unwrap();
    assert_eq!(grandchild.child_policy.kind(), PolicyKind::TILE_WEIGHTS);
}

#[test]
fn root_evaluation_trains_nothing_and_keeps_the_fresh_policy() {
    let task_set = TaskSet::shipped(DomainKind::KeyCorridor);
    let mut settings = EvaluationSettings::default_for(DomainKind::KeyCorridor);
    settings.target_episodes = 50;
    let root = fresh_policy(&task_set);
    let evaluation = evaluate_node(&task_set, &settings, &Curriculum::root(), &root, 1).unwrap();
    assert_eq!(
        (
            evaluation.result.source_steps,
            evaluation.result.source_episodes
        ),
        (0, 0)
    );
    assert_eq!(evaluation.result.target_episodes, 5 * 50);
    assert_eq!(evaluation.child_policy, root);
    assert_eq!(evaluation.result.policy_change, 0.0);
}

#[test]
fn wrong_policy_kind_is_a_typed_error() {
    let task_set = TaskSet::shipped(DomainKind::BlockDude);
    let settings = EvaluationSettings::default_for(DomainKind::BlockDude);
    let wrong = KeyCorridorLearner::into_policy(QTable::new());
    let error = evaluate_node(&task_set, &settings, &Curriculum::root(), &wrong, 1).unwrap_err();
    assert!(
        error.to_string().contains("needs a tile-weights policy"),
        "{error}"
    );
}
