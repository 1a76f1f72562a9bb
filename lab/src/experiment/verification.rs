//! Verified test scores (design.md §8, "Verified test scores"; `cursus experiment --verify-seeds K`).
//!
//! The first test phase gives each curriculum one test score, from a seed derived from its prefix;
//! the best of many such scores is biased upwards (the winner's curse), so "the tree's best"
//! measured in-seed overstates what a generator could reach. Per run seed, a set of candidates is
//! therefore tested again with K fresh test seeds, `mix_seed(run_seed, VERIFY_TEST_SALT + j)`,
//! j = 1 … K, common to every candidate of the seed, and re-scored on the target *training* tasks
//! with K fresh seeds, `mix_seed(run_seed, VERIFY_TRAIN_SALT + j)` (a re-scoring is §3 step 2
//! alone on the candidate's child policy: the root's evaluation from that policy). Candidates:
//! each compared generator's answer at the fixed budget, the empty curriculum, the top M by the
//! first test phase and the top M by search score (ties in tree order), without duplicates.
//!
//! A candidate's verified test (training) score is the mean of its K re-tests (re-scorings); per
//! seed, the verified best B is the candidate of highest verified test score and T the one of
//! highest verified training score (ties to the first in candidate order). Over seeds, a
//! generator's **share of the achievable gain** is Σ_s (V(answer) − V(empty)) / Σ_s (V(B) −
//! V(empty)) with a paired 95 % bootstrap interval resampling seeds, and its gap V(B) − V(answer)
//! splits into the train/test mismatch V(B) − V(T) and the noise V(T) − V(answer).
//!
//! Every re-test and re-scoring is kept in the test-phase store ([`super::test_store`], tree
//! `verified`), so a rerun reads them instead of recomputing.

use std::sync::Arc;
use std::time::Instant;

use cursus_common::curriculum::{Curriculum, TaskIndex};
use cursus_common::rng::mix_seed;
use serde::Serialize;
use tracing::{info, warn};

use super::config::VerifySettings;
use super::error::ExperimentError;
use super::paired_statistics::{bootstrap_interval, bootstrap_ratio_interval};
use super::reference_noise::{held_out_gain, noise_components, NoiseComponents};
use super::seed_report::SeedReport;
use super::seed_run::{SeedRun, TreeNode};
use super::selection_rule::{RuleAnswer, SelectionRule};
use super::statistics::MeanStd;
use super::test_store::{TestStore, VerifiedKind, VerifiedScore};
use cursus_cache::{Lookup, Namespace};
use cursus_coordinator::driver::SearchContext;
use cursus_coordinator::evaluator::{EvaluationJob, Evaluator, TestJob};
use cursus_search::Generator;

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

/// A series of the achievable-gain table: a compared generator or a reference curriculum.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Series<'a> {
    /// A compared generator's answer at the fixed budget.
    Generator(&'a str),
    /// The train phase's best over the whole tree (where every generator ends).
    EstimatedBest,
    /// T: the candidate of highest verified training score (a noise-free search's pick).
    BestTrain,
    /// The first test phase's best (the in-seed reference).
    FirstTestBest,
}

impl Series<'_> {
    /// Its name in the outputs.
    pub fn name(&self) -> String {
        match self {
            Series::Generator(name) => name.to_string(),
            Series::EstimatedBest => "(train phase's best over the whole tree)".into(),
            Series::BestTrain => "(T: best verified training score)".into(),
            Series::FirstTestBest => "(first test phase's best)".into(),
        }
    }

    /// Its candidate in one seed.
    pub fn candidate(&self, verification: &SeedVerification) -> Option<usize> {
        match self {
            Series::Generator(name) => verification.answer(name),
            Series::EstimatedBest => Some(verification.estimated_best),
            Series::BestTrain => Some(verification.best_train),
            Series::FirstTestBest => Some(verification.first_test_best),
        }
    }
}

/// One seed's numbers of one series: V(answer), V(empty), V(B), V(T).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeedGain {
    /// The run seed.
    pub seed: u64,
    /// The answer's index into [`SeedVerification::candidates`].
    pub candidate: usize,
    /// V(answer).
    pub answer: f64,
    /// V(empty).
    pub empty: f64,
    /// V(B), the verified best.
    pub best: f64,
    /// V(T), T the candidate of highest verified training score.
    pub best_train: f64,
    /// H, the held-out achievable gain ([`held_out_gain`]; absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_gain: Option<f64>,
}

/// The gap to the verified best and its two parts (design.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GapSplit {
    /// V(B) − V(answer).
    pub gap: f64,
    /// V(B) − V(T): the train/test mismatch.
    pub mismatch: f64,
    /// V(T) − V(answer): the noise.
    pub noise: f64,
}

impl SeedGain {
    /// The gap and its split (gap = mismatch + noise).
    pub fn split(&self) -> GapSplit {
        GapSplit {
            gap: self.best - self.answer,
            mismatch: self.best - self.best_train,
            noise: self.best_train - self.answer,
        }
    }
}

/// Σ_s (V(answer) − V(empty)) / Σ_s (V(B) − V(empty)); NaN when the denominator is 0 or there
/// are no seeds.
pub fn share_of_gain(seeds: &[SeedGain]) -> f64 {
    let gained: Vec<f64> = seeds.iter().map(|s| s.answer - s.empty).collect();
    let achievable: Vec<f64> = seeds.iter().map(|s| s.best - s.empty).collect();
    ratio_of_sums(&gained, &achievable)
}

/// Σ gained / Σ achievable; NaN when the denominator is 0 (or there are no values).
fn ratio_of_sums(gained: &[f64], achievable: &[f64]) -> f64 {
    let achievable: f64 = achievable.iter().sum();
    if achievable == 0.0 {
        f64::NAN
    } else {
        gained.iter().sum::<f64>() / achievable
    }
}

/// A share (ratio of sums over seeds) with its paired bootstrap interval; all NaN without seeds.
fn share_interval(gained: &[f64], achievable: &[f64]) -> Interval {
    let (low, high) = if gained.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        bootstrap_ratio_interval(gained, achievable)
    };
    Interval {
        value: ratio_of_sums(gained, achievable),
        low,
        high,
    }
}

/// A mean with its 95 % bootstrap interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The estimate.
    pub value: f64,
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

fn mean_interval(values: &[f64]) -> Interval {
    if values.is_empty() {
        return Interval {
            value: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
        };
    }
    let (low, high) = bootstrap_interval(values);
    Interval {
        value: values.iter().sum::<f64>() / values.len() as f64,
        low,
        high,
    }
}

/// One row of the achievable-gain table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GainRow {
    /// The series' name.
    pub series: String,
    /// Share of the achievable gain, with its paired bootstrap interval over seeds.
    pub share: Interval,
    /// Seeds with a value.
    pub seeds: usize,
    /// V(answer) over seeds.
    pub verified_test: MeanStd,
    /// Mean gap V(B) − V(answer), bootstrap interval.
    pub gap: Interval,
    /// Mean train/test mismatch V(B) − V(T).
    pub mismatch: Interval,
    /// Mean noise V(T) − V(answer).
    pub noise: Interval,
    /// The held-out share Σ_s (V(answer) − V(empty)) / Σ_s H, paired bootstrap interval (design.md
    /// §8; absent for K < 2). It errs high where [`GainRow::share`] errs low.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_share: Option<Interval>,
    /// Per seed.
    pub per_seed: Vec<SeedGain>,
}

/// The aggregate of the verified test scores.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerificationAggregate {
    /// K.
    pub verify_seeds: u32,
    /// M.
    pub verify_candidates: usize,
    /// V(B) over seeds.
    pub best: MeanStd,
    /// V(empty) over seeds.
    pub empty: MeanStd,
    /// V(T) over seeds.
    pub best_train: MeanStd,
    /// The first test phase's score of its own best (the in-seed reference of figure 6.4).
    pub first_test_best_in_seed: MeanStd,
    /// Candidates per seed.
    pub candidates: MeanStd,
    /// The verified best's rank by the first test phase, over seeds (mean, and the largest).
    pub best_first_test_rank: MeanStd,
    /// The largest such rank.
    pub best_first_test_rank_max: usize,
    /// Seeds where the verified best is not in the top M of the first test phase (it came from
    /// the top M by search score or was an answer).
    pub best_outside_top_test: usize,
    /// H, the held-out achievable gain, over seeds (absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_gain: Option<MeanStd>,
    /// The re-tests' noise components and the detectable difference (absent for K < 2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseComponents>,
    /// Per compared generator, then the reference series.
    pub rows: Vec<GainRow>,
}

fn gain_row(reports: &[SeedReport], series: Series<'_>) -> GainRow {
    let per_seed: Vec<SeedGain> = reports
        .iter()
        .filter_map(|report| {
            let verification = report.verification.as_ref()?;
            let answer = series.candidate(verification)?;
            Some(SeedGain {
                seed: report.seed,
                candidate: answer,
                answer: verification.test(answer),
                empty: verification.test(verification.empty),
                best: verification.test(verification.best),
                best_train: verification.test(verification.best_train),
                held_out_gain: held_out_gain(verification),
            })
        })
        .collect();
    let gained: Vec<f64> = per_seed.iter().map(|s| s.answer - s.empty).collect();
    let achievable: Vec<f64> = per_seed.iter().map(|s| s.best - s.empty).collect();
    let splits: Vec<GapSplit> = per_seed.iter().map(SeedGain::split).collect();
    let held_out: Option<Vec<f64>> = per_seed.iter().map(|s| s.held_out_gain).collect();
    let held_out_share = held_out
        .filter(|held_out| !held_out.is_empty())
        .map(|held_out| share_interval(&gained, &held_out));
    GainRow {
        series: series.name(),
        share: share_interval(&gained, &achievable),
        seeds: per_seed.len(),
        verified_test: MeanStd::of(per_seed.iter().map(|s| s.answer)),
        gap: mean_interval(&splits.iter().map(|s| s.gap).collect::<Vec<_>>()),
        mismatch: mean_interval(&splits.iter().map(|s| s.mismatch).collect::<Vec<_>>()),
        noise: mean_interval(&splits.iter().map(|s| s.noise).collect::<Vec<_>>()),
        held_out_share,
        per_seed,
    }
}

/// The aggregate over seeds, if the experiment verified (every seed report has a verification).
pub fn aggregate_verification(
    reports: &[SeedReport],
    compared: &[Generator],
    verify: Option<VerifySettings>,
) -> Option<VerificationAggregate> {
    let verify = verify?;
    let verifications: Vec<&SeedVerification> = reports
        .iter()
        .filter_map(|report| report.verification.as_ref())
        .collect();
    if verifications.is_empty() {
        return None;
    }
    let mut names: Vec<String> = compared.iter().map(ToString::to_string).collect();
    // The selection rules' answers (`--rules`), in the order their seeds list them.
    for verification in &verifications {
        for answer in &verification.answers {
            if !names.contains(&answer.generator) {
                names.push(answer.generator.clone());
            }
        }
    }
    let mut series: Vec<Series<'_>> = names.iter().map(|name| Series::Generator(name)).collect();
    series.extend([
        Series::EstimatedBest,
        Series::BestTrain,
        Series::FirstTestBest,
    ]);
    let of = |pick: &dyn Fn(&SeedVerification) -> f64| {
        MeanStd::of(verifications.iter().map(|verification| pick(verification)))
    };
    Some(VerificationAggregate {
        verify_seeds: verify.seeds,
        verify_candidates: verify.candidates,
        best: of(&|v| v.test(v.best)),
        empty: of(&|v| v.test(v.empty)),
        best_train: of(&|v| v.test(v.best_train)),
        first_test_best_in_seed: of(&|v| v.candidates[v.first_test_best].first_test_score),
        candidates: of(&|v| v.candidates.len() as f64),
        best_first_test_rank: of(&|v| v.best_first_test_rank as f64),
        best_first_test_rank_max: verifications
            .iter()
            .map(|v| v.best_first_test_rank)
            .max()
            .unwrap_or(0),
        best_outside_top_test: verifications
            .iter()
            .filter(|v| v.best_first_test_rank > verify.candidates)
            .count(),
        held_out_gain: verifications
            .iter()
            .map(|v| held_out_gain(v))
            .collect::<Option<Vec<f64>>>()
            .map(MeanStd::of),
        noise: noise_components(&verifications),
        rows: series
            .into_iter()
            .map(|series| gain_row(reports, series))
            .collect(),
    })
}

/// The series name of a rule's answer, from the rule's name.
fn rule_series(rule: &str) -> String {
    rule.parse::<SelectionRule>()
        .map_or_else(|_| format!("rule:{rule}"), |rule| rule.series())
}

/// Node indices ranked by `score` (highest first, ties in tree order).
fn ranked(nodes: &[TreeNode], score: impl Fn(&TreeNode) -> f64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..nodes.len()).collect();
    // Stable: ties keep tree order.
    order.sort_by(|&a, &b| score(&nodes[b]).total_cmp(&score(&nodes[a])));
    order
}

fn first_test(node: &TreeNode) -> f64 {
    node.test_score.unwrap_or(f64::NEG_INFINITY)
}

/// The candidates of one seed, in candidate order, each with its roles: each compared
/// generator's answer at the fixed budget, the empty curriculum, the top `m` by the first test
/// phase, the top `m` by search score. Returns (node index, roles).
pub fn select_candidates(
    run: &SeedRun,
    compared: &[Generator],
    fixed_budget: u64,
    m: usize,
) -> Vec<(usize, Vec<String>)> {
    select_candidates_with_rules(run, compared, fixed_budget, m, &[])
}

/// [`select_candidates`], then each selection rule's answer (role `rule:<name>`).
pub fn select_candidates_with_rules(
    run: &SeedRun,
    compared: &[Generator],
    fixed_budget: u64,
    m: usize,
    rules: &[RuleAnswer],
) -> Vec<(usize, Vec<String>)> {
    let mut candidates: Vec<(usize, Vec<String>)> = Vec::new();
    let mut add = |index: usize, role: String| match candidates.iter_mut().find(|c| c.0 == index) {
        Some(candidate) => candidate.1.push(role),
        None => candidates.push((index, vec![role])),
    };
    let index_of = |node: &Curriculum| run.nodes.iter().position(|tree| &tree.node == node);
    for generator in compared {
        let answer = run
            .traces
            .iter()
            .find(|(traced, _)| traced == generator)
            .and_then(|(_, trace)| trace.best_within(fixed_budget))
            .and_then(|point| index_of(&point.node));
        if let Some(index) = answer {
            add(index, generator.to_string());
        }
    }
    if let Some(root) = index_of(&Curriculum::root()) {
        add(root, EMPTY_ROLE.into());
    }
    for (rank, index) in ranked(&run.nodes, first_test)
        .into_iter()
        .take(m)
        .enumerate()
    {
        add(index, format!("test#{}", rank + 1));
    }
    let by_search = ranked(&run.nodes, |node| node.result.score);
    for (rank, index) in by_search.into_iter().take(m).enumerate() {
        add(index, format!("train#{}", rank + 1));
    }
    for answer in rules {
        if let Some(index) = index_of(&answer.node()) {
            add(index, rule_series(&answer.rule));
        }
    }
    candidates
}

/// What verifying a seed needs besides the search context and the seed run.
#[derive(Debug, Clone, Copy)]
pub struct VerifyPlan<'a> {
    /// K and M.
    pub settings: VerifySettings,
    /// The compared generators.
    pub compared: &'a [Generator],
    /// The fixed budget.
    pub fixed_budget: u64,
    /// The store.
    pub store: &'a TestStore,
    /// The selection rules' answers (`--rules`; empty by default): candidates too, with the
    /// rule's series name as role.
    pub rules: &'a [RuleAnswer],
}

/// One re-test or re-scoring to compute: (candidate, kind, j).
type Job = (usize, VerifiedKind, u32);

/// Verifies one seed (after its test phase).
pub async fn verify_seed<E: Evaluator>(
    context: &SearchContext<'_, E>,
    run: &SeedRun,
    plan: &VerifyPlan<'_>,
) -> Result<SeedVerification, ExperimentError> {
    let started = Instant::now();
    let seed = run.seed;
    let namespace = Namespace::of(context.task_set, context.settings, seed);
    let k = plan.settings.seeds;
    let selected = select_candidates_with_rules(
        run,
        plan.compared,
        plan.fixed_budget,
        plan.settings.candidates,
        plan.rules,
    );
    let store = plan.store;
    let store_error = |source| ExperimentError::TestStore { seed, source };
    let kinds = [VerifiedKind::Test, VerifiedKind::Train];
    // scores[candidate][kind][j - 1]
    let mut scores: Vec<[Vec<Option<f64>>; 2]> =
        vec![[vec![None; k as usize], vec![None; k as usize]]; selected.len()];
    let mut jobs: Vec<Job> = Vec::new();
    for (candidate, (index, _)) in selected.iter().enumerate() {
        let node = &run.nodes[*index].node;
        for (slot, &kind) in kinds.iter().enumerate() {
            for j in 1..=k {
                match store
                    .get_verified(namespace, kind, j, node)
                    .map_err(store_error)?
                {
                    Ok(Some(found)) => scores[candidate][slot][j as usize - 1] = Some(found.score),
                    Ok(None) => jobs.push((candidate, kind, j)),
                    Err(reason) => {
                        warn!(seed, node = %node, reason, "invalid verified-score entry recomputed");
                        jobs.push((candidate, kind, j));
                    }
                }
            }
        }
    }
    let from_store = 2 * k as usize * selected.len() - jobs.len();
    let computed = jobs.len();
    if !jobs.is_empty() {
        let mut policies: Vec<Option<Arc<Vec<u8>>>> = vec![None; selected.len()];
        for &(candidate, _, _) in &jobs {
            if policies[candidate].is_some() {
                continue;
            }
            let node = &run.nodes[selected[candidate].0].node;
            policies[candidate] = match context.cache.get(&namespace.key(node), context.task_set)? {
                Lookup::Hit(record) => Some(record.policy),
                _ => {
                    return Err(ExperimentError::NodeMissing {
                        seed,
                        node: node.clone(),
                    })
                }
            };
        }
        let nodes: Vec<Curriculum> = selected
            .iter()
            .map(|(index, _)| run.nodes[*index].node.clone())
            .collect();
        let results = run_jobs(context.evaluator, seed, &nodes, &policies, &jobs).await?;
        for (&(candidate, kind, j), result) in jobs.iter().zip(results) {
            let node = &run.nodes[selected[candidate].0].node;
            store
                .put_verified(namespace, kind, j, node, &result)
                .map_err(store_error)?;
            let slot = kinds.iter().position(|&k| k == kind).expect("a kind");
            scores[candidate][slot][j as usize - 1] = Some(result.score);
        }
        store.flush().map_err(store_error)?;
    }
    let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len() as f64;
    let candidates: Vec<VerifiedCandidate> = selected
        .iter()
        .zip(scores)
        .map(|((index, roles), [test, train])| {
            let tree = &run.nodes[*index];
            let test: Vec<f64> = test.into_iter().map(|s| s.expect("computed")).collect();
            let train: Vec<f64> = train.into_iter().map(|s| s.expect("computed")).collect();
            VerifiedCandidate {
                curriculum: tree.node.tasks().to_vec(),
                roles: roles.clone(),
                search_score: tree.result.score,
                first_test_score: first_test(tree),
                verified_test: mean(&test),
                verified_train: mean(&train),
                test_scores: test,
                train_scores: train,
            }
        })
        .collect();
    let highest = |score: &dyn Fn(&VerifiedCandidate) -> f64| {
        (0..candidates.len())
            .fold(None, |best: Option<usize>, index| match best {
                Some(b) if score(&candidates[b]) >= score(&candidates[index]) => Some(b),
                _ => Some(index),
            })
            .expect("the empty curriculum is a candidate")
    };
    let role = |name: &str| {
        candidates
            .iter()
            .position(|candidate| candidate.roles.iter().any(|role| role == name))
            .expect("a candidate of every reference role")
    };
    let answers = plan
        .compared
        .iter()
        .map(ToString::to_string)
        .chain(plan.rules.iter().map(|answer| rule_series(&answer.rule)))
        .filter_map(|name| {
            let candidate = candidates
                .iter()
                .position(|candidate| candidate.roles.contains(&name))?;
            Some(VerifiedAnswer {
                generator: name,
                candidate,
            })
        })
        .collect();
    let best = highest(&|c| c.verified_test);
    let best_node = &run.nodes[selected[best].0].node;
    let best_first_test_rank = ranked(&run.nodes, first_test)
        .iter()
        .position(|&index| &run.nodes[index].node == best_node)
        .expect("a node of the tree")
        + 1;
    let verification = SeedVerification {
        seeds: k,
        best,
        best_train: highest(&|c| c.verified_train),
        empty: role(EMPTY_ROLE),
        estimated_best: role("train#1"),
        first_test_best: role("test#1"),
        best_first_test_rank,
        answers,
        candidates,
        rules: plan.rules.to_vec(),
        computed,
        from_store,
        seconds: started.elapsed().as_secs_f64(),
    };
    info!(
        seed,
        candidates = verification.candidates.len(),
        verify_seeds = k,
        computed,
        from_store,
        seconds = verification.seconds,
        "verified test scores done"
    );
    Ok(verification)
}

/// Runs the jobs through `evaluator` (the re-tests as test jobs, the re-scorings as evaluations
/// of the root from the candidate's child policy, design.md §8), each kind in one batch; results
/// in job order.
async fn run_jobs<E: Evaluator>(
    evaluator: &E,
    run_seed: u64,
    nodes: &[Curriculum],
    policies: &[Option<Arc<Vec<u8>>>],
    jobs: &[Job],
) -> Result<Vec<VerifiedScore>, ExperimentError> {
    let policy = |candidate: usize| Arc::clone(policies[candidate].as_ref().expect("looked up"));
    let failed = |source| ExperimentError::Verification {
        seed: run_seed,
        source,
    };
    let tests: Vec<TestJob> = jobs
        .iter()
        .filter(|(_, kind, _)| *kind == VerifiedKind::Test)
        .map(|&(candidate, _, j)| TestJob {
            node: nodes[candidate].clone(),
            seed: verify_test_seed(run_seed, j),
            policy: policy(candidate),
        })
        .collect();
    let scorings: Vec<EvaluationJob> = jobs
        .iter()
        .filter(|(_, kind, _)| *kind == VerifiedKind::Train)
        .map(|&(candidate, _, j)| EvaluationJob {
            node: Curriculum::root(),
            seed: verify_train_seed(run_seed, j),
            parent_policy: policy(candidate),
            settings: None,
        })
        .collect();
    let mut tested = evaluator.test(tests).await.map_err(failed)?.into_iter();
    let mut scored = evaluator
        .evaluate(scorings)
        .await
        .map_err(failed)?
        .into_iter();
    Ok(jobs
        .iter()
        .map(|(_, kind, _)| match kind {
            VerifiedKind::Test => {
                let outcome = tested.next().expect("one outcome a test");
                VerifiedScore {
                    score: outcome.score,
                    steps: outcome.steps,
                }
            }
            VerifiedKind::Train => {
                let result = scored.next().expect("one record a scoring").result;
                VerifiedScore {
                    score: result.score,
                    steps: result.source_steps + result.target_steps,
                }
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gain(seed: u64, answer: f64, empty: f64, best: f64, best_train: f64) -> SeedGain {
        SeedGain {
            seed,
            candidate: 0,
            answer,
            empty,
            best,
            best_train,
            held_out_gain: None,
        }
    }

    #[test]
    fn the_share_is_a_ratio_of_sums_and_the_gap_splits_into_mismatch_and_noise() {
        // Seed 1: gained 6 of 10; seed 2: gained 1 of 4 → (6 + 1) / (10 + 4) = 0.5, not the mean
        // of the per-seed shares (0.425).
        let seeds = [
            gain(1, 106.0, 100.0, 110.0, 108.0),
            gain(2, 51.0, 50.0, 54.0, 54.0),
        ];
        assert_eq!(share_of_gain(&seeds), 0.5);
        let split = seeds[0].split();
        assert_eq!(
            (split.gap, split.mismatch, split.noise),
            (4.0, 2.0, 2.0),
            "gap 110 − 106 = mismatch (110 − 108) + noise (108 − 106)"
        );
        // T is the best: no mismatch, the whole gap is noise.
        assert_eq!(seeds[1].split().mismatch, 0.0);
        assert_eq!(seeds[1].split().noise, 3.0);
        // The answer may beat T: negative noise, the split still adds up.
        let beaten = gain(3, 9.0, 0.0, 10.0, 7.0).split();
        assert_eq!(
            (beaten.gap, beaten.mismatch, beaten.noise),
            (1.0, 3.0, -2.0)
        );
        // No achievable gain at all: undefined, not a division by 0.
        assert!(share_of_gain(&[gain(4, 5.0, 5.0, 5.0, 5.0)]).is_nan());
        assert!(share_of_gain(&[]).is_nan());
    }

    #[test]
    fn fresh_seeds_depend_on_run_seed_and_j_and_differ_between_kinds() {
        assert_ne!(verify_test_seed(1, 1), verify_test_seed(1, 2));
        assert_ne!(verify_test_seed(1, 1), verify_test_seed(2, 1));
        assert_ne!(verify_test_seed(1, 1), verify_train_seed(1, 1));
        assert_eq!(verify_test_seed(7, 3), mix_seed(7, 0x7465_7374_7665 + 3));
        assert_eq!(verify_train_seed(7, 3), mix_seed(7, 0x7472_6169_6e76 + 3));
    }
}
