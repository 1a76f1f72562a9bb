//! Evaluating a node of a task set (design.md §3) and testing a policy on it (design.md §8): the
//! settings checked against the task set's domain and the appended task against its sources, then
//! the domain's own evaluation ([`crate::domain::Tasks`]); on encoded policies as coordinators and
//! workers exchange them. The protocol itself, over any learner, is [`crate::evaluation`]'s.

use crate::agent::codec::Policy;
use crate::curriculum::Curriculum;
use crate::evaluation::{EvaluationError, NodeEvaluation, TestOutcome};
use crate::settings::EvaluationSettings;
use crate::task_set::TaskSet;

/// The freshly initialised agent of the task set's domain (the root's policy).
pub fn fresh_policy(task_set: &TaskSet) -> Policy {
    task_set.tasks.fresh_policy()
}

/// Evaluates `node` (design.md §3) from its parent's child policy `parent`, with node seed `seed`:
/// checks the settings against the domain and the appended task against the task set, then runs
/// the domain's evaluation.
pub fn evaluate_node(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    node: &Curriculum,
    parent: &Policy,
    seed: u64,
) -> Result<NodeEvaluation, EvaluationError> {
    settings.validate(task_set.kind)?;
    if let Some(task) = node.last() {
        if task as usize >= task_set.source_count() {
            return Err(EvaluationError::UnknownTask {
                task,
                count: task_set.source_count(),
            });
        }
    }
    task_set.tasks.evaluate(settings, node, parent, seed)
}

/// The test phase (design.md §8) of a trained policy: for each target *test* task, from a fresh copy,
/// E_test learning episodes; returns the mean summed return and the per-episode learning curve
/// (mean return of episode i over the test tasks).
pub fn test_policy(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    policy: &Policy,
    seed: u64,
) -> Result<TestOutcome, EvaluationError> {
    settings.validate(task_set.kind)?;
    task_set.tasks.test(settings, policy, seed)
}

/// A node evaluation on encoded policies, as coordinators and workers exchange them: decodes the
/// parent, evaluates, and returns the evaluation with the child policy encoded.
pub fn evaluate_encoded(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    node: &Curriculum,
    parent_policy: &[u8],
    seed: u64,
) -> Result<(NodeEvaluation, Vec<u8>), EncodedEvaluationError> {
    let parent = crate::agent::codec::decode_policy(parent_policy)?;
    let evaluation = evaluate_node(task_set, settings, node, &parent, seed)?;
    let child = crate::agent::codec::encode_policy(&evaluation.child_policy);
    Ok((evaluation, child))
}

/// The test phase (design.md §8) of an encoded policy, as coordinators and workers exchange it:
/// decodes the policy, then [`test_policy`].
pub fn test_encoded(
    task_set: &TaskSet,
    settings: &EvaluationSettings,
    policy: &[u8],
    seed: u64,
) -> Result<TestOutcome, EncodedEvaluationError> {
    let policy = crate::agent::codec::decode_policy(policy)?;
    Ok(test_policy(task_set, settings, &policy, seed)?)
}

/// Why an evaluation on encoded policies failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodedEvaluationError {
    /// The parent policy bytes do not decode.
    #[error("the parent policy does not decode: {0}")]
    PolicyDecode(#[from] crate::agent::codec::PolicyCodecError),
    /// The evaluation itself failed.
    #[error(transparent)]
    Evaluation(#[from] EvaluationError),
}
