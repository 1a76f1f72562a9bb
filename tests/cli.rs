//! The `cursus` binary as a user runs it: the main job's summary, `tasks check`, and one clear
//! message for each kind of bad option.

use std::process::{Command, Output};

fn cursus(arguments: &[&str], directory: &std::path::Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cursus"))
        .args(arguments)
        .current_dir(directory)
        .output()
        .expect("cursus runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn run_prints_the_best_curriculum_and_writes_the_results_file() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(&["run", "--budget", "300k", "--workers", "2"], dir.path());
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stdout = text(&output.stdout);
    assert!(stdout.contains("best curriculum: "), "{stdout}");
    assert!(stdout.contains("of 300000 steps in"), "{stdout}");
    let path = stdout
        .lines()
        .find_map(|line| line.strip_prefix("results:"))
        .unwrap()
        .trim();
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join(path)).unwrap()).unwrap();
    assert_eq!(
        results["settings"]["search"]["generator"],
        "SourceTaskUtilityLazyDFS"
    );
    assert_eq!(results["settings"]["sources"].as_array().unwrap().len(), 9);
    let evaluations = results["evaluations"].as_array().unwrap();
    assert!(evaluations.len() > 10);
    assert_eq!(evaluations[0]["curriculum"], serde_json::json!([]));
    let last = evaluations.last().unwrap();
    assert!(last["cumulative_cost"].as_u64().unwrap() <= 300_000);
    // Log lines are structured (non-terminal stderr): one per committed node.
    let stderr = text(&output.stderr);
    assert!(
        stderr.contains("node committed") && stderr.contains("budget_left="),
        "{stderr}"
    );
    assert!(dir.path().join(".cursus/cache").is_dir());
}

#[test]
fn json_logs_are_one_object_per_line() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(
        &[
            "--log-format",
            "json",
            "run",
            "--domain",
            "synthetic",
            "--budget",
            "50k",
        ],
        dir.path(),
    );
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stderr = text(&output.stderr);
    let lines: Vec<serde_json::Value> = stderr
        .lines()
        .map(|line| serde_json::from_str(line).expect("a JSON log line"))
        .collect();
    assert!(lines
        .iter()
        .any(|line| line["message"] == "node committed" && line["score"].is_number()));
}

#[test]
fn bad_options_fail_at_start_with_one_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    for (arguments, expected) in [
        (
            vec!["run", "--generator", "FooDFS"],
            "generator: unknown curriculum generator `FooDFS`; valid names are: RegretDFS",
        ),
        (
            vec!["run", "--budget", "-5"],
            "budget: `-5` is not a budget",
        ),
        (
            vec!["run", "--max-length", "12"],
            "max-length: L = 12 must be between 1 and the number of sources (9)",
        ),
        (
            vec!["run", "--sources", "4,nope"],
            "sources: unknown source task `nope`",
        ),
        (
            vec!["run", "--tasks", "missing.txt"],
            "cannot read task file missing.txt",
        ),
        (vec!["run", "--domain", "chess"], "unknown domain `chess`"),
        (
            vec!["run", "--config", "none.toml"],
            "cannot read configuration file none.toml",
        ),
    ] {
        let output = cursus(&arguments, dir.path());
        assert_eq!(output.status.code(), Some(2), "{arguments:?}");
        let stderr = text(&output.stderr);
        assert!(stderr.contains(expected), "{arguments:?}: {stderr}");
        assert_eq!(
            stderr.lines().count(),
            1,
            "{arguments:?}: one line: {stderr}"
        );
    }
}

#[test]
fn tasks_check_reports_located_errors_and_solutions() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "[broken]  width=4 height=2\n<.XE\n###\n").unwrap();
    let shipped = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/common/tasks/blockdude-maps.txt"
    );
    let output = cursus(
        &["tasks", "check", shipped, bad.to_str().unwrap()],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(1));
    let stdout = text(&output.stdout);
    assert!(
        stdout.contains("pit") && stdout.contains("solvable in 10 steps"),
        "{stdout}"
    );
    let stderr = text(&output.stderr);
    assert!(
        stderr.contains("bad.txt:2:3:"),
        "unknown symbol located: {stderr}"
    );
    assert!(
        stderr.contains("bad.txt:3:"),
        "ragged row located: {stderr}"
    );
}
