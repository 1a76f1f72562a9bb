//! The configuration of `cursus run` (and of the coordinator): command-line flags merged over an
//! optional TOML file into one validated [`RunConfig`]. Bad values fail at start-up with the flag or
//! file field and the reason.

use std::path::{Path, PathBuf};

use cursus_common::settings::{DomainKind, EvaluationSettings};
use cursus_common::task_set::{TaskSet, TaskSetError};
use serde::Deserialize;

use crate::node_record::BudgetUnit;
use crate::search::Generator;

/// The version of the configuration file format this build reads.
pub const CONFIG_FILE_VERSION: u32 = 1;

/// The run settings as given (flags or file); every field optional, defaults applied in [`RunConfig::resolve`].
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunOptions {
    /// File format version; must be 1 (files only).
    pub version: Option<u32>,
    /// Domain: blockdude (default), keycorridor or synthetic.
    pub domain: Option<String>,
    /// Task file; default: the task set shipped for the domain.
    pub tasks: Option<PathBuf>,
    /// Use only these sources (by name, in this order); default: all of the task set.
    pub sources: Option<Vec<String>>,
    /// Generator name, e.g. SourceTaskUtilityLazyDFS (default).
    pub generator: Option<String>,
    /// Budget δ: a whole number with optional k/M/G suffix, or "unlimited"; default per domain.
    pub budget: Option<String>,
    /// Budget unit: steps (default) or episodes.
    pub budget_unit: Option<String>,
    /// L, the longest curriculum; default 3.
    pub max_length: Option<usize>,
    /// Run seed; default 1.
    pub seed: Option<u64>,
    /// Local evaluation threads; default: all cores.
    pub workers: Option<usize>,
    /// Policy cache directory; default `.cursus/cache`.
    pub cache_dir: Option<PathBuf>,
    /// Results file; default `.cursus/results/<run id>.json`.
    pub output: Option<PathBuf>,
    /// Evaluation settings overriding the domain's defaults (files only).
    pub evaluation: Option<EvaluationSettings>,
}

impl RunOptions {
    /// Reads a TOML configuration file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        read_config_file(path, |options: &RunOptions| options.version)
    }

    /// `self` with every field that `over` sets replaced (flags over file).
    pub fn overridden_by(self, over: RunOptions) -> RunOptions {
        RunOptions {
            version: over.version.or(self.version),
            domain: over.domain.or(self.domain),
            tasks: over.tasks.or(self.tasks),
            sources: over.sources.or(self.sources),
            generator: over.generator.or(self.generator),
            budget: over.budget.or(self.budget),
            budget_unit: over.budget_unit.or(self.budget_unit),
            max_length: over.max_length.or(self.max_length),
            seed: over.seed.or(self.seed),
            workers: over.workers.or(self.workers),
            cache_dir: over.cache_dir.or(self.cache_dir),
            output: over.output.or(self.output),
            evaluation: over.evaluation.or(self.evaluation),
        }
    }
}

/// Reads a TOML file of shape `T` whose `version` field (read by `version_of`) must be
/// [`CONFIG_FILE_VERSION`]; errors name the file and the field.
pub fn read_config_file<T: serde::de::DeserializeOwned>(
    path: &Path,
    version_of: impl Fn(&T) -> Option<u32>,
) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::ReadFile {
        path: path.to_path_buf(),
        source,
    })?;
    let options: T = toml::from_str(&text).map_err(|source| ConfigError::ParseFile {
        path: path.to_path_buf(),
        message: source.to_string(),
    })?;
    match version_of(&options) {
        Some(CONFIG_FILE_VERSION) => Ok(options),
        found => Err(ConfigError::Invalid {
            field: "version",
            reason: format!(
                "{}: version must be {CONFIG_FILE_VERSION}, found {found:?}",
                path.display()
            ),
        }),
    }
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
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The configuration file could not be read.
    #[error("cannot read configuration file {path}: {source}")]
    ReadFile {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The configuration file is not valid TOML of the expected shape.
    #[error("configuration file {path}: {message}")]
    ParseFile {
        /// The file.
        path: PathBuf,
        /// The parser's message (names the field).
        message: String,
    },
    /// A value is out of range.
    #[error("{field}: {reason}")]
    Invalid {
        /// The flag or field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// The task set cannot be loaded.
    #[error("{0}")]
    TaskSet(#[from] TaskSetError),
}

/// The default budget of each domain (in steps): a run of about a minute on two cores.
pub fn default_budget(domain: DomainKind) -> u64 {
    match domain {
        DomainKind::BlockDude => 2_000_000,
        DomainKind::KeyCorridor => 80_000_000,
        DomainKind::Synthetic => 100_000,
    }
}

impl RunConfig {
    /// Applies defaults and validates.
    pub fn resolve(options: RunOptions) -> Result<Self, ConfigError> {
        let invalid = |field: &'static str, reason: String| ConfigError::Invalid { field, reason };
        let domain_name = options.domain.as_deref().unwrap_or("blockdude");
        let domain = DomainKind::from_name(domain_name).ok_or_else(|| {
            invalid(
                "domain",
                format!(
                    "unknown domain `{domain_name}` (expected blockdude, keycorridor or synthetic)"
                ),
            )
        })?;
        let mut task_set = match &options.tasks {
            Some(path) => TaskSet::load(domain, path)?,
            None => TaskSet::shipped(domain),
        };
        if let Some(names) = &options.sources {
            task_set = task_set.restricted_to(names).map_err(|unknown| {
                invalid(
                    "sources",
                    format!(
                        "unknown source task `{unknown}` (the task set has: {})",
                        task_set.source_names.join(", ")
                    ),
                )
            })?;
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
        let max_length = options.max_length.unwrap_or(3);
        if max_length == 0 || max_length > task_set.source_count() {
            return Err(invalid(
                "max-length",
                format!(
                    "L = {max_length} must be between 1 and the number of sources ({})",
                    task_set.source_count()
                ),
            ));
        }
        let workers = options
            .workers
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        if workers == 0 {
            return Err(invalid("workers", "must be at least 1".into()));
        }
        let settings = options
            .evaluation
            .unwrap_or_else(|| EvaluationSettings::default_for(domain));
        settings
            .validate(domain)
            .map_err(|error| invalid("evaluation", error.to_string()))?;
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
        })
    }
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
    let value: u64 = digits
        .parse()
        .map_err(|_| format!("`{text}` is not a budget: expected a whole number >= 0 (suffix k, M or G allowed) or `unlimited`"))?;
    value
        .checked_mul(multiplier)
        .map(Some)
        .ok_or_else(|| format!("`{text}` is too large"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(options: RunOptions) -> Result<RunConfig, String> {
        RunConfig::resolve(options).map_err(|error| error.to_string())
    }

    #[test]
    fn budgets_parse() {
        assert_eq!(parse_budget("200k"), Ok(Some(200_000)));
        assert_eq!(parse_budget("80M"), Ok(Some(80_000_000)));
        assert_eq!(parse_budget("unlimited"), Ok(None));
        assert!(parse_budget("-5").unwrap_err().contains("whole number"));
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

    #[test]
    fn file_fields_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.toml");
        std::fs::write(&path, "version = 1\ngenerater = \"RegretBFS\"\n").unwrap();
        let error = RunOptions::from_file(&path).unwrap_err().to_string();
        assert!(error.contains("generater"), "{error}");
        std::fs::write(&path, "version = 2\n").unwrap();
        assert!(RunOptions::from_file(&path)
            .unwrap_err()
            .to_string()
            .contains("version must be 1"));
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
}
