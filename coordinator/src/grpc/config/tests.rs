//! Tests of `config.rs`: the resolution of every flag and file field, and a fuzzed file.

use super::*;
use cursus_common::config_file::{ConfigFile, Overlay};
use std::path::Path;

#[test]
fn a_token_is_required_and_flags_override_the_file() {
    let error = ServerConfig::resolve(ServerOptions::default(), None).unwrap_err();
    assert!(error.to_string().contains("token"), "{error}");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("coordinator.toml");
    std::fs::write(
        &path,
        "version = 1\nworker_timeout = 3\nlisten = \"127.0.0.1:0\"\nmetrics_listen = \"127.0.0.1:9464\"\n",
    )
    .unwrap();
    let options = ServerOptions::from_file(&path)
        .unwrap()
        .overridden_by(ServerOptions {
            worker_timeout: Some(2.0),
            ..Default::default()
        });
    let config = ServerConfig::resolve(options, Some("t".into())).unwrap();
    assert_eq!(config.worker_timeout, Duration::from_secs(2));
    assert_eq!(config.listen.port(), 0);
    assert_eq!(config.heartbeat_interval(), Duration::from_secs(2) / 3);
    assert_eq!(
        config.metrics_listen,
        Some("127.0.0.1:9464".parse().unwrap())
    );
    assert_eq!(
        ServerConfig::resolve(ServerOptions::default(), Some("t".into()))
            .unwrap()
            .metrics_listen,
        None,
        "no metrics endpoint unless asked for"
    );
    // A bad address in the file names its field and line.
    let bad = ServerOptions::from_toml(
        Path::new("server.toml"),
        "version = 1\nmetrics_listen = \"nowhere\"\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        bad.starts_with("configuration file server.toml: ")
            && bad.contains("metrics_listen")
            && bad.contains("line 2"),
        "{bad}"
    );
}

#[test]
fn bad_values_name_the_field() {
    let with = |options: ServerOptions| {
        ServerConfig::resolve(options, Some("t".into()))
            .unwrap_err()
            .to_string()
    };
    assert!(with(ServerOptions {
        worker_timeout: Some(0.0),
        ..Default::default()
    })
    .starts_with("worker-timeout:"));
    assert!(with(ServerOptions {
        max_message_bytes: Some(1000),
        ..Default::default()
    })
    .starts_with("max-message-bytes:"));
    assert!(with(ServerOptions {
        tls_cert: Some("c.pem".into()),
        ..Default::default()
    })
    .starts_with("tls:"));
    assert!(with(ServerOptions {
        max_connections: Some(0),
        ..Default::default()
    })
    .starts_with("max-connections:"));
    assert!(with(ServerOptions {
        handshake_timeout: Some(1e20),
        ..Default::default()
    })
    .starts_with("handshake-timeout:"));
    assert!(with(ServerOptions {
        idle_timeout: Some(5.0),
        keepalive_interval: Some(5.0),
        ..Default::default()
    })
    .starts_with("idle-timeout:"));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, "version = 1\nworker_timout = 3\n").unwrap();
    assert!(ServerOptions::from_file(&path)
        .unwrap_err()
        .to_string()
        .contains("worker_timout"));
}

#[test]
fn seconds_and_sizes_have_ranges() {
    let with = |options: ServerOptions| {
        ServerConfig::resolve(options, Some("t".into()))
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        with(ServerOptions {
            worker_timeout: Some(1e20),
            ..Default::default()
        }),
        "worker-timeout: 100000000000000000000 is out of range: expected seconds in 0.001..=86400"
    );
    assert_eq!(
        with(ServerOptions {
            no_worker_grace: Some(f64::NAN),
            ..Default::default()
        }),
        "no-worker-grace: NaN is out of range: expected seconds in 0.001..=604800"
    );
    assert!(with(ServerOptions {
        status_interval: Some(-1.0),
        ..Default::default()
    })
    .starts_with("status-interval: -1 is out of range"));
    assert!(with(ServerOptions {
        max_message_bytes: Some(usize::MAX),
        ..Default::default()
    })
    .starts_with("max-message-bytes: 18446744073709551615 is out of range"));
    assert_eq!(
        with(ServerOptions {
            finish_linger: Some(601.0),
            ..Default::default()
        }),
        "finish-linger: 601 is out of range: expected seconds in 0..=600"
    );
    let largest = ServerConfig::resolve(
        ServerOptions {
            worker_timeout: Some(MAX_INTERVAL_SECONDS),
            no_worker_grace: Some(MAX_GRACE_SECONDS),
            status_interval: Some(MAX_INTERVAL_SECONDS),
            max_message_bytes: Some(MAX_MAX_MESSAGE_BYTES),
            ..Default::default()
        },
        Some("t".into()),
    )
    .unwrap();
    assert_eq!(largest.no_worker_grace, Duration::from_secs(604_800));
    let defaults = ServerConfig::resolve(ServerOptions::default(), Some("t".into())).unwrap();
    assert_eq!(defaults.finish_linger, Duration::from_secs(5));
    let none = ServerConfig::resolve(
        ServerOptions {
            finish_linger: Some(0.0),
            ..Default::default()
        },
        Some("t".into()),
    )
    .unwrap();
    assert_eq!(none.finish_linger, Duration::ZERO);
}

#[test]
fn a_task_set_whose_fetch_reply_exceeds_the_message_limit_is_refused_naming_the_flag() {
    use cursus_common::registry::DomainKind;
    let config = ServerConfig::resolve(ServerOptions::default(), Some("t".into())).unwrap();
    let shipped = TaskSet::shipped(DomainKind::Synthetic);
    // A comment makes the file as large as wanted without changing the task set.
    let padded = |bytes: usize| {
        let content = format!("# {}\n{}", "x".repeat(bytes), shipped.content);
        TaskSet::parse(DomainKind::Synthetic, "big.txt", content).unwrap()
    };
    assert!(config.check_task_set(&shipped).is_ok());
    let big = padded(DEFAULT_MAX_MESSAGE_BYTES);
    let reply = cursus_proto::convert::task_set_content(&big).encoded_len();
    assert!(reply > DEFAULT_MAX_MESSAGE_BYTES);
    let error = config.check_task_set(&big).unwrap_err().to_string();
    assert_eq!(
        error,
        format!("max-message-bytes: the task set big.txt takes {reply} bytes as a FetchTaskSet reply, more than the limit of 4194304 bytes, so no worker could fetch it: give --max-message-bytes {reply} or more (at most 1073741824)")
    );
    // The size the message names is enough.
    let raised = ServerConfig::resolve(
        ServerOptions {
            max_message_bytes: Some(reply),
            ..Default::default()
        },
        Some("t".into()),
    )
    .unwrap();
    assert!(raised.check_task_set(&big).is_ok());
    let just_over = ServerConfig {
        max_message_bytes: reply - 1,
        ..raised
    };
    assert!(just_over.check_task_set(&big).is_err());
}

#[test]
fn the_stall_timeout_defaults_to_four_evaluation_timeouts() {
    let resolve = |options: ServerOptions| ServerConfig::resolve(options, Some("t".into()));
    let defaults = resolve(ServerOptions::default()).unwrap();
    assert_eq!(
        (defaults.evaluation_timeout, defaults.stall_timeout),
        (Duration::from_secs(1800), Duration::from_secs(7200))
    );
    let short = resolve(ServerOptions {
        evaluation_timeout: Some(2.5),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(short.stall_timeout, Duration::from_secs(10));
    let both = resolve(ServerOptions {
        evaluation_timeout: Some(60.0),
        stall_timeout: Some(30.0),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(
        (both.evaluation_timeout, both.stall_timeout),
        (Duration::from_secs(60), Duration::from_secs(30))
    );
    let error = |options| resolve(options).unwrap_err().to_string();
    assert_eq!(
        error(ServerOptions {
            evaluation_timeout: Some(0.0),
            ..Default::default()
        }),
        "evaluation-timeout: 0 is out of range: expected seconds in 0.001..=604800"
    );
    assert_eq!(
        error(ServerOptions {
            stall_timeout: Some(1e9),
            ..Default::default()
        }),
        "stall-timeout: 1000000000 is out of range: expected seconds in 0.001..=2419200"
    );
    // The longest evaluation timeout still gives a default stall timeout in range.
    let longest = resolve(ServerOptions {
        evaluation_timeout: Some(MAX_GRACE_SECONDS),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(longest.stall_timeout.as_secs_f64(), MAX_STALL_SECONDS);
}

#[test]
fn an_unreadable_token_file_is_called_a_token_file() {
    let error = ServerConfig::resolve(
        ServerOptions {
            token_file: Some("/no/such/token".into()),
            ..Default::default()
        },
        None,
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.starts_with("cannot read token file /no/such/token: "),
        "{error}"
    );
}

/// Property test over generated server files (bounded, seeded): never a panic; a valid
/// configuration whose periods lie in their ranges, or a typed error naming a field.
mod fuzz {
    use super::*;
    use proptest::prelude::*;
    use proptest::sample::select;
    use proptest::test_runner::Config;

    fn value() -> BoxedStrategy<String> {
        prop_oneof![
            3 => (0u32..100_000).prop_map(|v| (f64::from(v) / 100.0).to_string()),
            2 => any::<i64>().prop_map(|v| v.to_string()),
            2 => any::<f64>().prop_map(|v| format!("{v:?}")),
            2 => select(vec![
                "0", "0.001", "0.0009", "86400", "86400.5", "604800", "604801", "1e20",
                "-1.0", "nan", "inf", "2097152", "2097151", "1073741824", "1073741825",
                "true", "\"10\"", "\"127.0.0.1:0\"", "\"0.0.0.0:50051\"", "\"localhost\"",
                "\"/no/such/file\"", "\"\"",
            ])
            .prop_map(String::from),
        ]
        .boxed()
    }

    fn document() -> BoxedStrategy<String> {
        const KEYS: &[&str] = &[
            "listen",
            "token_file",
            "tls_cert",
            "tls_key",
            "worker_timeout",
            "no_worker_grace",
            "status_interval",
            "max_message_bytes",
            "evaluation_timeout",
            "stall_timeout",
            "finish_linger",
            "worker_timout",
        ];
        prop::collection::vec((select(KEYS.to_vec()), value()), 0..6)
            .prop_map(|pairs| {
                let mut seen = Vec::new();
                let mut text = String::from("version = 1\n");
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

    fn config() -> Config {
        cursus_common::testing::proptest_config(256, 0x7365_7276_6572)
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn any_server_file_gives_a_valid_configuration_or_a_named_error(text in document()) {
            let path = Path::new("fuzz.toml");
            let resolved = ServerOptions::from_toml(path, &text)
                .map_err(ConfigError::from)
                .and_then(|options| ServerConfig::resolve(options, Some("t".into())));
            match resolved {
                Ok(config) => {
                    let (min, day) = (Duration::from_millis(1), Duration::from_secs(86_400));
                    prop_assert!((min..=day).contains(&config.worker_timeout), "{text}");
                    prop_assert!((min..=day).contains(&config.status_interval), "{text}");
                    prop_assert!((min..=day * 7).contains(&config.no_worker_grace), "{text}");
                    prop_assert!((min..=day * 7).contains(&config.evaluation_timeout), "{text}");
                    prop_assert!((min..=day * 28).contains(&config.stall_timeout), "{text}");
                    prop_assert!((MIN_MAX_MESSAGE_BYTES..=MAX_MAX_MESSAGE_BYTES).contains(&config.max_message_bytes));
                    prop_assert!(config.finish_linger <= Duration::from_secs(600), "{text}");
                    prop_assert!(config.heartbeat_interval() <= config.worker_timeout.max(Duration::from_millis(10)));
                }
                Err(ConfigError::File(cursus_common::config_file::ConfigFileError::Parse { path: file, message })) => {
                    prop_assert_eq!(file.as_path(), path);
                    prop_assert!(!message.is_empty());
                }
                Err(ConfigError::Invalid(InvalidField { field, reason })) => {
                    let fields = ["tls", "worker-timeout", "no-worker-grace", "status-interval", "max-message-bytes", "evaluation-timeout", "stall-timeout", "finish-linger"];
                    prop_assert!(fields.contains(&field), "{field}: {reason}");
                }
                Err(other) => prop_assert!(false, "unexpected error kind: {other}"),
            }
        }
    }
}
