//! The configuration of `cursus experiment`: the run settings it shares with `cursus run`
//! ([`RunOptions`]: domain, tasks, sources, max length, workers, cache, evaluation settings) plus
//! its own [`ExperimentOptions`] (seeds, generators, budget grid, fixed budget, output directory),
//! resolved into one validated [`ExperimentConfig`].
//!
//! Defaults (design.md §8): seeds 1-5; all 25 generators; the budget unit is episodes for Block Dude
//! (its fixed budget, 200 000, is in episodes, design.md §1) and steps otherwise; the grid is 20 points
//! evenly spaced up to the full tree's cost (the largest over seeds), plus the fixed budget.

use std::path::PathBuf;

use cursus_common::config_file::InvalidField;
use cursus_common::registry::DomainKind;
use cursus_common::task_set::hex;
use serde::Serialize;
use sha2::{Digest, Sha256};

use cursus_common::node_result::BudgetUnit;
use cursus_coordinator::run_config::{
    default_budget, parse_budget, ConfigError, RunConfig, RunOptions,
};
use cursus_search::Generator;

use super::selection_rule::{parse_rules, SelectionRule};

/// Points of the default budget grid (evenly spaced up to the full tree's cost).
pub const DEFAULT_GRID_POINTS: usize = 20;

/// The generators compared in figures 6.5–6.8 and Table 6.1 unless `--compare` says otherwise:
/// the dissertation's pick and its two baselines as Table 6.1 names them, then the Narvekar
/// baseline as the chapter-6 text names it (`PolicyChangeLazyDFS`, §6.5.1).
pub const DEFAULT_COMPARED_GENERATORS: [&str; 4] = [
    "SourceTaskUtilityLazyDFS",
    "RegretBeamSearch",
    "PolicyChangeDFS",
    "PolicyChangeLazyDFS",
];

/// N of the jumpstart metric (Eq. 3.2: the mean return of the first N target episodes) unless
/// `--jumpstart-episodes` says otherwise; the dissertation does not state its N.
pub const DEFAULT_JUMPSTART_EPISODES: u32 = 10;

/// M of the verified test scores (design.md §8) unless `--verify-candidates` says otherwise: the
/// top M curricula by the first test phase and the top M by search score are verified
/// (`docs/experiments.md` says why 20).
pub const DEFAULT_VERIFY_CANDIDATES: usize = 20;

/// The experiment's own options, as given (`None` = default): the flags of `cursus experiment`
/// beyond the run settings it shares with `cursus run` (each doc line is the flag's `--help`).
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
#[command(next_help_heading = cursus_common::help_heading::EXPERIMENT)]
pub struct ExperimentOptions {
    /// Run seeds: `1-10`, `1,2,3` or a mix [default: 1-5].
    #[arg(long)]
    pub seeds: Option<String>,
    /// `all` or comma-separated generator names [default: all].
    #[arg(long)]
    pub generators: Option<String>,
    /// Generators of figures 6.5–6.8 and Table 6.1 [default: SourceTaskUtilityLazyDFS,RegretBeamSearch,PolicyChangeDFS,PolicyChangeLazyDFS].
    #[arg(long)]
    pub compare: Option<String>,
    /// Budget grid, comma separated (suffix k, M, G allowed) [default: 20 points up to the tree's cost].
    #[arg(long)]
    pub budgets: Option<String>,
    /// Fixed budget of the learning curves [default: Block Dude 200k, KeyCorridor 80M].
    #[arg(long)]
    pub fixed_budget: Option<String>,
    /// Output directory; default `.cursus/experiments/<domain>-<id>` (the help says the same;
    /// rustdoc would read its brackets as HTML).
    #[arg(
        long,
        help = "Output directory [default: .cursus/experiments/<domain>-<id>]"
    )]
    pub output: Option<PathBuf>,
    /// N of the jumpstart metric (mean return of the first N test episodes) [default: 10].
    #[arg(long)]
    pub jumpstart_episodes: Option<u32>,
    /// K of the verified test scores: fresh test seeds (and training re-scorings) per verified curriculum; 0 = off [default: 0].
    #[arg(long)]
    pub verify_seeds: Option<u32>,
    /// M of the verified test scores: the top M by the first test phase and the top M by search score are verified [default: 20].
    #[arg(long)]
    pub verify_candidates: Option<usize>,
    /// Selection rules compared with SourceTaskUtilityLazyDFS by verified test score (needs --verify-seeds): verified, verified-test-horizon, verified-fresh-targets (KeyCorridor) [default: none].
    #[arg(long)]
    pub rules: Option<String>,
    /// Seeds run at once, their jobs sharing the evaluator (more keep more workers of --listen busy); the outputs do not depend on it [default: 1] [range: 1..=64].
    #[arg(long)]
    pub seeds_in_flight: Option<usize>,
}

/// The verified test scores (design.md §8, "Verified test scores"): K fresh seeds, M candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct VerifySettings {
    /// K: fresh test seeds (and fresh training re-scorings) per candidate.
    pub seeds: u32,
    /// M: the top M by the first test phase and the top M by search score are candidates.
    pub candidates: usize,
}

/// The budget grid: given, or derived from the evaluated trees.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BudgetGrid {
    /// Exactly these budgets.
    Given(Vec<u64>),
    /// `points` budgets evenly spaced up to the largest full-tree cost over the seeds.
    EvenlySpaced {
        /// How many.
        points: usize,
    },
}

impl BudgetGrid {
    /// The grid's budgets once the largest full-tree cost is known: k·cost/points for k = 1..points
    /// (rounded up), or the given list; sorted, without duplicates.
    pub fn budgets(&self, largest_tree_cost: u64) -> Vec<u64> {
        let mut budgets = match self {
            BudgetGrid::Given(budgets) => budgets.clone(),
            BudgetGrid::EvenlySpaced { points } => (1..=*points as u64)
                .map(|k| (largest_tree_cost as u128 * k as u128).div_ceil(*points as u128) as u64)
                .collect(),
        };
        budgets.sort_unstable();
        budgets.dedup();
        budgets
    }
}

/// The most seeds `--seeds-in-flight` runs at once (each holds one batch of policies in memory).
pub const MAX_SEEDS_IN_FLIGHT: usize = 64;

/// A validated experiment configuration.
#[derive(Debug, Clone)]
pub struct ExperimentConfig {
    /// Task set, settings, budget unit, max length, workers, cache directory (its generator,
    /// budget, seed and output are not used).
    pub run: RunConfig,
    /// The run seeds, in the order given, without duplicates.
    pub seeds: Vec<u64>,
    /// Every generator replayed (the requested ones plus the compared ones), in `Generator::all()` order.
    pub generators: Vec<Generator>,
    /// The generators of figures 6.5–6.8 and Table 6.1, in the order given.
    pub compared: Vec<Generator>,
    /// The budget grid of the utility-vs-budget figures (the fixed budget is added to it).
    pub grid: BudgetGrid,
    /// The fixed budget of the learning-curve figures.
    pub fixed_budget: u64,
    /// The output directory.
    pub output_dir: PathBuf,
    /// N of the jumpstart metric (first N test episodes).
    pub jumpstart_episodes: u32,
    /// The verified test scores; `None` when `--verify-seeds` is 0 (the default: off).
    pub verify: Option<VerifySettings>,
    /// The selection rules of `--rules` (design.md §5.2, §8); empty by default.
    pub rules: Vec<SelectionRule>,
    /// A reproducible id of the experiment's settings.
    pub id: String,
    /// Seeds run at once (not part of the id: the outputs do not depend on it).
    pub seeds_in_flight: usize,
}

impl ExperimentConfig {
    /// Applies the defaults and validates. `run` may leave the budget unit unset: the default is
    /// episodes for Block Dude and steps otherwise.
    pub fn resolve(run: RunOptions, options: ExperimentOptions) -> Result<Self, ConfigError> {
        Self::resolve_with(run, options, false)
    }

    /// [`ExperimentConfig::resolve`] for an experiment served to workers (`--listen`), which may
    /// be of an external domain: its workers evaluate it.
    pub fn resolve_served(
        run: RunOptions,
        options: ExperimentOptions,
    ) -> Result<Self, ConfigError> {
        Self::resolve_with(run, options, true)
    }

    fn resolve_with(
        run: RunOptions,
        options: ExperimentOptions,
        served: bool,
    ) -> Result<Self, ConfigError> {
        let invalid = |field: &'static str, reason: String| {
            ConfigError::Invalid(InvalidField { field, reason })
        };
        // A run file's verification keys (design.md §5.2) would be silently ignored here: every
        // generator is replayed against the seed's tree, and the experiment's own re-scoring is
        // `--verify-seeds` (design.md §8).
        for (field, given) in [
            ("verify-top", run.verify_top.is_some()),
            ("verify-share", run.verify_share.is_some()),
            ("verify-rounds", run.verify_rounds.is_some()),
            ("verify-horizon", run.verify_horizon.is_some()),
        ] {
            if given {
                return Err(invalid(
                    field,
                    "cursus experiment does not verify single runs (design.md §5.2); its verified test scores are --verify-seeds (design.md §8): remove the key from the run file".into(),
                ));
            }
        }
        let domain_name = run.domain.clone().unwrap_or_else(|| "blockdude".into());
        let budget_unit = run.budget_unit.clone().or_else(|| {
            (DomainKind::from_name(&domain_name) == Some(DomainKind::BlockDude))
                .then(|| "episodes".to_string())
        });
        let run = RunConfig::resolve(RunOptions {
            budget_unit,
            budget: Some("unlimited".into()),
            ..run
        })?;
        // Before anything starts: an external domain's nodes are evaluated by its workers, which
        // an experiment on this process's threads cannot reach (it failed at the first node).
        if !served && !run.task_set.kind.domain().evaluated_in_process() {
            let domain = run.task_set.served_domain();
            return Err(invalid(
                "domain",
                format!(
                    "`{}` (version {}) is evaluated by the workers that declare it, and without --listen cursus experiment evaluates on this process's threads: add `--listen HOST:PORT` (and the coordinator's token) and start your workers against it (docs/external-tasks.md)",
                    domain.name, domain.version
                ),
            ));
        }
        let seeds = parse_seeds(options.seeds.as_deref().unwrap_or("1-5"))
            .map_err(|reason| invalid("seeds", reason))?;
        let requested = parse_generators(options.generators.as_deref().unwrap_or("all"))
            .map_err(|reason| invalid("generators", reason))?;
        let compared = match options.compare.as_deref() {
            Some(text) => parse_generators(text),
            None => parse_generators(&DEFAULT_COMPARED_GENERATORS.join(",")),
        }
        .map_err(|reason| invalid("compare", reason))?;
        let generators: Vec<Generator> = Generator::all()
            .into_iter()
            .filter(|generator| requested.contains(generator) || compared.contains(generator))
            .collect();
        let grid = match options.budgets.as_deref() {
            None => BudgetGrid::EvenlySpaced {
                points: DEFAULT_GRID_POINTS,
            },
            Some(text) => BudgetGrid::Given(
                parse_budget_list(text).map_err(|reason| invalid("budgets", reason))?,
            ),
        };
        let fixed_budget = match options.fixed_budget.as_deref() {
            None => default_fixed_budget(run.task_set.kind),
            Some(text) => parse_budget(text)
                .map_err(|reason| invalid("fixed-budget", reason))?
                .ok_or_else(|| {
                    invalid("fixed-budget", "must be a number, not `unlimited`".into())
                })?,
        };
        let jumpstart_episodes = options
            .jumpstart_episodes
            .unwrap_or(DEFAULT_JUMPSTART_EPISODES);
        if jumpstart_episodes == 0 {
            return Err(invalid(
                "jumpstart-episodes",
                "must be at least 1 (the jumpstart is the mean return of the first N episodes)"
                    .into(),
            ));
        }
        let verify_seeds = options.verify_seeds.unwrap_or(0);
        let verify_candidates = options
            .verify_candidates
            .unwrap_or(DEFAULT_VERIFY_CANDIDATES);
        if verify_candidates == 0 {
            return Err(invalid(
                "verify-candidates",
                "must be at least 1 (the top M curricula of each phase are verified)".into(),
            ));
        }
        let verify = (verify_seeds > 0).then_some(VerifySettings {
            seeds: verify_seeds,
            candidates: verify_candidates,
        });
        if verify.is_some() && run.task_set.kind == DomainKind::Synthetic {
            return Err(invalid(
                "verify-seeds",
                "the synthetic domain has no target test tasks to verify on".into(),
            ));
        }
        let rules = parse_rules(options.rules.as_deref().unwrap_or("none"))
            .map_err(|reason| invalid("rules", reason))?;
        if !rules.is_empty() && verify.is_none() {
            return Err(invalid(
                "rules",
                "needs --verify-seeds K >= 1 (a rule is compared by the verified test score of its answer)"
                    .into(),
            ));
        }
        if rules.contains(&SelectionRule::VerifiedFreshTargets)
            && run.task_set.tasks.with_fresh_target_training(0).is_none()
        {
            return Err(invalid(
                "rules",
                format!(
                    "verified-fresh-targets needs a target class to draw fresh configurations from, and the {} domain's target is one fixed configuration",
                    run.task_set.kind.name()
                ),
            ));
        }
        let seeds_in_flight = options.seeds_in_flight.unwrap_or(1);
        if !(1..=MAX_SEEDS_IN_FLIGHT).contains(&seeds_in_flight) {
            return Err(invalid(
                "seeds-in-flight",
                format!("{seeds_in_flight} is outside 1..={MAX_SEEDS_IN_FLIGHT}"),
            ));
        }
        let design = Design::new(&seeds, &generators, &compared, &grid, fixed_budget);
        let id = experiment_id(&run, design, jumpstart_episodes, verify, &rules);
        let output_dir = options.output.unwrap_or_else(|| {
            PathBuf::from(format!(
                ".cursus/experiments/{}-{id}",
                run.task_set.kind.name()
            ))
        });
        Ok(ExperimentConfig {
            run,
            seeds,
            generators,
            compared,
            grid,
            fixed_budget,
            output_dir,
            jumpstart_episodes,
            verify,
            rules,
            id,
            seeds_in_flight,
        })
    }

    /// The budget unit.
    pub fn unit(&self) -> BudgetUnit {
        self.run.unit
    }
}

/// design.md §8's fixed budget of figures 6.6/6.8: Block Dude 200 000 (episodes by default),
/// KeyCorridor 80 000 000 (steps); every other domain uses `cursus run`'s default budget. The number
/// is read in whatever unit is chosen.
pub fn default_fixed_budget(domain: DomainKind) -> u64 {
    match domain {
        DomainKind::BlockDude => 200_000,
        DomainKind::KeyCorridor => 80_000_000,
        other => default_budget(other),
    }
}

/// `1-5`, `1,2,3`, `1-3,7`: distinct seeds in the order given.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    let mut seeds = Vec::new();
    for part in text.split(',').map(str::trim) {
        let number = |digits: &str| {
            digits
                .trim()
                .parse::<u64>()
                .map_err(|_| format!("`{part}` is not a seed or a range of seeds like 1-10"))
        };
        let range = match part.split_once('-') {
            Some((first, last)) => {
                let (first, last) = (number(first)?, number(last)?);
                if first > last {
                    return Err(format!("the range `{part}` is empty"));
                }
                if last - first >= 100_000 {
                    return Err(format!("the range `{part}` has more than 100000 seeds"));
                }
                first..=last
            }
            None => {
                let seed = number(part)?;
                seed..=seed
            }
        };
        for seed in range {
            if !seeds.contains(&seed) {
                seeds.push(seed);
            }
        }
    }
    Ok(seeds)
}

/// `all` or comma-separated generator names, without duplicates, in the order given.
pub fn parse_generators(text: &str) -> Result<Vec<Generator>, String> {
    if text.trim() == "all" {
        return Ok(Generator::all());
    }
    let mut generators = Vec::new();
    for name in text.split(',').map(str::trim) {
        let generator: Generator = name.parse().map_err(|error| format!("{error}"))?;
        if !generators.contains(&generator) {
            generators.push(generator);
        }
    }
    Ok(generators)
}

/// The generators' names, in order (what [`parse_generators`] reads).
pub fn generator_names(generators: &[Generator]) -> Vec<String> {
    generators.iter().map(|g| g.to_string()).collect()
}

/// What the experiment runs: the seeds, the generators (and those compared with the best), the
/// budget grid and the fixed budget. It is one block, in this order, of both the experiment's
/// identity and `experiment.json`'s settings.
#[derive(Debug, Serialize)]
pub struct Design<'a> {
    seeds: &'a [u64],
    generators: Vec<String>,
    compared: Vec<String>,
    grid: &'a BudgetGrid,
    fixed_budget: u64,
}

impl<'a> Design<'a> {
    /// The block of these seeds, generators, compared generators, grid and fixed budget.
    pub fn new(
        seeds: &'a [u64],
        generators: &[Generator],
        compared: &[Generator],
        grid: &'a BudgetGrid,
        fixed_budget: u64,
    ) -> Self {
        Design {
            seeds,
            generators: generator_names(generators),
            compared: generator_names(compared),
            grid,
            fixed_budget,
        }
    }
}

/// `50k,100k,200000`: a list of whole budgets.
pub fn parse_budget_list(text: &str) -> Result<Vec<u64>, String> {
    text.split(',')
        .map(|part| {
            parse_budget(part)?.ok_or_else(|| "`unlimited` is not a grid point".to_string())
        })
        .collect()
}

/// Hash of everything that changes the experiment's results. Without verification (K = 0) the
/// identity is what it was before `--verify-seeds` existed, so the id and the default output
/// directory are unchanged.
fn experiment_id(
    run: &RunConfig,
    design: Design<'_>,
    jumpstart_episodes: u32,
    verify: Option<VerifySettings>,
    rules: &[SelectionRule],
) -> String {
    #[derive(Serialize)]
    struct Identity<'a> {
        domain: &'static str,
        task_set_digest: &'a str,
        sources: &'a [String],
        settings: &'a cursus_common::settings::EvaluationSettings,
        unit: BudgetUnit,
        max_length: usize,
        #[serde(flatten)]
        design: Design<'a>,
        jumpstart_episodes: u32,
        #[serde(skip_serializing_if = "Option::is_none")]
        verify: Option<VerifySettings>,
        #[serde(skip_serializing_if = "<[_]>::is_empty")]
        rules: &'a [SelectionRule],
    }
    let identity = Identity {
        domain: run.task_set.kind.name(),
        task_set_digest: &run.task_set.digest,
        sources: &run.task_set.source_names,
        settings: &run.settings,
        unit: run.unit,
        max_length: run.max_length,
        design,
        jumpstart_episodes,
        verify,
        rules,
    };
    let json = serde_json::to_vec(&identity).expect("plain data");
    hex(&Sha256::digest(&json)[..6])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_files_verification_keys_are_refused_by_name() {
        let error = ExperimentConfig::resolve(
            RunOptions {
                verify_top: Some(3),
                ..RunOptions::default()
            },
            ExperimentOptions::default(),
        )
        .unwrap_err();
        assert!(
            matches!(error, ConfigError::Invalid(InvalidField { field: "verify-top", ref reason }) if reason.contains("--verify-seeds")),
            "{error}"
        );
    }

    #[test]
    fn an_external_domain_is_refused_before_anything_starts() {
        // It used to start, then fail at the first node of the first seed.
        let tasks = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../python/examples/frozenlake/tasks.toml");
        let error = ExperimentConfig::resolve(
            RunOptions {
                domain: Some("external".into()),
                tasks: Some(tasks),
                ..RunOptions::default()
            },
            ExperimentOptions::default(),
        )
        .unwrap_err();
        assert!(
            matches!(error, ConfigError::Invalid(InvalidField { field: "domain", ref reason }) if reason.starts_with("`frozenlake` (version 1) is evaluated by the workers") && reason.contains("--listen HOST:PORT")),
            "{error}"
        );
        let error = ExperimentConfig::resolve(
            RunOptions {
                verify_horizon: Some("test".into()),
                ..RunOptions::default()
            },
            ExperimentOptions::default(),
        )
        .unwrap_err();
        assert!(
            matches!(
                error,
                ConfigError::Invalid(InvalidField {
                    field: "verify-horizon",
                    ..
                })
            ),
            "{error}"
        );
    }

    #[test]
    fn fresh_targets_need_a_target_class_and_are_refused_in_block_dude() {
        let with = |domain: &str| {
            ExperimentConfig::resolve(
                RunOptions {
                    domain: Some(domain.into()),
                    ..RunOptions::default()
                },
                ExperimentOptions {
                    verify_seeds: Some(2),
                    rules: Some("verified-fresh-targets".into()),
                    ..ExperimentOptions::default()
                },
            )
        };
        let error = with("blockdude").unwrap_err();
        assert!(
            matches!(error, ConfigError::Invalid(InvalidField { field: "rules", ref reason }) if reason.contains("blockdude domain's target is one fixed configuration")),
            "{error}"
        );
        assert_eq!(
            with("keycorridor").unwrap().rules,
            vec![SelectionRule::VerifiedFreshTargets]
        );
    }

    /// `cursus experiment --help` names the defaults [`ExperimentConfig::resolve`] applies (it
    /// once named three compared generators where four are compared).
    #[test]
    fn the_flags_help_names_the_defaults_the_code_applies() {
        let command = <ExperimentOptions as clap::Args>::augment_args(clap::Command::new("x"));
        let help = |flag: &str| {
            let argument = command
                .get_arguments()
                .find(|argument| argument.get_long() == Some(flag))
                .unwrap_or_else(|| panic!("--{flag}"));
            argument
                .get_help()
                .map(ToString::to_string)
                .unwrap_or_default()
        };
        for (flag, default) in [
            ("compare", DEFAULT_COMPARED_GENERATORS.join(",")),
            ("budgets", format!("{DEFAULT_GRID_POINTS} points")),
            ("jumpstart-episodes", DEFAULT_JUMPSTART_EPISODES.to_string()),
            ("verify-seeds", "0".to_string()),
            ("verify-candidates", DEFAULT_VERIFY_CANDIDATES.to_string()),
        ] {
            assert!(
                help(flag).contains(&format!("[default: {default}")),
                "--{flag}: {}",
                help(flag)
            );
        }
    }

    #[test]
    fn seeds_parse_as_ranges_and_lists() {
        assert_eq!(parse_seeds("1-5"), Ok(vec![1, 2, 3, 4, 5]));
        assert_eq!(parse_seeds("3,1,2"), Ok(vec![3, 1, 2]));
        assert_eq!(parse_seeds("1-3, 2, 9"), Ok(vec![1, 2, 3, 9]));
        assert!(parse_seeds("5-1").unwrap_err().contains("empty"));
        assert!(parse_seeds("a").unwrap_err().contains("not a seed"));
    }

    #[test]
    fn generators_parse_and_all_is_25() {
        assert_eq!(parse_generators("all").unwrap().len(), 25);
        let two = parse_generators("RegretBFS, RegretBFS,PolicyChangeDFS").unwrap();
        assert_eq!(two.len(), 2);
        assert!(parse_generators("FooDFS").is_err());
    }

    #[test]
    fn the_even_grid_reaches_the_tree_cost() {
        let grid = BudgetGrid::EvenlySpaced { points: 4 };
        assert_eq!(grid.budgets(10), vec![3, 5, 8, 10]);
        assert_eq!(BudgetGrid::Given(vec![5, 1, 5]).budgets(99), vec![1, 5]);
    }

    #[test]
    fn block_dude_defaults_to_episodes_and_the_compared_generators_are_replayed() {
        let config =
            ExperimentConfig::resolve(RunOptions::default(), ExperimentOptions::default()).unwrap();
        assert_eq!(config.unit(), BudgetUnit::Episodes);
        assert_eq!(config.seeds, vec![1, 2, 3, 4, 5]);
        assert_eq!(config.generators.len(), 25);
        assert_eq!(config.fixed_budget, 200_000);
        assert_eq!(config.compared.len(), 4);
        assert_eq!(config.jumpstart_episodes, DEFAULT_JUMPSTART_EPISODES);
        let config = ExperimentConfig::resolve(
            RunOptions {
                domain: Some("synthetic".into()),
                ..Default::default()
            },
            ExperimentOptions {
                generators: Some("RegretBFS".into()),
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(config.unit(), BudgetUnit::Steps);
        assert_eq!(
            generator_names(&config.generators),
            [
                "RegretBFS",
                "RegretBeamSearch",
                "PolicyChangeDFS",
                "PolicyChangeLazyDFS",
                "SourceTaskUtilityLazyDFS"
            ]
        );
        assert!(config
            .output_dir
            .to_string_lossy()
            .starts_with(".cursus/experiments/synthetic-"));
    }
}
