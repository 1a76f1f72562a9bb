//! Verification at the end of a run (`--verify-top N`, design.md §5.2): the search's best is the
//! node with the highest *search* score, and the maximum of many noisy scores is biased upwards
//! (the winner's curse). Verification re-scores the leaders with fresh seeds that selected
//! nothing and answers with the best of them by those scores alone. N = 0 (the default) is
//! design.md §5 unchanged: nothing here runs.
//!
//! The items of §5.2, in order:
//! 1. **Budget** ([`VerificationSettings::reserved`], [`VerificationSettings::search_budget`]):
//!    the search runs with δ − ⌈F·δ⌉; the verification may spend what the search left.
//! 2. **Candidates** ([`candidates`]): the N best committed nodes by search score (ties to the
//!    earlier evaluation), then the root if it is not among them.
//! 3. **Rounds** ([`round_seed`], [`round_job`]): round r scores every candidate once more, as the
//!    root evaluated from the candidate's child policy, with the seed
//!    `mix_seed(run_seed, 0x7665_7269_6679 + r)` shared by all candidates.
//! 4. **Charging** ([`Charging`]): a round starts only if the candidates' search-time target costs
//!    fit in what remains, and is kept only if its actual cost fits; the first that does not fit
//!    ends the verification.
//! 5. **Estimates** ([`Estimate::of`], [`t_975`]): the mean of the kept round scores and its 95 %
//!    Student-t interval (n ≥ 2).
//! 6. **The answer** ([`Ranking`]): the highest verified mean (ties to the better search rank),
//!    compared with the runner-up and with the root by the paired round differences
//!    ([`Comparison`]).
//! 7. **Horizon** ([`Horizon`]): rounds score with the run's settings, or with the test horizon
//!    (E_test episodes on the target training tasks), carried by each round job.
//!
//! Everything above is pure and unit-tested; [`verify`] is the only part that talks to the
//! policy cache and the evaluator. A round's results are pure functions of (policy, seed) and
//! rounds are kept in order, so the verification is the same for any number of workers.
//! Verification scorings are not cached: a resumed run recomputes them, identically.

use std::cmp::Ordering;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

use cursus_common::curriculum::Curriculum;
use cursus_common::rng::mix_seed;
use cursus_common::settings::EvaluationSettings;
use serde::Serialize;
use tracing::info;

use crate::driver::{CommittedNode, SearchContext, SearchOutcome};
use crate::evaluator::{EvaluationJob, Evaluator, EvaluatorError};
use cursus_cache::{CacheError, Lookup, Namespace};
use cursus_common::node_result::{BudgetUnit, CostOverflow, NodeResult};
use cursus_search::SearchSpec;

/// `--verify-share` when none is given.
pub const DEFAULT_SHARE: f64 = 0.2;
/// `--verify-rounds` when none is given.
pub const DEFAULT_ROUNDS: usize = 4;
/// The most candidates `--verify-top` may ask for (more than any tree the shipped domains have
/// committed nodes for; a larger N is the same as all of them).
pub const MAX_TOP: usize = 100_000;
/// The most rounds `--verify-rounds` may ask for.
pub const MAX_ROUNDS: usize = 10_000;
/// Round r's seed is `mix_seed(run_seed, ROUND_SEED_BASE + r)` (design.md §5.2.3): "verify" in
/// ASCII, far from every other value mixed into a run seed.
pub const ROUND_SEED_BASE: u64 = 0x7665_7269_6679;

/// How a verification round scores (§5.2.7, `--verify-horizon`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Horizon {
    /// With the run's settings, as the search scores (the default).
    #[default]
    Search,
    /// With the test horizon: E_test learning episodes per target training task instead of E.
    Test,
}

impl Horizon {
    /// Every horizon, in `--help` order.
    pub const ALL: [Horizon; 2] = [Horizon::Search, Horizon::Test];

    /// The `--verify-horizon` name.
    pub fn name(&self) -> &'static str {
        match self {
            Horizon::Search => "search",
            Horizon::Test => "test",
        }
    }

    /// True for the default (left out of the run id and the results file).
    pub fn is_search(&self) -> bool {
        *self == Horizon::Search
    }

    /// The settings a round job carries: none for the search horizon (the run's), the run's with
    /// `target_episodes = test_episodes` for the test horizon.
    pub fn round_settings(&self, run: &EvaluationSettings) -> Option<EvaluationSettings> {
        match self {
            Horizon::Search => None,
            Horizon::Test => Some(EvaluationSettings {
                target_episodes: run.test_episodes,
                ..run.clone()
            }),
        }
    }
}

impl fmt::Display for Horizon {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Horizon {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        Horizon::ALL
            .into_iter()
            .find(|horizon| horizon.name() == text)
            .ok_or_else(|| format!("unknown horizon `{text}` (known: search, test)"))
    }
}

/// The verification settings of a run: `--verify-top`, `--verify-share`, `--verify-rounds`,
/// `--verify-horizon`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerificationSettings {
    /// N: how many of the search's leaders are verified; 0 = off.
    pub top: usize,
    /// F: the share of a finite budget reserved for the verification, in (0, 1).
    pub share: f64,
    /// R: the most rounds.
    pub rounds: usize,
    /// How rounds score; not serialised when `search` (so a run id without it is unchanged).
    #[serde(skip_serializing_if = "Horizon::is_search")]
    pub horizon: Horizon,
}

impl Default for VerificationSettings {
    fn default() -> Self {
        VerificationSettings::OFF
    }
}

impl VerificationSettings {
    /// No verification (N = 0), with the default share and rounds.
    pub const OFF: VerificationSettings = VerificationSettings {
        top: 0,
        share: DEFAULT_SHARE,
        rounds: DEFAULT_ROUNDS,
        horizon: Horizon::Search,
    };

    /// True when N ≥ 1.
    pub fn is_on(&self) -> bool {
        self.top > 0
    }

    /// §5.2.1: ⌈F·δ⌉, what the search leaves for the verification at least; `None` for an
    /// unlimited budget, 0 when off. The product F·δ is taken in f64 (rounded to the nearest
    /// f64, then ceiled), so a decimal share of a round budget reserves what a reader expects
    /// (0.2 of 1 000 000 is 200 000), and it is at most δ.
    pub fn reserved(&self, budget: Option<u64>) -> Option<u64> {
        let budget = budget?;
        if !self.is_on() {
            return Some(0);
        }
        // `as` saturates; the product of a share below 1 is below δ but may round up to it.
        Some(((self.share * budget as f64).ceil() as u64).min(budget))
    }

    /// §5.2.1: the budget the search runs with, δ − ⌈F·δ⌉ (δ itself when off; unlimited stays
    /// unlimited).
    pub fn search_budget(&self, budget: Option<u64>) -> Option<u64> {
        Some(budget? - self.reserved(budget).unwrap_or(0))
    }
}

/// One candidate of the verification (§5.2.2), as the search left it.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The curriculum.
    pub node: Curriculum,
    /// Its search score (the biased one; not part of its verified mean).
    pub search_score: f64,
    /// Its rank among all committed nodes by search score, from 1 (ties to the earlier
    /// evaluation, as design.md §5's result).
    pub search_rank: usize,
    /// Its commit index in the search.
    pub evaluation: usize,
    /// What scoring it cost in the search, in the budget unit (its target steps or episodes):
    /// what one round is expected to cost for it.
    pub target_cost: u64,
}

/// §5.2.2: the `top` committed nodes with the highest search scores (ties to the earlier
/// evaluation), in that order, then the root if it is not among them. With fewer than `top`
/// committed nodes, all of them; none if nothing was committed.
pub fn candidates(committed: &[CommittedNode], top: usize, unit: BudgetUnit) -> Vec<Candidate> {
    let mut order: Vec<usize> = (0..committed.len()).collect();
    // A stable sort keeps the earlier evaluation first among equal scores.
    order.sort_by(|&a, &b| {
        committed[b]
            .result
            .score
            .total_cmp(&committed[a].result.score)
    });
    let candidate = |rank: usize, index: usize| {
        let node = &committed[index];
        Candidate {
            node: node.node.clone(),
            search_score: node.result.score,
            search_rank: rank + 1,
            evaluation: index,
            target_cost: target_cost(&node.result, unit),
        }
    };
    let mut chosen: Vec<Candidate> = order
        .iter()
        .take(top)
        .enumerate()
        .map(|(rank, &index)| candidate(rank, index))
        .collect();
    if !chosen.iter().any(|candidate| candidate.node.is_empty()) {
        if let Some(rank) = order
            .iter()
            .position(|&index| committed[index].node.is_empty())
        {
            chosen.push(candidate(rank, order[rank]));
        }
    }
    chosen
}

/// A node's target (scoring) cost in `unit`.
fn target_cost(result: &NodeResult, unit: BudgetUnit) -> u64 {
    match unit {
        BudgetUnit::Steps => result.target_steps,
        BudgetUnit::Episodes => result.target_episodes,
    }
}

/// §5.2.3: the seed of round `round` (1 … R), the same for every candidate.
pub fn round_seed(run_seed: u64, round: usize) -> u64 {
    mix_seed(run_seed, ROUND_SEED_BASE.wrapping_add(round as u64))
}

/// §5.2.3: one candidate's job in a round: the root (§3 step 2 alone) evaluated from the
/// candidate's child policy, with the round's seed and the horizon's settings (§5.2.7; `None` =
/// the run's).
pub fn round_job(
    policy: Arc<Vec<u8>>,
    seed: u64,
    settings: Option<EvaluationSettings>,
) -> EvaluationJob {
    EvaluationJob {
        node: Curriculum::root(),
        seed,
        parent_policy: policy,
        settings,
    }
}

/// §5.2.4: what the verification may spend and has spent, in the budget unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Charging {
    /// δ − κ_search; `None` for an unlimited budget.
    available: Option<u64>,
    /// The cost of the kept rounds.
    spent: u64,
}

impl Charging {
    /// The verification's allowance after a search that spent `search_spent` of `budget`.
    pub fn new(budget: Option<u64>, search_spent: u64) -> Self {
        Charging {
            available: budget.map(|budget| budget.saturating_sub(search_spent)),
            spent: 0,
        }
    }

    /// What is left; `None` for an unlimited budget.
    pub fn left(&self) -> Option<u64> {
        self.available.map(|available| available - self.spent)
    }

    /// The cost of the kept rounds.
    pub fn spent(&self) -> u64 {
        self.spent
    }

    /// True if a round whose candidates cost `estimate` in the search may start.
    pub fn may_start(&self, estimate: u64) -> bool {
        self.left().is_none_or(|left| estimate <= left)
    }

    /// Keeps a round that cost `cost` if it fits, charging it: true if kept. (An unlimited budget
    /// keeps every round; a sum past 64 bits is the typed error.)
    pub fn keep(&mut self, cost: u64, unit: BudgetUnit) -> Result<bool, CostOverflow> {
        let total = unit.add(self.spent, cost)?;
        if self.left().is_some_and(|left| cost > left) {
            return Ok(false);
        }
        self.spent = total;
        Ok(true)
    }
}

/// A mean and, for n ≥ 2, its 95 % Student-t interval (§5.2.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The mean of the values.
    pub mean: f64,
    /// mean ± t(0.975, n − 1)·sd/√n (sd the sample standard deviation); `None` for n < 2.
    pub interval: Option<(f64, f64)>,
}

impl Estimate {
    /// The estimate of `values`; `None` for no values.
    pub fn of(values: &[f64]) -> Option<Estimate> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let interval = t_975(n - 1).map(|t| {
            let variance = values
                .iter()
                .map(|value| (value - mean).powi(2))
                .sum::<f64>()
                / (n - 1) as f64;
            let half = t * (variance / n as f64).sqrt();
            (mean - half, mean + half)
        });
        Some(Estimate { mean, interval })
    }

    /// True if the interval excludes 0 (false without an interval).
    pub fn excludes_zero(&self) -> bool {
        self.interval
            .is_some_and(|(low, high)| low > 0.0 || high < 0.0)
    }
}

/// t(0.975, df) for df = 1 … 30 (computed to 9 decimals by integrating the t density).
const T_975: [f64; 30] = [
    12.706_204_736,
    4.302_652_730,
    3.182_446_305,
    2.776_445_105,
    2.570_581_836,
    2.446_911_851,
    2.364_624_252,
    2.306_004_135,
    2.262_157_163,
    2.228_138_852,
    2.200_985_160,
    2.178_812_830,
    2.160_368_656,
    2.144_786_688,
    2.131_449_546,
    2.119_905_299,
    2.109_815_578,
    2.100_922_040,
    2.093_024_054,
    2.085_963_447,
    2.079_613_845,
    2.073_873_068,
    2.068_657_610,
    2.063_898_562,
    2.059_538_553,
    2.055_529_439,
    2.051_830_516,
    2.048_407_142,
    2.045_229_642,
    2.042_272_456,
];

/// The 0.975 quantile of Student's t with `df` degrees of freedom (`None` for df = 0): the table
/// above for df ≤ 30, beyond it the Cornish–Fisher expansion around the normal quantile z
/// (Abramowitz & Stegun 26.7.5, to the ν⁻⁴ term), whose error is below 3·10⁻⁸ from df = 31 on
/// and shrinks as df grows.
pub fn t_975(df: usize) -> Option<f64> {
    match df {
        0 => None,
        1..=30 => Some(T_975[df - 1]),
        _ => {
            /// The 0.975 quantile of the standard normal distribution.
            const Z: f64 = 1.959_963_984_540_054;
            let v = df as f64;
            let g1 = (Z.powi(3) + Z) / 4.0;
            let g2 = (5.0 * Z.powi(5) + 16.0 * Z.powi(3) + 3.0 * Z) / 96.0;
            let g3 = (3.0 * Z.powi(7) + 19.0 * Z.powi(5) + 17.0 * Z.powi(3) - 15.0 * Z) / 384.0;
            let g4 = (79.0 * Z.powi(9) + 776.0 * Z.powi(7) + 1482.0 * Z.powi(5)
                - 1920.0 * Z.powi(3)
                - 945.0 * Z)
                / 92_160.0;
            Some(Z + g1 / v + g2 / v.powi(2) + g3 / v.powi(3) + g4 / v.powi(4))
        }
    }
}

/// §5.2.6: the paired comparison of the answer with another candidate over the kept rounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// The other candidate (an index into [`Verification::candidates`]).
    pub other: usize,
    /// The answer's round scores minus the other's, round by round: their mean and 95 %
    /// interval.
    pub difference: Estimate,
    /// True if the interval excludes 0.
    pub distinguishable: bool,
}

impl Comparison {
    /// Compares `answer`'s round scores with `other`'s (the same kept rounds); `None` without a
    /// kept round.
    pub fn paired(answer: &[f64], other_scores: &[f64], other: usize) -> Option<Comparison> {
        let differences: Vec<f64> = answer
            .iter()
            .zip(other_scores)
            .map(|(a, b)| a - b)
            .collect();
        Estimate::of(&differences).map(|difference| Comparison {
            other,
            difference,
            distinguishable: difference.excludes_zero(),
        })
    }
}

/// §5.2.6: the candidates in answer order, highest verified mean first (ties to the better search
/// rank); with no kept round, in search-rank order (so the first is the search's best).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ranking(pub Vec<usize>);

impl Ranking {
    /// Ranks `candidates`.
    pub fn of(candidates: &[VerifiedCandidate]) -> Ranking {
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        order.sort_by(|&a, &b| {
            let (a, b) = (&candidates[a], &candidates[b]);
            let mean = |candidate: &VerifiedCandidate| candidate.estimate.map(|e| e.mean);
            match (mean(a), mean(b)) {
                (Some(x), Some(y)) => y.total_cmp(&x),
                _ => Ordering::Equal,
            }
            .then(a.candidate.search_rank.cmp(&b.candidate.search_rank))
        });
        Ranking(order)
    }

    /// The answer.
    pub fn answer(&self) -> Option<usize> {
        self.0.first().copied()
    }

    /// The runner-up (the second-highest verified mean).
    pub fn runner_up(&self) -> Option<usize> {
        self.0.get(1).copied()
    }
}

/// A candidate after the verification.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifiedCandidate {
    /// The candidate.
    pub candidate: Candidate,
    /// Its score in each kept round, in round order.
    pub round_scores: Vec<f64>,
    /// Its verified mean and interval (`None` without a kept round).
    pub estimate: Option<Estimate>,
    /// The target steps of its kept rounds.
    pub steps: u64,
    /// The target episodes of its kept rounds.
    pub episodes: u64,
    /// Their cost in the budget unit.
    pub cost: u64,
}

/// What the verification found.
#[derive(Debug, Clone, PartialEq)]
pub struct Verification {
    /// The settings.
    pub settings: VerificationSettings,
    /// ⌈F·δ⌉; `None` for an unlimited budget.
    pub reserved: Option<u64>,
    /// The candidates, in candidate order (§5.2.2).
    pub candidates: Vec<VerifiedCandidate>,
    /// How many rounds were kept.
    pub rounds_kept: usize,
    /// The cost of the kept rounds, in the budget unit.
    pub spent: u64,
    /// The answer (an index into `candidates`); `None` if nothing was committed.
    pub answer: Option<usize>,
    /// The answer against the runner-up.
    pub versus_runner_up: Option<Comparison>,
    /// The answer against the root (`None` when the answer is the root).
    pub versus_empty: Option<Comparison>,
}

impl Verification {
    /// The answer's candidate.
    pub fn answer(&self) -> Option<&VerifiedCandidate> {
        self.answer.map(|index| &self.candidates[index])
    }

    /// Builds the verification's end from its candidates and the kept rounds' results (one row
    /// per kept round, one result per candidate in candidate order).
    pub fn conclude(
        settings: VerificationSettings,
        reserved: Option<u64>,
        candidates: Vec<Candidate>,
        rounds: &[Vec<NodeResult>],
        unit: BudgetUnit,
    ) -> Verification {
        let candidates: Vec<VerifiedCandidate> = candidates
            .into_iter()
            .enumerate()
            .map(|(index, candidate)| {
                let results: Vec<&NodeResult> = rounds.iter().map(|round| &round[index]).collect();
                let round_scores: Vec<f64> = results.iter().map(|result| result.score).collect();
                VerifiedCandidate {
                    candidate,
                    estimate: Estimate::of(&round_scores),
                    round_scores,
                    steps: saturating_sum(results.iter().map(|result| result.target_steps)),
                    episodes: saturating_sum(results.iter().map(|result| result.target_episodes)),
                    cost: saturating_sum(results.iter().map(|result| cost_in(result, unit))),
                }
            })
            .collect();
        let ranking = Ranking::of(&candidates);
        let answer = ranking.answer();
        let compare = |other: usize| {
            let answer = &candidates[answer.expect("a candidate to compare with")];
            Comparison::paired(&answer.round_scores, &candidates[other].round_scores, other)
        };
        let versus_runner_up = ranking.runner_up().and_then(compare);
        let versus_empty = candidates
            .iter()
            .position(|candidate| candidate.candidate.node.is_empty())
            .filter(|&root| Some(root) != answer)
            .and_then(compare);
        Verification {
            settings,
            reserved,
            spent: saturating_sum(candidates.iter().map(|candidate| candidate.cost)),
            candidates,
            rounds_kept: rounds.len(),
            answer,
            versus_runner_up,
            versus_empty,
        }
    }
}

/// The sum of `values`, saturating: the kept rounds' cost in the budget unit was summed with
/// checked arithmetic in [`verify`] already (so it never saturates); the other unit's counts of
/// validated results (each at most 2^53) are only reported.
fn saturating_sum(values: impl Iterator<Item = u64>) -> u64 {
    values.fold(0, u64::saturating_add)
}

/// A result's cost in `unit`, unchecked: for results whose sum [`verify`] checked already.
fn cost_in(result: &NodeResult, unit: BudgetUnit) -> u64 {
    match unit {
        BudgetUnit::Steps => result.step_cost(),
        BudgetUnit::Episodes => result.episode_cost(),
    }
}

/// Why a verification failed.
#[derive(Debug, thiserror::Error)]
pub enum VerificationError {
    /// The cache failed.
    #[error("verification: {0}")]
    Cache(#[from] CacheError),
    /// A candidate's child policy is not (or no longer validly) in the policy cache.
    #[error("verification: the child policy of candidate {0} is not in the policy cache")]
    PolicyMissing(String),
    /// The evaluator failed.
    #[error("verification: {0}")]
    Evaluator(#[from] EvaluatorError),
    /// An evaluator returned numbers out of bounds for a candidate.
    #[error("verification round {round}: candidate {candidate}: the evaluation returned an invalid result: {source}")]
    InvalidResult {
        /// The round.
        round: usize,
        /// The candidate's label.
        candidate: String,
        /// The field and why.
        source: cursus_common::node_result::InvalidResult,
    },
    /// A cost sum does not fit in 64 bits.
    #[error("verification: {0}")]
    CostOverflow(#[from] CostOverflow),
}

/// One verification round as it ends, for progress displays (the status line, the bar).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RoundReport {
    /// The round, 1 … R.
    pub round: usize,
    /// R, the most rounds.
    pub rounds: usize,
    /// Whether it was kept (§5.2.4).
    pub kept: bool,
    /// What the search and the kept rounds have spent so far, in the budget unit.
    pub spent: u64,
}

/// Runs the verification (§5.2) after the search of `spec` (its `budget` the whole δ) ended in
/// `outcome`: candidates, rounds on `context`'s evaluator, charging, estimates and the answer.
/// Logs a `verification round` line per round and a `verification finished` line; `on_round`
/// sees each round that ran.
pub async fn verify<E: Evaluator>(
    context: &SearchContext<'_, E>,
    settings: VerificationSettings,
    spec: &SearchSpec,
    outcome: &SearchOutcome,
    mut on_round: impl FnMut(RoundReport),
) -> Result<Verification, VerificationError> {
    let task_set = context.task_set;
    let unit = spec.unit;
    let chosen = candidates(&outcome.committed, settings.top, unit);
    let namespace = Namespace::of(task_set, context.settings, spec.run_seed);
    let mut policies = Vec::with_capacity(chosen.len());
    for candidate in &chosen {
        match context
            .cache
            .get(&namespace.key(&candidate.node), task_set)?
        {
            Lookup::Hit(record) => policies.push(record.policy),
            _ => {
                return Err(VerificationError::PolicyMissing(
                    task_set.label(&candidate.node),
                ))
            }
        }
    }
    let reserved = settings.reserved(spec.budget);
    let mut charging = Charging::new(spec.budget, outcome.spent());
    let round_settings = settings.horizon.round_settings(context.settings);
    info!(
        run = context.run_id,
        candidates = chosen.len(),
        rounds = settings.rounds,
        horizon = settings.horizon.name(),
        reserved,
        available = charging.left(),
        "verification started"
    );
    let estimate = chosen.iter().fold(0u64, |sum, candidate| {
        sum.saturating_add(candidate.target_cost)
    });
    let mut kept: Vec<Vec<NodeResult>> = Vec::new();
    for round in 1..=settings.rounds {
        if chosen.is_empty() {
            break;
        }
        if !charging.may_start(estimate) {
            info!(
                run = context.run_id,
                round,
                estimate,
                left = charging.left(),
                kept = false,
                "verification round not started: its expected cost does not fit"
            );
            break;
        }
        let seed = round_seed(spec.run_seed, round);
        let jobs = policies
            .iter()
            .map(|policy| round_job(policy.clone(), seed, round_settings.clone()))
            .collect();
        let records = context.evaluator.evaluate(jobs).await?;
        let mut cost = 0u64;
        for (candidate, record) in chosen.iter().zip(&records) {
            record
                .result
                .validate()
                .map_err(|source| VerificationError::InvalidResult {
                    round,
                    candidate: task_set.label(&candidate.node),
                    source,
                })?;
            cost = unit.add(cost, record.result.cost(unit)?)?;
        }
        let keep = charging.keep(cost, unit)?;
        info!(
            run = context.run_id,
            round,
            cost,
            kept = keep,
            spent = charging.spent(),
            left = charging.left(),
            "verification round"
        );
        on_round(RoundReport {
            round,
            rounds: settings.rounds,
            kept: keep,
            spent: outcome.spent().saturating_add(charging.spent()),
        });
        if !keep {
            break;
        }
        kept.push(records.into_iter().map(|record| record.result).collect());
    }
    let verification = Verification::conclude(settings, reserved, chosen, &kept, unit);
    let answer = verification.answer();
    info!(
        run = context.run_id,
        answer = answer.map(|answer| task_set.label(&answer.candidate.node)),
        mean = answer.and_then(|answer| answer.estimate.map(|estimate| estimate.mean)),
        rounds = verification.rounds_kept,
        spent = verification.spent,
        distinguishable_from_runner_up = verification
            .versus_runner_up
            .map(|comparison| comparison.distinguishable),
        distinguishable_from_empty = verification
            .versus_empty
            .map(|comparison| comparison.distinguishable),
        "verification finished"
    );
    Ok(verification)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(tasks: &[u16]) -> Curriculum {
        Curriculum::from_tasks(tasks.to_vec()).unwrap()
    }

    fn committed(nodes: &[(&[u16], f64)]) -> Vec<CommittedNode> {
        let mut cumulative = 0;
        nodes
            .iter()
            .map(|&(tasks, score)| {
                let result = NodeResult {
                    score,
                    source_steps: if tasks.is_empty() { 0 } else { 7 },
                    target_steps: 10 + tasks.len() as u64,
                    target_episodes: 2,
                    ..NodeResult::default()
                };
                cumulative += result.step_cost();
                CommittedNode {
                    node: node(tasks),
                    result,
                    cost: result.step_cost(),
                    cumulative_cost: cumulative,
                    from_cache: false,
                }
            })
            .collect()
    }

    #[test]
    fn the_test_horizon_changes_only_the_target_episodes_and_search_is_left_out_of_files() {
        use cursus_common::registry::DomainKind;
        let run = EvaluationSettings::default_for(DomainKind::KeyCorridor);
        assert_eq!(Horizon::Search.round_settings(&run), None);
        let test = Horizon::Test.round_settings(&run).unwrap();
        assert_eq!(test.target_episodes, run.test_episodes);
        assert_eq!(
            EvaluationSettings {
                target_episodes: run.target_episodes,
                ..test
            },
            run
        );
        assert_eq!("test".parse::<Horizon>(), Ok(Horizon::Test));
        assert_eq!(
            "tests".parse::<Horizon>(),
            Err("unknown horizon `tests` (known: search, test)".to_string())
        );
        let on = VerificationSettings {
            top: 3,
            ..VerificationSettings::OFF
        };
        assert_eq!(
            serde_json::to_string(&on).unwrap(),
            r#"{"top":3,"share":0.2,"rounds":4}"#
        );
        let at_test = VerificationSettings {
            horizon: Horizon::Test,
            ..on
        };
        assert_eq!(
            serde_json::to_string(&at_test).unwrap(),
            r#"{"top":3,"share":0.2,"rounds":4,"horizon":"test"}"#
        );
    }

    #[test]
    fn the_reserve_is_the_ceiling_of_the_share_and_off_reserves_nothing() {
        let on = VerificationSettings {
            top: 3,
            ..VerificationSettings::OFF
        };
        assert_eq!(on.reserved(Some(1_000_000)), Some(200_000));
        assert_eq!(on.search_budget(Some(1_000_000)), Some(800_000));
        // ⌈0.2 · 7⌉ = ⌈1.4⌉ = 2.
        assert_eq!(on.reserved(Some(7)), Some(2));
        assert_eq!(on.search_budget(Some(7)), Some(5));
        assert_eq!(on.reserved(Some(0)), Some(0));
        assert_eq!(on.reserved(None), None);
        assert_eq!(on.search_budget(None), None);
        // Near the edges: the reserve is at most δ, and a huge δ does not overflow.
        let nearly_all = VerificationSettings {
            share: 0.999_999_9,
            ..on
        };
        assert_eq!(nearly_all.reserved(Some(3)), Some(3));
        assert_eq!(nearly_all.search_budget(Some(3)), Some(0));
        let half = VerificationSettings { share: 0.5, ..on };
        assert_eq!(half.reserved(Some(u64::MAX)), Some(1 << 63));
        assert_eq!(half.search_budget(Some(u64::MAX)), Some((1 << 63) - 1));
        let off = VerificationSettings::OFF;
        assert_eq!(off.search_budget(Some(1_000_000)), Some(1_000_000));
        assert_eq!(off.reserved(Some(1_000_000)), Some(0));
    }

    #[test]
    fn candidates_are_the_top_by_score_ties_to_the_earlier_then_the_root() {
        let nodes = committed(&[
            (&[], 1.0),
            (&[0], 5.0),
            (&[1], 9.0),
            (&[2], 5.0),
            (&[1, 0], 9.0),
            (&[1, 2], 3.0),
        ]);
        let chosen = candidates(&nodes, 3, BudgetUnit::Steps);
        let picked: Vec<(Curriculum, usize, usize)> = chosen
            .iter()
            .map(|c| (c.node.clone(), c.search_rank, c.evaluation))
            .collect();
        assert_eq!(
            picked,
            vec![
                (node(&[1]), 1, 2),
                (node(&[1, 0]), 2, 4),
                (node(&[0]), 3, 1),
                // The root, ranked last of all six by its search score.
                (Curriculum::root(), 6, 0),
            ]
        );
        assert_eq!(chosen[1].target_cost, 12);
        assert_eq!(
            candidates(&nodes, 3, BudgetUnit::Episodes)[0].target_cost,
            2
        );
        // The root among the top is not added twice; fewer nodes than N gives all of them.
        let few = committed(&[(&[], 4.0), (&[0], 2.0)]);
        let chosen = candidates(&few, 5, BudgetUnit::Steps);
        assert_eq!(
            chosen.iter().map(|c| c.node.clone()).collect::<Vec<_>>(),
            vec![Curriculum::root(), node(&[0])]
        );
        assert!(candidates(&[], 3, BudgetUnit::Steps).is_empty());
    }

    #[test]
    fn round_seeds_are_fresh_and_shared() {
        assert_eq!(round_seed(1, 1), mix_seed(1, 0x7665_7269_6679 + 1));
        assert_ne!(round_seed(1, 1), round_seed(1, 2));
        assert_ne!(round_seed(1, 1), round_seed(2, 1));
        let job = round_job(Arc::new(vec![1, 2, 3]), round_seed(1, 1), None);
        assert!(job.node.is_empty());
        assert_eq!(*job.parent_policy, vec![1, 2, 3]);
    }

    #[test]
    fn a_round_starts_only_if_its_estimate_fits_and_is_kept_only_if_its_cost_fits() {
        // δ = 100, the search spent 70: 30 left.
        let mut charging = Charging::new(Some(100), 70);
        assert!(charging.may_start(30));
        assert!(!charging.may_start(31));
        assert_eq!(charging.keep(12, BudgetUnit::Steps), Ok(true));
        assert_eq!((charging.spent(), charging.left()), (12, Some(18)));
        // Estimated to fit, but cost more than is left: dropped and not charged.
        assert!(charging.may_start(15));
        assert_eq!(charging.keep(19, BudgetUnit::Steps), Ok(false));
        assert_eq!((charging.spent(), charging.left()), (12, Some(18)));
        assert_eq!(charging.keep(18, BudgetUnit::Steps), Ok(true));
        assert_eq!(charging.left(), Some(0));
        assert!(!charging.may_start(1));
        // Unlimited: every round starts and is kept; a sum past 64 bits is an error.
        let mut unlimited = Charging::new(None, 5);
        assert!(unlimited.may_start(u64::MAX));
        assert_eq!(unlimited.keep(u64::MAX, BudgetUnit::Steps), Ok(true));
        assert!(unlimited.keep(1, BudgetUnit::Steps).is_err());
        // A search that overspent (it cannot) leaves nothing rather than wrapping.
        assert_eq!(Charging::new(Some(5), 9).left(), Some(0));
    }

    #[test]
    fn t_quantiles_match_known_values() {
        assert_eq!(t_975(0), None);
        for (df, want) in [
            (1, 12.706_204_736),
            (2, 4.302_652_730),
            (3, 3.182_446_305),
            (4, 2.776_445_105),
            (10, 2.228_138_852),
            (30, 2.042_272_456),
            (31, 2.039_513_446),
            (40, 2.021_075_390),
            (60, 2.000_297_822),
            (120, 1.979_930_405),
            (1000, 1.962_339_081),
        ] {
            let got = t_975(df).unwrap();
            assert!((got - want).abs() < 1e-7, "df {df}: {got} vs {want}");
        }
        // Decreasing towards the normal quantile.
        let values: Vec<f64> = (1..200).map(|df| t_975(df).unwrap()).collect();
        assert!(values.windows(2).all(|pair| pair[1] < pair[0]));
        assert!(t_975(1_000_000).unwrap() - 1.959_963_984 < 1e-5);
    }

    #[test]
    fn estimates_are_means_with_t_intervals() {
        assert_eq!(Estimate::of(&[]), None);
        let one = Estimate::of(&[3.0]).unwrap();
        assert_eq!((one.mean, one.interval), (3.0, None));
        assert!(!one.excludes_zero());
        // 1, 2, 3, 4: mean 2.5, sd √(5/3), t(0.975, 3) = 3.182446305.
        let four = Estimate::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        let half = 3.182_446_305 * (5.0f64 / 3.0).sqrt() / 2.0;
        let (low, high) = four.interval.unwrap();
        assert_eq!(four.mean, 2.5);
        assert!((low - (2.5 - half)).abs() < 1e-9 && (high - (2.5 + half)).abs() < 1e-9);
        assert!(four.excludes_zero());
        assert!(!Estimate::of(&[-1.0, 1.0, 2.0]).unwrap().excludes_zero());
    }

    #[test]
    fn paired_intervals_are_over_round_differences() {
        // Large scores that move together: the difference is small but steady.
        let answer = [100.0, 200.0, 150.0, 120.0];
        let other = [99.0, 198.5, 149.0, 119.5];
        let comparison = Comparison::paired(&answer, &other, 1).unwrap();
        assert_eq!(comparison.other, 1);
        assert!((comparison.difference.mean - 1.0).abs() < 1e-12);
        assert!(comparison.distinguishable, "{comparison:?}");
        // Unpaired, the same scores' intervals overlap completely.
        let (a, b) = (
            Estimate::of(&answer).unwrap(),
            Estimate::of(&other).unwrap(),
        );
        assert!(a.interval.unwrap().0 < b.interval.unwrap().1);
        // A difference that changes sign is not distinguishable; one round has no interval.
        let mixed = Comparison::paired(&[1.0, 2.0, 3.0], &[2.0, 1.0, 3.5], 2).unwrap();
        assert!(!mixed.distinguishable);
        let single = Comparison::paired(&[5.0], &[1.0], 0).unwrap();
        assert_eq!(single.difference.interval, None);
        assert!(!single.distinguishable);
        assert_eq!(Comparison::paired(&[], &[], 0), None);
    }

    fn result(score: f64, steps: u64) -> NodeResult {
        NodeResult {
            score,
            target_steps: steps,
            target_episodes: 1,
            ..NodeResult::default()
        }
    }

    #[test]
    fn the_answer_is_the_highest_verified_mean_ties_to_the_better_search_rank() {
        let nodes = committed(&[(&[], 1.0), (&[0], 9.0), (&[1], 8.0), (&[2], 7.0)]);
        let chosen = candidates(&nodes, 3, BudgetUnit::Steps);
        // Candidates: [0] (rank 1), [1] (rank 2), [2] (rank 3), root (rank 4).
        let rounds = vec![
            vec![
                result(5.0, 10),
                result(7.0, 10),
                result(7.0, 10),
                result(1.0, 10),
            ],
            vec![
                result(6.0, 10),
                result(8.0, 10),
                result(8.0, 10),
                result(2.0, 10),
            ],
        ];
        let settings = VerificationSettings {
            top: 3,
            ..VerificationSettings::OFF
        };
        let verification = Verification::conclude(
            settings,
            Some(100),
            chosen.clone(),
            &rounds,
            BudgetUnit::Steps,
        );
        // [1] and [2] tie on 7.5: [1] has the better search rank.
        assert_eq!(verification.answer, Some(1));
        assert_eq!(verification.answer().unwrap().candidate.node, node(&[1]));
        let runner_up = verification.versus_runner_up.unwrap();
        assert_eq!(runner_up.other, 2);
        assert_eq!(runner_up.difference.mean, 0.0);
        assert!(!runner_up.distinguishable);
        let empty = verification.versus_empty.unwrap();
        assert_eq!(empty.other, 3);
        // Differences 6 and 6: a zero-width interval around 6.
        assert_eq!(empty.difference.mean, 6.0);
        assert!(empty.distinguishable);
        assert_eq!(verification.rounds_kept, 2);
        assert_eq!(verification.spent, 80);
        assert_eq!(verification.candidates[0].round_scores, vec![5.0, 6.0]);
        assert_eq!(
            (
                verification.candidates[0].steps,
                verification.candidates[0].cost
            ),
            (20, 20)
        );
        // No kept round: the search's best, nothing compared.
        let none = Verification::conclude(settings, Some(100), chosen, &[], BudgetUnit::Steps);
        assert_eq!(none.answer, Some(0));
        assert_eq!((none.versus_runner_up, none.versus_empty), (None, None));
        assert_eq!((none.rounds_kept, none.spent), (0, 0));
        // The root as the answer is not compared with itself.
        let root_wins = Verification::conclude(
            settings,
            None,
            candidates(&committed(&[(&[], 1.0), (&[0], 2.0)]), 1, BudgetUnit::Steps),
            &[vec![result(1.0, 1), result(3.0, 1)]],
            BudgetUnit::Episodes,
        );
        assert!(root_wins.answer().unwrap().candidate.node.is_empty());
        assert_eq!(root_wins.versus_empty, None);
        assert_eq!(root_wins.versus_runner_up.unwrap().other, 0);
        assert_eq!(root_wins.spent, 2);
    }
}
