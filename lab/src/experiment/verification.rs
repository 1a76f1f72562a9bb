//! Verifying one seed (design.md §8, "Verified test scores"; `cursus experiment --verify-seeds
//! K`), after its test phase: the candidates are selected — each compared generator's answer at
//! the fixed budget, the empty curriculum, the top M by the first test phase and the top M by
//! search score (ties in tree order), then each selection rule's answer, without duplicates — and
//! each is tested again with the seed's K fresh test seeds and re-scored on the target training
//! tasks with its K fresh training seeds ([`super::seed_verification`]; a re-scoring is §3 step 2
//! alone on the candidate's child policy: the root's evaluation from that policy), on the
//! context's evaluator.
//!
//! Every re-test and re-scoring is kept in the test-phase store ([`super::test_store`], tree
//! `verified`), so a rerun reads them instead of recomputing.

use std::sync::Arc;
use std::time::Instant;

use cursus_common::curriculum::Curriculum;
use tracing::{info, warn};

use super::config::VerifySettings;
use super::error::ExperimentError;
use super::seed_run::{SeedRun, TreeNode};
use super::seed_verification::{
    verify_test_seed, verify_train_seed, SeedVerification, VerifiedAnswer, VerifiedCandidate,
    EMPTY_ROLE,
};
use super::selection_rule::{RuleAnswer, SelectionRule};
use super::test_store::{TestStore, VerifiedKind, VerifiedScore};
use cursus_cache::{Lookup, Namespace};
use cursus_coordinator::driver::SearchContext;
use cursus_coordinator::evaluator::{EvaluationJob, Evaluator, TestJob};
use cursus_search::Generator;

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
