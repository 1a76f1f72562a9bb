//! The configuration of `cursus run` (and of the coordinator): command-line flags merged over an
//! optional TOML file into one validated [`RunConfig`]. Bad values fail at start-up with the flag or
//! file field, the value and the accepted range; `[evaluation]` is a partial table over the
//! domain's defaults ([`EvaluationOverrides`]). `docs/configuration.md` lists every field.

use std::path::PathBuf;

use cursus_common::config_file::{ConfigFileError, InvalidField};
use cursus_common::domain::DomainKind;
use cursus_common::evaluation_threads::MAX_THREADS;
use cursus_common::settings::{EvaluationOverrides, EvaluationSettings, SettingsError};
use cursus_common::task_set::{TaskSet, TaskSetError};
use serde::{Deserialize, Deserializer};
use tracing::warn;

use crate::verification::{self, VerificationSettings};
use cursus_common::node_result::BudgetUnit;
use cursus_search::Generator;

/// L when none is given (lowered to the number of sources if there are fewer).
pub const DEFAULT_MAX_LENGTH: usize = 3;

cursus_common::options_struct! {
    /// The run settings as given, every field optional (defaults applied in
    /// [`RunConfig::resolve`]): the flags of `cursus run` (and the run flags of `cursus
    /// coordinator`) and the fields of their `--config` file are this one struct (flags override
    /// the file).
    #[derive(Debug, Clone, Default, PartialEq, Deserialize, clap::Args)]
    #[serde(deny_unknown_fields)]
    pub struct RunOptions {
        /// Domain: blockdude, keycorridor, synthetic, chain, or external (your own, with --tasks FILE: docs/external-tasks.md) [default: blockdude].
        #[arg(long, help_heading = cursus_common::help_heading::PROBLEM)]
        pub domain: Option<String>,
        /// Task file [default: the task set shipped for the domain].
        #[arg(long, help_heading = cursus_common::help_heading::PROBLEM)]
        pub tasks: Option<PathBuf>,
        /// Use only these source tasks, comma separated, in this order [default: all].
        #[arg(long, value_delimiter = ',', help_heading = cursus_common::help_heading::PROBLEM)]
        pub sources: Option<Vec<String>>,
        /// Generator, e.g. SourceTaskUtilityLazyDFS, RegretBeamSearch, PolicyChangeDFS [default: SourceTaskUtilityLazyDFS].
        #[arg(long, help_heading = cursus_common::help_heading::SEARCH)]
        pub generator: Option<String>,
        /// Budget δ: a whole number (suffix k, M, G allowed; in a file also an integer) or `unlimited` [default: per domain, 2M steps for Block Dude] [range: 0..=18446744073709551615].
        #[arg(long, allow_hyphen_values = true, help_heading = cursus_common::help_heading::SEARCH)]
        #[serde(default, deserialize_with = "budget_text")]
        pub budget: Option<String>,
        /// Budget unit: steps or episodes [default: steps].
        #[arg(long, help_heading = cursus_common::help_heading::SEARCH)]
        pub budget_unit: Option<String>,
        /// L, the longest curriculum [default: 3, or the number of sources if fewer] [range: 1..=number of sources].
        #[arg(long, help_heading = cursus_common::help_heading::PROBLEM)]
        pub max_length: Option<usize>,
        /// Run seed (in a file 0..=9223372036854775807, TOML's integer range) [default: 1] [range: 0..=18446744073709551615].
        #[arg(long, help_heading = cursus_common::help_heading::SEARCH)]
        pub seed: Option<u64>,
        /// Local evaluation threads; results do not depend on them [default: all cores, at most 256] [range: 1..=256].
        #[arg(long, help_heading = cursus_common::help_heading::EVALUATION)]
        pub workers: Option<usize>,
        /// Policy cache directory [default: .cursus/cache].
        #[arg(long, help_heading = cursus_common::help_heading::CACHE_AND_OUTPUT)]
        pub cache_dir: Option<PathBuf>,
        /// Results file [default: .cursus/results/<run id>.json].
        #[arg(long, help_heading = cursus_common::help_heading::CACHE_AND_OUTPUT)]
        pub output: Option<PathBuf>,
        /// K: score every node K times with fresh seeds, its score the mean and `score_stderr` its standard error; every scoring is charged (design.md §5.1) [default: 1] [range: 1..=1000; 1 for the synthetic domain].
        #[arg(long, help_heading = cursus_common::help_heading::EVALUATION)]
        pub score_seeds: Option<u64>,
        /// Verify the N best curricula of the search at its end with fresh seeds, and answer with the best verified mean (design.md §5.2); 0 = off [default: 0] [range: 0..=100000].
        #[arg(long, help_heading = cursus_common::help_heading::VERIFICATION)]
        pub verify_top: Option<usize>,
        /// Share F of a finite budget reserved for the verification (the search runs with the rest) [default: 0.2] [range: strictly between 0 and 1].
        #[arg(long, help_heading = cursus_common::help_heading::VERIFICATION)]
        pub verify_share: Option<f64>,
        /// Verification rounds R: each re-scores every candidate once [default: 4] [range: 1..=10000].
        #[arg(long, help_heading = cursus_common::help_heading::VERIFICATION)]
        pub verify_rounds: Option<usize>,
        /// How verification rounds score: `search` (as the search does) or `test` (with the test horizon, E_test episodes on the target training tasks, charged at its cost; design.md §5.2.7) [default: search].
        #[arg(long, help_heading = cursus_common::help_heading::VERIFICATION)]
        pub verify_horizon: Option<String>,
        /// Evaluation settings overriding the domain's defaults field by field (files only; ranges in
        /// `cursus_common::settings`).
        #[arg(skip)]
        pub evaluation: Option<EvaluationOverrides>,
    }
}

/// Reads `budget` as given in a file: an integer or a string (parsed by [`parse_budget`]).
fn budget_text<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Option<String>, D::Error> {
    struct BudgetVisitor;
    impl serde::de::Visitor<'_> for BudgetVisitor {
        type Value = Option<String>;
        fn expecting(&self, formatter: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            formatter
                .write_str("a budget: a whole number, a string such as \"200k\", or \"unlimited\"")
        }
        fn visit_str<E: serde::de::Error>(self, text: &str) -> Result<Self::Value, E> {
            Ok(Some(text.to_string()))
        }
        fn visit_i64<E: serde::de::Error>(self, value: i64) -> Result<Self::Value, E> {
            Ok(Some(value.to_string()))
        }
        fn visit_u64<E: serde::de::Error>(self, value: u64) -> Result<Self::Value, E> {
            Ok(Some(value.to_string()))
        }
    }
    deserializer.deserialize_any(BudgetVisitor)
}

/// A validated run configuration.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The task set (restricted to the chosen sources).
    pub task_set: TaskSet,
    /// Evaluation settings.
    pub settings: EvaluationSettings,
    /// The generator.
    pub generator: Generator,
    /// δ; `None` = unlimited.
    pub budget: Option<u64>,
    /// Budget unit.
    pub unit: BudgetUnit,
    /// L.
    pub max_length: usize,
    /// Run seed.
    pub seed: u64,
    /// Local evaluation threads.
    pub workers: usize,
    /// Cache directory.
    pub cache_dir: PathBuf,
    /// Results file, if given (else derived from the run id).
    pub output: Option<PathBuf>,
    /// Verification at the end of the run (design.md §5.2; off by default).
    pub verification: VerificationSettings,
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The configuration file cannot be read, is not valid TOML of the expected shape, or is not
    /// version 1.
    #[error(transparent)]
    File(#[from] ConfigFileError),
    /// A value is out of range (names the flag or field).
    #[error(transparent)]
    Invalid(#[from] InvalidField),
    /// An `[evaluation]` setting is out of range (names `evaluation.<field>`).
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The token file cannot be read.
    #[error(transparent)]
    Token(#[from] cursus_proto::token::TokenError),
    /// The task set cannot be loaded.
    #[error("{0}")]
    TaskSet(#[from] TaskSetError),
}

/// The default budget of each domain, in steps ([`cursus_common::domain::Domain::default_budget`]).
pub fn default_budget(domain: DomainKind) -> u64 {
    domain.domain().default_budget()
}

impl RunConfig {
    /// Applies defaults and validates.
    pub fn resolve(options: RunOptions) -> Result<Self, ConfigError> {
        let invalid = |field: &'static str, reason: String| {
            ConfigError::Invalid(InvalidField { field, reason })
        };
        let domain_name = options.domain.as_deref().unwrap_or("blockdude");
        let domain = DomainKind::from_name(domain_name).ok_or_else(|| {
            invalid(
                "domain",
                format!(
                    "unknown domain `{domain_name}` (expected {})",
                    DomainKind::names().join(", ")
                ),
            )
        })?;
        let mut task_set = match &options.tasks {
            Some(path) => TaskSet::load(domain, path)?,
            None if !domain.domain().evaluated_in_process() => {
                return Err(invalid(
                    "tasks",
                    format!("the {domain_name} domain needs --tasks FILE: the task file names your tasks and your domain (docs/external-tasks.md)"),
                ))
            }
            None => TaskSet::shipped(domain),
        };
        if let Some(names) = &options.sources {
            task_set = task_set
                .restricted_to(names)
                .map_err(|error| invalid("sources", error.to_string()))?;
        }
        let generator: Generator = match &options.generator {
            Some(name) => name
                .parse()
                .map_err(|error| invalid("generator", format!("{error}")))?,
            None => "SourceTaskUtilityLazyDFS"
                .parse()
                .expect("a valid generator name"),
        };
        let unit = match options.budget_unit.as_deref() {
            None | Some("steps") => BudgetUnit::Steps,
            Some("episodes") => BudgetUnit::Episodes,
            Some(other) => {
                return Err(invalid(
                    "budget-unit",
                    format!("unknown unit `{other}` (expected steps or episodes)"),
                ))
            }
        };
        let budget = match options.budget.as_deref() {
            None => Some(default_budget(domain)),
            Some(text) => parse_budget(text).map_err(|reason| invalid("budget", reason))?,
        };
        let sources = task_set.source_count();
        let max_length = match options.max_length {
            Some(max_length) => max_length,
            None if DEFAULT_MAX_LENGTH > sources => {
                warn!(
                    default = DEFAULT_MAX_LENGTH,
                    sources,
                    max_length = sources,
                    "default max length exceeds the number of sources: using the number of sources"
                );
                sources
            }
            None => DEFAULT_MAX_LENGTH,
        };
        if max_length == 0 || max_length > sources {
            return Err(invalid(
                "max-length",
                format!("L = {max_length} must be between 1 and the number of sources ({sources})"),
            ));
        }
        let workers = match options.workers {
            Some(workers) => workers,
            None => std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_THREADS)),
        };
        if !(1..=MAX_THREADS).contains(&workers) {
            return Err(invalid(
                "workers",
                format!("{workers} is out of range: expected a whole number in 1..={MAX_THREADS}"),
            ));
        }
        let defaults = EvaluationSettings::default_for(domain);
        let mut settings = match &options.evaluation {
            Some(overrides) => overrides.over(defaults)?,
            None => defaults,
        };
        settings.score_seeds = options.score_seeds.unwrap_or(1);
        settings.validate(domain).map_err(|error| match error {
            // The run option, named as the flag (a file's top-level key is the same name).
            SettingsError::Invalid {
                field: "score_seeds",
                reason,
            } => invalid("score-seeds", reason),
            error => ConfigError::Settings(error),
        })?;
        let verification = verification_settings(&options, domain)?;
        Ok(RunConfig {
            task_set,
            settings,
            generator,
            budget,
            unit,
            max_length,
            seed: options.seed.unwrap_or(1),
            workers,
            cache_dir: options
                .cache_dir
                .unwrap_or_else(|| PathBuf::from(".cursus/cache")),
            output: options.output,
            verification,
        })
    }
}

/// `--verify-top`, `--verify-share`, `--verify-rounds` and `--verify-horizon`, checked
/// (design.md §5.2). The
/// synthetic domain has no scoring to repeat (its score is a table row, the same for every seed),
/// so it refuses N ≥ 1 (design.md §5.1.5).
fn verification_settings(
    options: &RunOptions,
    domain: DomainKind,
) -> Result<VerificationSettings, ConfigError> {
    let invalid =
        |field: &'static str, reason: String| ConfigError::Invalid(InvalidField { field, reason });
    let defaults = VerificationSettings::OFF;
    let top = options.verify_top.unwrap_or(defaults.top);
    if top > verification::MAX_TOP {
        return Err(invalid(
            "verify-top",
            format!(
                "{top} is out of range: expected a whole number in 0..={}",
                verification::MAX_TOP
            ),
        ));
    }
    let share = options.verify_share.unwrap_or(defaults.share);
    if !(share > 0.0 && share < 1.0) {
        return Err(invalid(
            "verify-share",
            format!("{share} is out of range: expected a share strictly between 0 and 1"),
        ));
    }
    let rounds = options.verify_rounds.unwrap_or(defaults.rounds);
    if !(1..=verification::MAX_ROUNDS).contains(&rounds) {
        return Err(invalid(
            "verify-rounds",
            format!(
                "{rounds} is out of range: expected a whole number in 1..={}",
                verification::MAX_ROUNDS
            ),
        ));
    }
    let horizon = match &options.verify_horizon {
        None => defaults.horizon,
        Some(text) => text
            .parse()
            .map_err(|reason| invalid("verify-horizon", reason))?,
    };
    if top > 0 && domain == DomainKind::Synthetic {
        return Err(invalid(
            "verify-top",
            "the synthetic domain has no scoring to repeat (a node's score is a table row, the same for every seed): use --verify-top 0".to_string(),
        ));
    }
    Ok(VerificationSettings {
        top,
        share,
        rounds,
        horizon,
    })
}

/// `200000`, `200k`, `80M`, `1G`, `unlimited`.
pub fn parse_budget(text: &str) -> Result<Option<u64>, String> {
    let trimmed = text.trim();
    if trimmed == "unlimited" {
        return Ok(None);
    }
    let (digits, multiplier) = match trimmed.char_indices().last() {
        Some((i, 'k' | 'K')) => (&trimmed[..i], 1_000),
        Some((i, 'M')) => (&trimmed[..i], 1_000_000),
        Some((i, 'G')) => (&trimmed[..i], 1_000_000_000),
        _ => (trimmed, 1),
    };
    let too_large = || format!("`{text}` is too large: a budget is at most {}", u64::MAX);
    let value: u64 = digits.parse().map_err(|_| {
        if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
            too_large()
        } else {
            format!("`{text}` is not a budget: expected a whole number >= 0 (suffix k, M or G allowed) or `unlimited`")
        }
    })?;
    value
        .checked_mul(multiplier)
        .map(Some)
        .ok_or_else(too_large)
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::verification::Horizon;
    use cursus_common::config_file::{ConfigFile, Overlay};

    fn resolve(options: RunOptions) -> Result<RunConfig, String> {
        RunConfig::resolve(options).map_err(|error| error.to_string())
    }

    #[test]
    fn budgets_parse() {
        assert_eq!(parse_budget("200k"), Ok(Some(200_000)));
        assert_eq!(parse_budget("80M"), Ok(Some(80_000_000)));
        assert_eq!(parse_budget("unlimited"), Ok(None));
        assert!(parse_budget("-5").unwrap_err().contains("whole number"));
        assert!(parse_budget("99999999999999999999")
            .unwrap_err()
            .contains("too large: a budget is at most 18446744073709551615"));
        assert!(parse_budget("20000000000G")
            .unwrap_err()
            .contains("too large"));
    }

    #[test]
    fn defaults_are_the_embedded_block_dude_run() {
        let config = RunConfig::resolve(RunOptions::default()).unwrap();
        assert_eq!(config.task_set.source_count(), 9);
        assert_eq!(config.generator.to_string(), "SourceTaskUtilityLazyDFS");
        assert_eq!(config.max_length, 3);
        assert_eq!(config.budget, Some(default_budget(DomainKind::BlockDude)));
    }

    #[test]
    fn bad_options_fail_with_one_clear_message() {
        let error = resolve(RunOptions {
            generator: Some("FooDFS".into()),
            ..Default::default()
        })
        .unwrap_err();
        assert!(
            error.starts_with("generator:") && error.contains("SourceTaskUtilityLazyDFS"),
            "{error}"
        );
        let error = resolve(RunOptions {
            budget: Some("-3".into()),
            ..Default::default()
        })
        .unwrap_err();
        assert!(error.starts_with("budget:"), "{error}");
        let error = resolve(RunOptions {
            max_length: Some(10),
            ..Default::default()
        })
        .unwrap_err();
        assert!(
            error.contains("between 1 and the number of sources (9)"),
            "{error}"
        );
        let error = resolve(RunOptions {
            sources: Some(vec!["4".into(), "nope".into()]),
            ..Default::default()
        })
        .unwrap_err();
        assert!(error.contains("unknown source task `nope`"), "{error}");
        let error = resolve(RunOptions {
            tasks: Some("/no/such/file.txt".into()),
            ..Default::default()
        })
        .unwrap_err();
        assert!(
            error.contains("cannot read task file /no/such/file.txt"),
            "{error}"
        );
        let error = resolve(RunOptions {
            domain: Some("chess".into()),
            ..Default::default()
        })
        .unwrap_err();
        assert!(error.contains("unknown domain `chess`"), "{error}");
    }

    fn from_toml(text: &str) -> Result<RunOptions, String> {
        RunOptions::from_toml(Path::new("run.toml"), text).map_err(|error| error.to_string())
    }

    #[test]
    fn a_partial_evaluation_table_overrides_the_defaults_field_by_field() {
        let options = from_toml(
            "version = 1\ndomain = \"keycorridor\"\n[evaluation]\ntarget_episodes = 7\n\
             [evaluation.convergence]\npatience = 5\n[evaluation.agent]\nepsilon = 0.25\n",
        )
        .unwrap();
        let config = RunConfig::resolve(options).unwrap();
        let mut expected = EvaluationSettings::default_for(DomainKind::KeyCorridor);
        expected.target_episodes = 7;
        expected.convergence.patience = 5;
        expected.agent = cursus_common::settings::AgentSettings::QLearning(
            cursus_common::agent::q_learning::QLearningConfig {
                alpha: 0.1,
                gamma: 0.99,
                epsilon: 0.25,
            },
        );
        assert_eq!(config.settings, expected);
        // Unknown fields are still refused, also in nested tables.
        let error = from_toml("version = 1\n[evaluation.convergence]\npatient = 5\n").unwrap_err();
        assert!(error.contains("patient"), "{error}");
        let error = resolve(from_toml("version = 1\n[evaluation]\ntest_episodes = 0\n").unwrap())
            .unwrap_err();
        assert_eq!(
            error,
            "evaluation.test_episodes: 0 is out of range: expected a whole number in 1..=1000000"
        );
    }

    #[test]
    fn a_budget_is_an_integer_or_a_string_in_a_file() {
        let budget = |text: &str| from_toml(text).map(|options| options.budget);
        assert_eq!(
            budget("version = 1\nbudget = 1000000\n"),
            Ok(Some("1000000".into()))
        );
        assert_eq!(
            budget("version = 1\nbudget = \"200k\"\n"),
            Ok(Some("200k".into()))
        );
        assert_eq!(budget("version = 1\n"), Ok(None));
        let config = RunConfig::resolve(from_toml("version = 1\nbudget = 1000000\n").unwrap());
        assert_eq!(config.unwrap().budget, Some(1_000_000));
        let negative = resolve(from_toml("version = 1\nbudget = -5\n").unwrap()).unwrap_err();
        assert!(
            negative.starts_with("budget: `-5` is not a budget"),
            "{negative}"
        );
        let float = budget("version = 1\nbudget = 1e6\n").unwrap_err();
        assert!(float.contains("expected a budget"), "{float}");
    }

    #[test]
    fn workers_have_a_range() {
        for workers in [0, MAX_THREADS + 1, 20_000] {
            let error = resolve(RunOptions {
                workers: Some(workers),
                ..Default::default()
            })
            .unwrap_err();
            assert_eq!(
                error,
                format!("workers: {workers} is out of range: expected a whole number in 1..=256")
            );
        }
        let config = RunConfig::resolve(RunOptions {
            workers: Some(MAX_THREADS),
            ..Default::default()
        });
        assert_eq!(config.unwrap().workers, MAX_THREADS);
    }

    #[test]
    fn score_seeds_are_a_flag_and_a_file_key_with_a_range_and_refused_by_the_synthetic_domain() {
        let config = RunConfig::resolve(RunOptions::default()).unwrap();
        assert_eq!(config.settings.score_seeds, 1);
        let config = RunConfig::resolve(RunOptions {
            score_seeds: Some(4),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(config.settings.score_seeds, 4);
        let file = from_toml("version = 1\nscore_seeds = 3\n").unwrap();
        assert_eq!(RunConfig::resolve(file).unwrap().settings.score_seeds, 3);
        for refused in [0, 1001] {
            let error = resolve(RunOptions {
                score_seeds: Some(refused),
                ..Default::default()
            })
            .unwrap_err();
            assert_eq!(
                error,
                format!(
                    "score-seeds: {refused} is out of range: expected a whole number in 1..=1000"
                )
            );
        }
        let synthetic = |score_seeds| {
            resolve(RunOptions {
                domain: Some("synthetic".into()),
                score_seeds: Some(score_seeds),
                ..Default::default()
            })
        };
        assert!(synthetic(1).is_ok());
        let error = synthetic(2).unwrap_err();
        assert!(
            error.starts_with("score-seeds: 2 scorings asked for (--score-seeds), but the synthetic domain has no scoring to repeat"),
            "{error}"
        );
    }

    #[test]
    fn the_default_max_length_is_lowered_to_the_number_of_sources() {
        let two = RunOptions {
            sources: Some(vec!["4".into(), "step".into()]),
            ..Default::default()
        };
        assert_eq!(RunConfig::resolve(two.clone()).unwrap().max_length, 2);
        // Asked for explicitly, L = 3 over 2 sources is an error.
        let error = resolve(RunOptions {
            max_length: Some(3),
            ..two
        })
        .unwrap_err();
        assert!(
            error.contains("between 1 and the number of sources (2)"),
            "{error}"
        );
    }

    #[test]
    fn verification_flags_have_ranges_and_the_synthetic_domain_refuses_them() {
        let config = RunConfig::resolve(RunOptions::default()).unwrap();
        assert_eq!(config.verification, VerificationSettings::OFF);
        let config = RunConfig::resolve(RunOptions {
            verify_top: Some(3),
            verify_share: Some(0.25),
            verify_rounds: Some(6),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(
            config.verification,
            VerificationSettings {
                top: 3,
                share: 0.25,
                rounds: 6,
                horizon: Horizon::Search,
            }
        );
        for share in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
            let error = resolve(RunOptions {
                verify_top: Some(3),
                verify_share: Some(share),
                ..Default::default()
            })
            .unwrap_err();
            assert_eq!(
                error,
                format!("verify-share: {share} is out of range: expected a share strictly between 0 and 1")
            );
        }
        let error = resolve(RunOptions {
            verify_rounds: Some(0),
            ..Default::default()
        })
        .unwrap_err();
        assert_eq!(
            error,
            "verify-rounds: 0 is out of range: expected a whole number in 1..=10000"
        );
        let error = resolve(RunOptions {
            verify_top: Some(100_001),
            ..Default::default()
        })
        .unwrap_err();
        assert!(
            error.starts_with("verify-top: 100001 is out of range"),
            "{error}"
        );
        let synthetic = |top| {
            resolve(RunOptions {
                domain: Some("synthetic".into()),
                verify_top: Some(top),
                ..Default::default()
            })
        };
        let error = synthetic(1).unwrap_err();
        assert!(
            error.starts_with("verify-top: the synthetic domain has no scoring to repeat"),
            "{error}"
        );
        assert!(synthetic(0).is_ok());
        // The file keys are the flags' in snake_case.
        let options =
            from_toml("version = 1\nverify_top = 2\nverify_share = 0.5\nverify_rounds = 3\n")
                .unwrap();
        assert_eq!(
            RunConfig::resolve(options).unwrap().verification,
            VerificationSettings {
                top: 2,
                share: 0.5,
                rounds: 3,
                horizon: Horizon::Search,
            }
        );
        let at = |horizon: &str| {
            resolve(RunOptions {
                verify_top: Some(3),
                verify_horizon: Some(horizon.into()),
                ..Default::default()
            })
        };
        let error = at("train").unwrap_err();
        assert_eq!(
            error,
            "verify-horizon: unknown horizon `train` (known: search, test)"
        );
        let options =
            from_toml("version = 1\nverify_top = 1\nverify_horizon = \"test\"\n").unwrap();
        assert_eq!(
            RunConfig::resolve(options).unwrap().verification.horizon,
            Horizon::Test
        );
        assert!(at("search").is_ok());
    }

    #[test]
    fn a_source_listed_twice_says_so() {
        let error = resolve(RunOptions {
            sources: Some(vec!["4".into(), "4".into()]),
            ..Default::default()
        })
        .unwrap_err();
        assert_eq!(error, "sources: source task `4` is listed twice");
    }

    #[test]
    fn file_fields_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, "version = 1\ngenerater = \"RegretBFS\"\n").unwrap();
        let error = RunOptions::from_file(&path).unwrap_err().to_string();
        assert!(error.contains("generater"), "{error}");
        std::fs::write(&path, "version = 2\n").unwrap();
        assert_eq!(
            RunOptions::from_file(&path).unwrap_err().to_string(),
            format!("version: {}: version must be 1, found 2", path.display())
        );
        std::fs::write(&path, "seed = 2\n").unwrap();
        assert_eq!(
            RunOptions::from_file(&path).unwrap_err().to_string(),
            format!("version: {}: `version = 1` is missing", path.display())
        );
        std::fs::write(&path, "version = 1\ngenerator = \"RegretBFS\"\nseed = 4\n").unwrap();
        let merged = RunOptions::from_file(&path)
            .unwrap()
            .overridden_by(RunOptions {
                seed: Some(9),
                ..Default::default()
            });
        assert_eq!(
            (merged.generator.as_deref(), merged.seed),
            (Some("RegretBFS"), Some(9))
        );
    }

    /// Property tests over generated TOML configuration files (bounded and seeded): reading and
    /// resolving any of them never panics and gives either a valid configuration or a typed error
    /// that names a field.
    mod fuzz {
        use super::*;
        use cursus_common::settings::SettingsError;
        use proptest::prelude::*;
        use proptest::sample::select;
        use proptest::test_runner::Config;

        /// A quoted TOML string: a plausible value or an arbitrary short one.
        fn string() -> BoxedStrategy<String> {
            prop_oneof![
                select(vec![
                    "blockdude",
                    "keycorridor",
                    "synthetic",
                    "chess",
                    "SourceTaskUtilityLazyDFS",
                    "RegretBFS",
                    "FooDFS",
                    "200k",
                    "80M",
                    "1G",
                    "unlimited",
                    "-5",
                    "steps",
                    "episodes",
                    "99999999999999999999G",
                    "",
                    "4",
                    "step",
                    "pit",
                    "sarsa-lambda",
                    "q-learning",
                    "none",
                    "/no/such/file.txt",
                ])
                .prop_map(String::from),
                "[a-zA-Z0-9_ .-]{0,12}",
            ]
            .prop_map(|text| format!("\"{text}\""))
            .boxed()
        }

        /// Any TOML value, biased towards the edges of the documented ranges.
        fn value() -> BoxedStrategy<String> {
            prop_oneof![
                4 => (0i64..400).prop_map(|v| v.to_string()),
                2 => any::<i64>().prop_map(|v| v.to_string()),
                2 => select(vec![
                    "0", "1", "-1", "256", "257", "1000000", "1000001", "9223372036854775807",
                    "0.0", "0.5", "1.0", "1.5", "-0.1", "1e20", "nan", "inf", "-inf", "true",
                ])
                .prop_map(String::from),
                3 => string(),
                1 => prop::collection::vec(string(), 0..4).prop_map(|items| format!("[{}]", items.join(", "))),
            ]
            .boxed()
        }

        /// `key = value` lines of a table from `keys`, each key at most once.
        fn lines(keys: &'static [&'static str]) -> BoxedStrategy<String> {
            prop::collection::vec((select(keys.to_vec()), value()), 0..keys.len().min(6))
                .prop_map(|pairs| {
                    let mut seen = Vec::new();
                    let mut text = String::new();
                    for (key, value) in pairs {
                        if !seen.contains(&key) {
                            seen.push(key);
                            text.push_str(&format!("{key} = {value}\n"));
                        }
                    }
                    text
                })
                .boxed()
        }

        const TOP: &[&str] = &[
            "domain",
            "tasks",
            "sources",
            "generator",
            "budget",
            "budget_unit",
            "max_length",
            "seed",
            "workers",
            "cache_dir",
            "output",
            "score_seeds",
            "verify_top",
            "verify_share",
            "verify_rounds",
            "verify_horizon",
            "generater",
        ];
        const EVALUATION: &[&str] = &[
            "target_episodes",
            "test_episodes",
            "episode_step_cap",
            "episodes",
        ];
        const CONVERGENCE: &[&str] = &["window", "tolerance", "patience", "max_episodes"];
        const AGENT: &[&str] = &[
            "kind",
            "lambda",
            "alpha",
            "gamma",
            "epsilon",
            "trace_threshold",
            "beta",
        ];

        /// A configuration file: mostly well-formed (version 1, known fields, random values),
        /// sometimes with another version, an unknown field or arbitrary text.
        fn document() -> BoxedStrategy<String> {
            let version = prop_oneof![8 => Just("version = 1\n".to_string()), 1 => Just(String::new()), 1 => value().prop_map(|v| format!("version = {v}\n"))];
            let table = |name: &'static str, keys: &'static [&'static str]| {
                prop::option::of(lines(keys)).prop_map(move |body| {
                    body.map_or(String::new(), |body| format!("[{name}]\n{body}"))
                })
            };
            let structured = (
                version,
                lines(TOP),
                table("evaluation", EVALUATION),
                table("evaluation.convergence", CONVERGENCE),
                table("evaluation.agent", AGENT),
            )
                .prop_map(|(version, top, evaluation, convergence, agent)| {
                    format!("{version}{top}{evaluation}{convergence}{agent}")
                });
            prop_oneof![9 => structured, 1 => ".{0,80}"].boxed()
        }

        fn config() -> Config {
            cursus_common::testing::proptest_config(256, 0x6375_7273_7573)
        }

        proptest! {
            #![proptest_config(config())]

            #[test]
            fn any_run_file_gives_a_valid_configuration_or_a_named_error(text in document()) {
                let path = Path::new("fuzz.toml");
                let resolved = RunOptions::from_toml(path, &text).map_err(ConfigError::from).and_then(RunConfig::resolve);
                match resolved {
                    Ok(config) => {
                        let domain = config.task_set.kind;
                        prop_assert!((1..=MAX_THREADS).contains(&config.workers), "{text}");
                        prop_assert!((1..=config.task_set.source_count()).contains(&config.max_length), "{text}");
                        prop_assert_eq!(config.settings.validate(domain), Ok(()));
                    }
                    Err(ConfigError::File(ConfigFileError::Parse { path: file, message })) => {
                        prop_assert_eq!(file.as_path(), path);
                        prop_assert!(!message.is_empty());
                    }
                    Err(ConfigError::File(ConfigFileError::Version { path: file, reason })) => {
                        prop_assert_eq!(file.as_path(), path);
                        prop_assert!(!reason.is_empty());
                    }
                    Err(ConfigError::Invalid(InvalidField { field, reason })) => {
                        let fields = ["domain", "sources", "generator", "budget-unit", "budget", "max-length", "workers", "score-seeds", "verify-top", "verify-share", "verify-rounds"];
                        prop_assert!(fields.contains(&field), "{field}: {reason}");
                        prop_assert!(!reason.is_empty());
                    }
                    Err(ConfigError::Settings(SettingsError::Invalid { field, reason })) => {
                        prop_assert!(!field.is_empty() && !reason.is_empty());
                    }
                    Err(ConfigError::TaskSet(error)) => {
                        prop_assert!(!error.to_string().is_empty());
                    }
                    Err(other) => prop_assert!(false, "unexpected error kind: {other}"),
                }
            }
        }
    }
}
