//! Logging set-up: tracing-subscriber with text or JSON lines on stderr, colours only on a
//! terminal (text fields: [`crate::text_log`]; JSON lines: [`crate::json_log`]). The level:
//! `--log-filter` or `RUST_LOG` when given (it wins over everything), else `--verbose` (DEBUG for
//! cursus's own crates, INFO for the libraries), `--quiet` (WARN), or the command's default (the
//! filter takes `target=level` directives: [`filter`]). Read here, in the binary, and nowhere
//! deeper. In JSON mode the binary's own error messages are JSON
//! objects on stderr too ([`print_error`]).

use std::io::IsTerminal;
use std::sync::OnceLock;

use tracing_subscriber::filter::Targets;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;

/// The global `--verbose` / `--quiet` choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verbosity {
    /// `--quiet`: warnings and errors only.
    Quiet,
    /// Neither flag: the command's default level.
    Normal,
    /// `--verbose`: DEBUG for cursus's crates (per-node and per-batch lines).
    Verbose,
}

/// The crates whose DEBUG lines `--verbose` shows.
const OWN_CRATES: [&str; 5] = [
    "cursus",
    "cursus_common",
    "cursus_coordinator",
    "cursus_proto",
    "cursus_worker",
];

static VERBOSITY: OnceLock<Verbosity> = OnceLock::new();
static JSON: OnceLock<bool> = OnceLock::new();
static LOG_FILTER: OnceLock<Option<String>> = OnceLock::new();

/// Records the global flags once, before a command starts (`log_filter`: `--log-filter` or
/// `RUST_LOG`).
pub fn configure(format: &str, verbosity: Verbosity, log_filter: Option<String>) {
    let _ = VERBOSITY.set(verbosity);
    let _ = JSON.set(format == "json");
    let _ = LOG_FILTER.set(log_filter);
}

/// True if `--log-format json` was given: every line the process writes is a JSON object.
pub fn is_json() -> bool {
    JSON.get().copied().unwrap_or(false)
}

/// True if the raw command line asks for JSON logs (`--log-format json` or `--log-format=json`),
/// read before the flags are parsed, for the parse error itself.
pub fn json_requested(args: impl IntoIterator<Item = String>) -> bool {
    let args: Vec<String> = args.into_iter().collect();
    args.iter().any(|arg| arg == "--log-format=json")
        || args
            .windows(2)
            .any(|pair| pair[0] == "--log-format" && pair[1] == "json")
}

/// The filter directives for a command whose default level is `default_level`.
pub fn directives(default_level: &str, verbosity: Verbosity) -> String {
    match verbosity {
        Verbosity::Quiet => "warn".to_string(),
        Verbosity::Normal => default_level.to_string(),
        Verbosity::Verbose => {
            let own: Vec<String> = OWN_CRATES
                .iter()
                .map(|name| format!("{name}=debug"))
                .collect();
            format!("info,{}", own.join(","))
        }
    }
}

/// The filter: `--log-filter` (or `RUST_LOG`) when it is given and not empty, else
/// [`directives`]. One that is not a list of `target=level` directives is reported on stderr and
/// the default is used.
///
/// The filter is tracing-subscriber's [`Targets`] (targets and levels), not its `EnvFilter`:
/// `EnvFilter`'s span and field directives (`target[span{field=value}]=level`) need a regular
/// expression engine, whose two crates took 10–15 CPU-seconds of a fresh release build (about
/// 4 %; docs/benchmarks.md, "Build times"), and no command of cursus logs spans to filter on.
fn filter(log_filter: Option<String>, default_level: &str, verbosity: Verbosity) -> Targets {
    let default = || {
        directives(default_level, verbosity)
            .parse()
            .expect("the built-in directives parse")
    };
    match log_filter.filter(|value| !value.trim().is_empty()) {
        None => default(),
        Some(value) => value.parse().unwrap_or_else(|error| {
            print_warning(&format!(
                "the log filter {value:?} (--log-filter or RUST_LOG) is not a list of \
                 target=level directives ({error}); logging with the default level instead"
            ));
            default()
        }),
    }
}

/// Installs the global subscriber. `default_level` applies when no log filter (`--log-filter`,
/// `RUST_LOG`) and neither `--verbose` nor `--quiet` was given.
pub fn init(format: &str, default_level: &str) {
    let verbosity = VERBOSITY.get().copied().unwrap_or(Verbosity::Normal);
    let log_filter = LOG_FILTER.get().cloned().flatten();
    let filter = filter(log_filter, default_level, verbosity);
    // The builder's own level filter passes everything; `filter` decides.
    let builder = tracing_subscriber::fmt()
        .with_max_level(tracing::Level::TRACE)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    if format == "json" {
        builder
            .event_format(crate::json_log::JsonLines)
            .finish()
            .with(filter)
            .init();
    } else {
        builder
            .fmt_fields(crate::text_log::TextFields)
            .finish()
            .with(filter)
            .init();
    }
}

/// Prints a command's failure on stderr: `error: ...` as text, or one JSON object
/// (`{"level":"ERROR","message":"command failed","error":"..."}`) in JSON mode.
pub fn print_error(error: &dyn std::fmt::Display) {
    print_unlogged(
        serde_json::json!({
            "level": "ERROR",
            "message": "command failed",
            "error": error.to_string(),
        }),
        &format!("error: {error}"),
    );
}

/// Prints a warning from before the subscriber is installed: `warning: ...` as text, or one JSON
/// object (`{"level":"WARN","message":"..."}`) in JSON mode.
fn print_warning(message: &str) {
    print_unlogged(
        serde_json::json!({ "level": "WARN", "message": message }),
        &format!("warning: {message}"),
    );
}

/// Writes one line on stderr outside the subscriber: `json` in JSON mode, else `text`.
fn print_unlogged(json: serde_json::Value, text: &str) {
    if is_json() {
        eprintln!("{json}");
    } else {
        eprintln!("{text}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_is_requested_in_either_flag_spelling_only() {
        let args = |line: &str| line.split(' ').map(String::from).collect::<Vec<_>>();
        assert!(json_requested(args("cursus --log-format json run --bad")));
        assert!(json_requested(args("cursus run --log-format=json --bad")));
        assert!(!json_requested(args("cursus --log-format text run")));
        assert!(!json_requested(args("cursus run --tasks json")));
    }

    #[test]
    fn verbose_shows_debug_of_cursus_only_and_quiet_warnings() {
        assert_eq!(directives("info", Verbosity::Normal), "info");
        assert_eq!(directives("warn", Verbosity::Normal), "warn");
        assert_eq!(directives("info", Verbosity::Quiet), "warn");
        let verbose = directives("warn", Verbosity::Verbose);
        assert!(verbose.starts_with("info,"), "{verbose}");
        assert!(
            verbose.contains("cursus_coordinator=debug") && verbose.contains("cursus_worker=debug")
        );
        assert!(verbose.parse::<Targets>().is_ok(), "{verbose}");
    }

    #[test]
    fn rust_log_wins_when_set_and_a_malformed_one_falls_back_to_the_default() {
        use tracing::Level;
        let enabled =
            |targets: &Targets, target: &str, level: Level| targets.would_enable(target, &level);
        let set = filter(
            Some("warn,cursus_coordinator::grpc::service=debug".to_string()),
            "info",
            Verbosity::Quiet,
        );
        assert!(enabled(
            &set,
            "cursus_coordinator::grpc::service",
            Level::DEBUG
        ));
        assert!(!enabled(&set, "cursus_coordinator::run", Level::INFO));
        let unset = filter(None, "info", Verbosity::Normal);
        assert!(enabled(&unset, "cursus_coordinator::run", Level::INFO));
        assert!(!enabled(&unset, "cursus_coordinator::run", Level::DEBUG));
        let empty = filter(Some(" ".to_string()), "warn", Verbosity::Normal);
        assert!(!enabled(&empty, "cursus", Level::INFO));
        let malformed = filter(Some("cursus=loud".to_string()), "info", Verbosity::Normal);
        assert!(enabled(&malformed, "cursus", Level::INFO));
        assert!(!enabled(&malformed, "cursus", Level::DEBUG));
    }
}
