//! Tests of `run_config.rs`: the resolution of every flag and file field, and a fuzzed file.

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
    let error =
        resolve(from_toml("version = 1\n[evaluation]\ntest_episodes = 0\n").unwrap()).unwrap_err();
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
            format!("score-seeds: {refused} is out of range: expected a whole number in 1..=1000")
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
            format!(
                "verify-share: {share} is out of range: expected a share strictly between 0 and 1"
            )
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
        from_toml("version = 1\nverify_top = 2\nverify_share = 0.5\nverify_rounds = 3\n").unwrap();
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
    let options = from_toml("version = 1\nverify_top = 1\nverify_horizon = \"test\"\n").unwrap();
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
