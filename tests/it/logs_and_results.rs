//! What `cursus run` tells a machine reading its output: JSON mode writes nothing but JSON objects
//! (summary and errors included) with typed fields, the periodic status line, one INFO line per
//! committed node, `--verbose` / `--quiet` and `RUST_LOG`; and the files beside the results JSON
//! (the evaluations as CSV, the anytime trace as SVG).

use std::path::Path;
use std::process::Output;

use serde_json::Value;

use crate::support::{self, cursus_command, text};

/// Runs `cursus ARGS` in `directory` with `RUST_LOG` set to `rust_log` (or unset).
fn cursus(arguments: &[&str], directory: &Path, rust_log: Option<&str>) -> Output {
    let mut command = cursus_command(directory, arguments);
    match rust_log {
        Some(filter) => command.env("RUST_LOG", filter),
        None => command.env_remove("RUST_LOG"),
    };
    command.output().expect("cursus runs")
}

/// Runs `cursus --log-format json run ARGS` in `directory` (`RUST_LOG` unset).
fn json_mode(arguments: &[&str], directory: &Path) -> Output {
    let mut all = vec!["--log-format", "json", "run"];
    all.extend_from_slice(arguments);
    cursus(&all, directory, None)
}

/// [`json_mode`], checked to have succeeded.
fn json_run(arguments: &[&str], directory: &Path) -> Output {
    let output = json_mode(arguments, directory);
    assert!(output.status.success(), "{}", text(&output.stderr));
    output
}

/// Every line of `bytes` as a JSON object (panics naming the first line that is not one).
fn json_lines(bytes: &[u8]) -> Vec<Value> {
    text(bytes)
        .lines()
        .map(|line| {
            let value: Value = serde_json::from_str(line)
                .unwrap_or_else(|error| panic!("not a JSON line ({error}): {line}"));
            assert!(value.is_object(), "not an object: {line}");
            value
        })
        .collect()
}

fn with_message<'a>(lines: &'a [Value], message: &str) -> Vec<&'a Value> {
    lines
        .iter()
        .filter(|line| line["message"] == message)
        .collect()
}

/// A field holding a curriculum: a JSON list of task names (`["4","pit_min"]`).
fn names(field: &Value) -> Vec<String> {
    field
        .as_array()
        .unwrap_or_else(|| panic!("not a list: {field}"))
        .iter()
        .map(|name| {
            name.as_str()
                .unwrap_or_else(|| panic!("not a name: {name}"))
                .to_string()
        })
        .collect()
}

#[test]
fn json_mode_writes_only_json_objects_with_typed_fields_and_a_status_line() {
    let dir = tempfile::tempdir().unwrap();
    let output = json_run(
        &[
            "--budget",
            "300k",
            "--workers",
            "1",
            "--status-interval",
            "0.02",
        ],
        dir.path(),
    );
    // stdout: the summary, one object.
    let stdout = json_lines(&output.stdout);
    assert_eq!(stdout.len(), 1, "{}", text(&output.stdout));
    let summary = &stdout[0];
    assert_eq!(summary["message"], "summary");
    assert_eq!(summary["budget"], 300_000);
    assert_eq!(summary["unit"], "steps");
    assert!(summary["spent"].as_u64().unwrap() <= 300_000);
    assert!(summary["score"].is_f64());
    let best: Vec<String> = summary["best_curriculum"]
        .as_array()
        .expect("the best curriculum is a list")
        .iter()
        .map(|name| name.as_str().unwrap().to_string())
        .collect();
    let evaluations = summary["evaluations"].as_u64().unwrap() as usize;
    assert!(evaluations > 10, "{summary}");
    // stderr: every log line an object, numbers as numbers.
    let logs = json_lines(&output.stderr);
    let started = with_message(&logs, "run started");
    assert_eq!(started.len(), 1);
    assert_eq!(started[0]["budget"], 300_000, "{}", started[0]);
    assert_eq!(started[0]["seed"], 1);
    assert!(
        started[0]["settings"]["target_episodes"].is_u64(),
        "the settings are an object: {}",
        started[0]
    );
    let committed = with_message(&logs, "node committed");
    assert_eq!(
        committed.len(),
        evaluations,
        "one INFO line per committed node"
    );
    // No other INFO line names a node, but the one that says which node the budget left out.
    assert!(logs.iter().all(|line| line["level"] != "INFO"
        || line["node"].is_null()
        || line["message"] == "node committed"
        || line["message"] == "budget spent: node left out"));
    assert_eq!(
        names(&committed[0]["node"]),
        Vec::<String>::new(),
        "the root first"
    );
    for line in &committed {
        assert!(line["score"].is_f64() && line["cost"].is_u64(), "{line}");
        let (spent, left) = (
            line["spent"].as_u64().unwrap(),
            line["budget_left"].as_u64(),
        );
        assert_eq!(left, Some(300_000 - spent), "{line}");
    }
    let status = with_message(&logs, "status");
    assert!(
        !status.is_empty(),
        "a status line every 20 ms of a run of about 0.3 s"
    );
    for line in &status {
        assert!(
            line["evaluations"].is_u64() && line["spent"].is_u64(),
            "{line}"
        );
        assert!(
            line["budget_left"].is_u64() && line["rate"].is_number(),
            "{line}"
        );
        if line["spent"].as_u64().unwrap() > 0 {
            assert!(line["eta_seconds"].is_number(), "{line}");
            assert!(line["best_score"].is_f64(), "{line}");
            assert!(names(&line["best_curriculum"]).len() <= 3, "{line}");
        }
    }
    let finished = with_message(&logs, "run finished");
    assert_eq!(finished.len(), 1);
    assert_eq!(names(&finished[0]["best_curriculum"]), best);
    assert_eq!(finished[0]["best_score"], summary["score"]);
    assert_eq!(finished[0]["evaluations"], summary["evaluations"]);
}

#[test]
fn an_unlimited_budget_is_absent_from_the_logs_and_null_in_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let output = json_run(
        &["--domain", "synthetic", "--budget", "unlimited"],
        dir.path(),
    );
    let summary = &json_lines(&output.stdout)[0];
    assert!(summary["budget"].is_null(), "{summary}");
    let logs = json_lines(&output.stderr);
    let started = with_message(&logs, "run started")[0];
    assert!(started.get("budget").is_none(), "{started}");
    let committed = with_message(&logs, "node committed");
    // The synthetic domain's whole tree: 1 + 5 + 5·4 + 5·4·3 = 86 nodes.
    assert_eq!(committed.len(), 86);
    assert!(committed
        .iter()
        .all(|line| line.get("budget_left").is_none()));
    assert!(committed.iter().all(|line| line["spent"].is_u64()));
}

#[test]
fn in_json_mode_an_error_is_a_json_object_too() {
    let dir = tempfile::tempdir().unwrap();
    let output = json_mode(&["--budget", "lots"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(output.stdout.is_empty());
    let lines = json_lines(&output.stderr);
    assert_eq!(lines.len(), 1, "{}", text(&output.stderr));
    assert_eq!(lines[0]["level"], "ERROR");
    assert!(
        lines[0]["error"].as_str().unwrap().starts_with("budget:"),
        "{}",
        lines[0]
    );
    // A flag clap refuses is a JSON object too, exit 2; `--help` stays text.
    let output = json_mode(&["--no-such-flag"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    let lines = json_lines(&output.stderr);
    assert_eq!(lines.len(), 1, "{}", text(&output.stderr));
    assert!(
        lines[0]["error"]
            .as_str()
            .unwrap()
            .contains("--no-such-flag"),
        "{}",
        lines[0]
    );
    let help = json_mode(&["--help"], dir.path());
    assert!(help.status.success());
    assert!(text(&help.stdout).contains("Usage:"));
}

#[test]
fn verbose_and_quiet_set_the_level_and_rust_log_wins() {
    let run = ["run", "--domain", "synthetic", "--budget", "50k"];
    // A fresh directory each time, so that every run trains (and logs `batch evaluated`).
    let stderr = |global: &[&str], rust_log: Option<&str>| {
        let dir = tempfile::tempdir().unwrap();
        let arguments: Vec<&str> = global.iter().chain(&run).copied().collect();
        let output = cursus(&arguments, dir.path(), rust_log);
        assert!(output.status.success(), "{}", text(&output.stderr));
        text(&output.stderr)
    };
    // Off a terminal the default is INFO: per-node lines, no per-batch DEBUG lines.
    let normal = stderr(&[], None);
    assert!(normal.contains("node committed") && !normal.contains("batch evaluated"));
    let verbose = stderr(&["--verbose"], None);
    assert!(verbose.contains("batch evaluated"), "{verbose}");
    let quiet = stderr(&["--quiet"], None);
    assert!(
        !quiet.contains(" INFO ") && !quiet.contains("node committed"),
        "{quiet}"
    );
    let overridden = stderr(&["--verbose"], Some("warn"));
    assert!(!overridden.contains("batch evaluated") && !overridden.contains("node committed"));
    // Directives per target: the driver's per-node lines, not the run's own.
    let targeted = stderr(
        &[],
        Some("warn,cursus_coordinator::driver::search_run=info"),
    );
    assert!(
        targeted.contains("node committed") && !targeted.contains("run finished"),
        "{targeted}"
    );
    // A malformed RUST_LOG is named, and the default level logs.
    let malformed = stderr(&[], Some("cursus=loud"));
    assert!(
        malformed.contains("warning: the log filter \"cursus=loud\" (--log-filter or RUST_LOG)")
            && malformed.contains("node committed"),
        "{malformed}"
    );
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(&["--verbose", "--quiet", "run"], dir.path(), None);
    assert_eq!(output.status.code(), Some(2), "the two flags conflict");
}

#[test]
fn the_evaluations_csv_and_the_trace_figure_sit_beside_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(
        &["run", "--budget", "300k", "--output", "out/run.json"],
        dir.path(),
        Some("warn"),
    );
    assert!(output.status.success(), "{}", text(&output.stderr));
    let results = support::results(&dir.path().join("out/run.json"));
    let evaluations = results["evaluations"].as_array().unwrap();
    let csv = std::fs::read_to_string(dir.path().join("out/run.evaluations.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("index,curriculum,length,score,policy_change,source_steps,source_episodes,target_steps,target_episodes,capped_configurations,cost,cumulative_cost,best_score_so_far,from_cache")
    );
    let rows: Vec<Vec<&str>> = lines.map(|line| line.split(',').collect()).collect();
    assert_eq!(rows.len(), evaluations.len());
    for (row, evaluation) in rows.iter().zip(evaluations) {
        assert_eq!(row.len(), 14, "{row:?}");
        let curriculum: Vec<&str> = evaluation["curriculum"]
            .as_array()
            .unwrap()
            .iter()
            .map(|name| name.as_str().unwrap())
            .collect();
        assert_eq!(row[0], evaluation["index"].to_string());
        assert_eq!(row[1], curriculum.join(" "));
        assert_eq!(row[2], curriculum.len().to_string());
        // serde_json's default float parser may land one ULP away from the written value.
        let same = |index: usize, field: &str| {
            let csv = row[index].parse::<f64>().unwrap();
            let json = evaluation[field].as_f64().unwrap();
            let ulps = (csv - json).abs() / (f64::EPSILON * json.abs().max(1.0));
            assert!(ulps <= 2.0, "{field}: {csv} in the CSV, {json} in the JSON");
        };
        same(3, "score");
        same(4, "policy_change");
        for (index, field) in [
            (5, "source_steps"),
            (6, "source_episodes"),
            (7, "target_steps"),
            (8, "target_episodes"),
            (9, "capped_configurations"),
            (10, "cost"),
            (11, "cumulative_cost"),
        ] {
            assert_eq!(row[index], evaluation[field].to_string(), "{field}");
        }
        same(12, "best_score_so_far");
        assert_eq!(row[13], evaluation["from_cache"].to_string());
    }
    let svg = std::fs::read_to_string(dir.path().join("out/run.trace.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("budget spent (steps)") && svg.contains("best so far"));
    // One dot per evaluation, plus the legend's.
    assert_eq!(svg.matches("<circle").count(), evaluations.len() + 1);
}
