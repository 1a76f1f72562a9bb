//! The verified test scores of one seed (design.md §8, "Verified test scores";
//! `cursus experiment --verify-seeds K`): its candidates with their re-tests and re-scorings, the
//! verified best B and T, and the fresh seeds they use.
//!
//! The first test phase gives each curriculum one test score, from a seed derived from its prefix;
//! the best of many such scores is biased upwards (the winner's curse), so "the tree's best"
//! measured in-seed overstates what a generator could reach. Per run seed, a set of candidates is
//! therefore tested again with K fresh test seeds, `mix_seed(run_seed, VERIFY_TEST_SALT + j)`,
//! j = 1 … K, common to every candidate of the seed, and re-scored on the target *training* tasks
//! with K fresh seeds, `mix_seed(run_seed, VERIFY_TRAIN_SALT + j)`. A candidate's verified test
//! (training) score is the mean of its K re-tests (re-scorings); per seed, the verified best B is
//! the candidate of highest verified test score and T the one of highest verified training score
//! (ties to the first in candidate order).
//!
//! [`super::verification`] selects the candidates and computes their scores;
//! [`super::verification_aggregate`] reads them over seeds.

use cursus_common::curriculum::TaskIndex;
use cursus_common::rng::mix_seed;
use serde::Serialize;

use super::selection_rule::RuleAnswer;

/// Added to j before mixing into the run seed: the j-th fresh test seed ("testve").
pub const VERIFY_TEST_SALT: u64 = 0x7465_7374_7665;
/// Added to j before mixing into the run seed: the j-th fresh training seed ("trainv").
pub const VERIFY_TRAIN_SALT: u64 = 0x7472_6169_6e76;

/// The j-th fresh test seed (j = 1 … K) of run `run_seed`, common to all its candidates.
pub fn verify_test_seed(run_seed: u64, j: u32) -> u64 {
    mix_seed(run_seed, VERIFY_TEST_SALT + u64::from(j))
}

/// The j-th fresh training seed (j = 1 … K) of run `run_seed`, common to all its candidates.
pub fn verify_train_seed(run_seed: u64, j: u32) -> u64 {
    mix_seed(run_seed, VERIFY_TRAIN_SALT + u64::from(j))
}

/// The candidate rule, as `experiment.json` states it.
pub const CANDIDATE_RULE: &str = "each compared generator's answer at the fixed budget, the empty curriculum, the top M by the first test phase and the top M by search score (ties in tree order), without duplicates; B = highest verified test score, T = highest verified training score (ties to the first candidate)";

/// The role of the empty curriculum among the candidates.
pub const EMPTY_ROLE: &str = "empty";

/// One verified candidate of one seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerifiedCandidate {
    /// The curriculum.
    pub curriculum: Vec<TaskIndex>,
    /// Why it is a candidate: compared generators' names (their answer at the fixed budget),
    /// `empty`, `test#r` (rank r of the first test phase) and `train#r` (rank r by search score).
    pub roles: Vec<String>,
    /// Its search (train-phase) score.
    pub search_score: f64,
    /// Its first test phase score.
    pub first_test_score: f64,
    /// Its K re-tests, j = 1 … K.
    pub test_scores: Vec<f64>,
    /// Its K re-scorings on the target training tasks, j = 1 … K.
    pub train_scores: Vec<f64>,
    /// Mean of `test_scores`.
    pub verified_test: f64,
    /// Mean of `train_scores`.
    pub verified_train: f64,
}

/// A compared generator's answer at the fixed budget, as a candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerifiedAnswer {
    /// The generator.
    pub generator: String,
    /// Index into [`SeedVerification::candidates`].
    pub candidate: usize,
}

/// The verified test scores of one seed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedVerification {
    /// K.
    pub seeds: u32,
    /// The candidates, in candidate order (answers, empty, top M by test, top M by search).
    pub candidates: Vec<VerifiedCandidate>,
    /// The compared generators' answers (a generator without one, its fixed budget too small for
    /// the root, is left out).
    pub answers: Vec<VerifiedAnswer>,
    /// The verified best B: the candidate of highest verified test score.
    pub best: usize,
    /// T: the candidate of highest verified training score.
    pub best_train: usize,
    /// The empty curriculum.
    pub empty: usize,
    /// The train phase's best (top 1 by search score, where every generator ends).
    pub estimated_best: usize,
    /// The first test phase's best (the in-seed reference best).
    pub first_test_best: usize,
    /// The verified best's rank (1-based) among all nodes by the first test phase.
    pub best_first_test_rank: usize,
    /// The selection rules' answers (`--rules`; absent from the JSON without a rule).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rules: Vec<RuleAnswer>,
    /// Re-tests and re-scorings computed by this run.
    pub computed: usize,
    /// Re-tests and re-scorings read from the store.
    pub from_store: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

impl SeedVerification {
    /// The verified test score of candidate `index`.
    pub fn test(&self, index: usize) -> f64 {
        self.candidates[index].verified_test
    }

    /// The candidate index of `generator`'s answer, if it has one.
    pub fn answer(&self, generator: &str) -> Option<usize> {
        self.answers
            .iter()
            .find(|answer| answer.generator == generator)
            .map(|answer| answer.candidate)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_seeds_depend_on_run_seed_and_j_and_differ_between_kinds() {
        assert_ne!(verify_test_seed(1, 1), verify_test_seed(1, 2));
        assert_ne!(verify_test_seed(1, 1), verify_test_seed(2, 1));
        assert_ne!(verify_test_seed(1, 1), verify_train_seed(1, 1));
        assert_eq!(verify_test_seed(7, 3), mix_seed(7, 0x7465_7374_7665 + 3));
        assert_eq!(verify_train_seed(7, 3), mix_seed(7, 0x7472_6169_6e76 + 3));
    }
}
