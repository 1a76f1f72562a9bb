//! Results this worker finished but could not hand to a coordinator that keeps them: the
//! coordinator went away (it said `coordinator_stopping`, or stopped answering) while the
//! evaluation ran. A restarted coordinator resumes the run and assigns the same evaluation again
//! (same run, node, seed and parent policy; results are deterministic, design.md §3), which is then
//! answered from here instead of being evaluated again. Bounded by count, oldest first out.

use std::collections::VecDeque;
use std::sync::Arc;

use cursus_common::node_result::NodeResult;
use cursus_proto::v1;

/// What identifies an evaluation across coordinator restarts (job ids do not survive them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EvaluationKey {
    run_id: String,
    curriculum: Vec<String>,
    seed: u64,
    parent_digest: String,
}

impl EvaluationKey {
    /// The key of an assignment, if it is a node evaluation complete enough to have one (a test
    /// job's result is not kept: design.md §8).
    pub fn of(assignment: &v1::Assignment) -> Option<Self> {
        let evaluation = assignment.evaluation.as_ref()?;
        if evaluation.kind != v1::JobKind::Evaluate as i32 {
            return None;
        }
        Some(EvaluationKey {
            run_id: assignment.run_id.clone(),
            curriculum: evaluation.curriculum.clone(),
            seed: evaluation.seed,
            parent_digest: evaluation.parent_policy.as_ref()?.digest.clone(),
        })
    }
}

/// A finished evaluation: its numbers and child policy.
#[derive(Debug, Clone)]
pub struct KeptResult {
    /// Score, steps, episodes, policy change.
    pub numbers: NodeResult,
    /// The encoded child policy.
    pub child: Arc<Vec<u8>>,
}

/// Undelivered results, at most `capacity`.
#[derive(Debug)]
pub struct KeptResults {
    capacity: usize,
    entries: VecDeque<(EvaluationKey, KeptResult)>,
}

impl KeptResults {
    /// A store of at most `capacity` results.
    pub fn new(capacity: usize) -> Self {
        KeptResults {
            capacity,
            entries: VecDeque::new(),
        }
    }

    /// Keeps `result` (dropping the oldest beyond the capacity).
    pub fn keep(&mut self, key: EvaluationKey, result: KeptResult) {
        self.entries.retain(|(kept, _)| *kept != key);
        self.entries.push_back((key, result));
        while self.entries.len() > self.capacity {
            self.entries.pop_front();
        }
    }

    /// Takes the result of `key` out, if it is kept.
    pub fn take(&mut self, key: &EvaluationKey) -> Option<KeptResult> {
        let index = self.entries.iter().position(|(kept, _)| kept == key)?;
        self.entries.remove(index).map(|(_, result)| result)
    }

    /// How many results are kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if none is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(seed: u64) -> EvaluationKey {
        EvaluationKey {
            run_id: "r".into(),
            curriculum: vec!["a".into()],
            seed,
            parent_digest: "p".into(),
        }
    }

    fn result(score: f64) -> KeptResult {
        KeptResult {
            numbers: NodeResult {
                score,
                ..NodeResult::default()
            },
            child: Arc::new(vec![1, 2, 3]),
        }
    }

    #[test]
    fn a_kept_result_is_taken_once_and_the_oldest_goes_first() {
        let mut kept = KeptResults::new(2);
        kept.keep(key(1), result(1.0));
        kept.keep(key(2), result(2.0));
        kept.keep(key(3), result(3.0));
        assert_eq!(kept.len(), 2);
        assert!(kept.take(&key(1)).is_none(), "the oldest was dropped");
        assert_eq!(kept.take(&key(3)).unwrap().numbers.score, 3.0);
        assert!(kept.take(&key(3)).is_none(), "taken once");
        assert_eq!(kept.len(), 1);
    }
}
