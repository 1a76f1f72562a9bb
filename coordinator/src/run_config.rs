//! The configuration of `cursus run` (and of the coordinator): command-line flags merged over an
//! optional TOML file into one validated [`RunConfig`]. Bad values fail at start-up with the flag or
//! file field, the value and the accepted range; `[evaluation]` is a partial table over the
//! domain's defaults ([`EvaluationOverrides`]). `docs/configuration.md` lists every field.

use std::path::PathBuf;

use cursus_common::config_file::{ConfigFileError, InvalidField};
use cursus_common::evaluation_threads::MAX_THREADS;
use cursus_common::registry::DomainKind;
use cursus_common::settings::{EvaluationOverrides, EvaluationSettings, SettingsError};
use cursus_common::task_set::TaskSet;
use cursus_common::task_set_error::TaskSetError;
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
mod tests;
