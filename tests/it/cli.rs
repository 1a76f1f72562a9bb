//! The `cursus` binary as a user runs it: the main job's summary, `tasks check`, and one clear
//! message for each kind of bad option.

use std::process::Output;

use crate::support::{self, assert_contains_each, cursus, cursus_command, field_value, text};

/// Checks that `cursus ARGUMENTS` failed at start (exit 2) with a message holding `expected`;
/// returns stderr.
fn assert_usage_error(output: &Output, arguments: &[&str], expected: &str) -> String {
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{arguments:?}: {stderr}");
    assert!(stderr.contains(expected), "{arguments:?}: {stderr}");
    stderr
}

/// Checks that `cursus ARGUMENTS` failed at start (exit 2) with one line holding `expected`.
fn assert_one_line_usage_error(output: &Output, arguments: &[&str], expected: &str) {
    let stderr = assert_usage_error(output, arguments, expected);
    assert_eq!(
        stderr.lines().count(),
        1,
        "{arguments:?}: one line: {stderr}"
    );
}

#[test]
fn run_prints_the_best_curriculum_and_writes_the_results_file() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(dir.path(), &["run", "--budget", "300k", "--workers", "2"]);
    let results = results(&output, dir.path());
    let stdout = text(&output.stdout);
    assert_contains_each(&stdout, &["best curriculum: ", "of 300000 steps in"]);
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
    // Only a failed run's file says how it ended.
    assert!(results.get("status").is_none() && results.get("error").is_none());
    // Log lines are structured (non-terminal stderr): one per committed node.
    let stderr = text(&output.stderr);
    assert_contains_each(&stderr, &["node committed", "budget_left="]);
    assert!(dir.path().join(".cursus/cache").is_dir());
}

/// The chain domain's shipped task file.
const CHAIN_TASKS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/common/tasks/chain.txt");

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
            vec!["run", "--tasks", CHAIN_TASKS],
            "is a task file of the chain domain, not of blockdude: name its domain (--domain chain",
        ),
        (
            vec!["run", "--config", "none.toml"],
            "cannot read configuration file none.toml",
        ),
    ] {
        let output = cursus(dir.path(), &arguments);
        assert_one_line_usage_error(&output, &arguments, expected);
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
        dir.path(),
        &["tasks", "check", shipped, bad.to_str().unwrap()],
    );
    assert_eq!(output.status.code(), Some(1));
    let stdout = text(&output.stdout);
    assert_contains_each(&stdout, &["pit", "solvable in 10 steps"]);
    // The unknown symbol and the ragged row, located.
    assert_contains_each(&text(&output.stderr), &["bad.txt:2:3:", "bad.txt:3:"]);
}

#[test]
fn out_of_range_numbers_fail_at_start_with_the_range() {
    let dir = tempfile::tempdir().unwrap();
    for (arguments, expected) in [
        (
            vec!["run", "--workers", "20000"],
            "workers: 20000 is out of range: expected a whole number in 1..=256",
        ),
        (
            vec!["run", "--workers", "0"],
            "workers: 0 is out of range: expected a whole number in 1..=256",
        ),
        (
            vec!["experiment", "--workers", "20000"],
            "workers: 20000 is out of range: expected a whole number in 1..=256",
        ),
        (
            vec!["coordinator", "--worker-timeout", "1e20"],
            "worker-timeout: 100000000000000000000 is out of range: expected seconds in 0.001..=86400",
        ),
        (
            vec!["coordinator", "--no-worker-grace", "1e20"],
            "no-worker-grace: 100000000000000000000 is out of range: expected seconds in 0.001..=604800",
        ),
        (
            vec!["coordinator", "--status-interval", "1e20"],
            "status-interval: 100000000000000000000 is out of range: expected seconds in 0.001..=86400",
        ),
        (
            vec!["coordinator", "--status-interval", "NaN"],
            "status-interval: NaN is out of range",
        ),
        (
            vec!["coordinator", "--max-message-bytes", "18446744073709551615"],
            "max-message-bytes: 18446744073709551615 is out of range",
        ),
    ] {
        let output = cursus_command(dir.path(), &arguments)
            .env("CURSUS_TOKEN", "cli-test-token")
            .output()
            .expect("cursus runs");
        assert_one_line_usage_error(&output, &arguments, expected);
    }
    // Bench flags are checked by the flag parser (exit 2, its usual usage hint after the line).
    for (arguments, expected) in [
        (
            vec!["bench", "--seconds", "1e20"],
            "100000000000000000000 is out of range: expected seconds in 0.001..=3600",
        ),
        (
            vec!["bench", "--tree-workers", "1,0"],
            "`0` is out of range: expected a whole number in 1..=256",
        ),
    ] {
        assert_usage_error(&cursus(dir.path(), &arguments), &arguments, expected);
    }
    // A recorded study that cannot be replayed is refused before anything is measured.
    std::fs::write(dir.path().join("nodes.csv"), "seed,curriculum\n1,\n").unwrap();
    let output = cursus(
        dir.path(),
        &["bench", "--only", "study", "--recorded-study", "nodes.csv"],
    );
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("error: nodes.csv line 1: no column `train_score`"),
        "{stderr}"
    );
}

#[test]
fn messages_name_the_problem_plainly() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("v2.toml"), "version = 2\n").unwrap();
    for (arguments, expected) in [
        (
            vec!["run", "--sources", "4,4"],
            "sources: source task `4` is listed twice",
        ),
        (
            vec!["run", "--config", "v2.toml"],
            "version: v2.toml: version must be 1, found 2",
        ),
    ] {
        assert_usage_error(&cursus(dir.path(), &arguments), &arguments, expected);
    }
    let output = cursus_command(
        dir.path(),
        &["coordinator", "--token-file", "no-such-token"],
    )
    .env_remove("CURSUS_TOKEN")
    .output()
    .expect("cursus runs");
    let stderr = text(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("cannot read token file no-such-token:")
            && !stderr.contains("configuration"),
        "{stderr}"
    );
}

/// The results file a finished `cursus run` names on stdout, as bytes.
fn results_bytes(output: &Output, directory: &std::path::Path) -> Vec<u8> {
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stdout = text(&output.stdout);
    let path = stdout
        .lines()
        .find_map(|line| line.strip_prefix("results:"))
        .unwrap_or_else(|| panic!("no results line: {stdout}"))
        .trim()
        .to_string();
    std::fs::read(directory.join(path)).unwrap()
}

/// The results file a finished `cursus run` names on stdout.
fn results(output: &Output, directory: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&results_bytes(output, directory)).unwrap()
}

#[test]
fn a_config_file_may_set_one_evaluation_field_and_an_integer_budget() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("run.toml"),
        "version = 1\ndomain = \"synthetic\"\nbudget = 50000\n[evaluation]\ntest_episodes = 3\n[evaluation.convergence]\npatience = 2\n",
    )
    .unwrap();
    let output = cursus(dir.path(), &["run", "--config", "run.toml"]);
    let results = results(&output, dir.path());
    assert!(text(&output.stdout).contains("of 50000 steps in"));
    let evaluation = &results["settings"]["evaluation"];
    // The two fields set, and the synthetic defaults for the rest (target_episodes 1, window 1).
    assert_eq!(evaluation["test_episodes"], 3);
    assert_eq!(evaluation["convergence"]["patience"], 2);
    assert_eq!(evaluation["target_episodes"], 1);
    assert_eq!(evaluation["convergence"]["window"], 1);
}

#[test]
fn results_files_are_byte_identical_for_any_number_of_workers() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let arguments = |workers| vec!["run", "--budget", "150k", "--workers", workers];
    let first = results_bytes(&cursus(one.path(), &arguments("1")), one.path());
    let second = results_bytes(&cursus(two.path(), &arguments("2")), two.path());
    assert!(first == second, "the results files differ");
}

#[test]
fn an_unwritable_output_fails_before_the_search_and_leaves_no_temporary_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("blocker"), "a file, not a directory").unwrap();
    std::fs::create_dir(dir.path().join("a-directory")).unwrap();
    for output_path in ["blocker/results.json", "a-directory"] {
        let output = cursus(
            dir.path(),
            &["run", "--domain", "synthetic", "--output", output_path],
        );
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{output_path}: {stderr}");
        assert!(
            stderr.contains(&format!("cannot write the results file {output_path}")),
            "{output_path}: {stderr}"
        );
        assert!(
            !stderr.contains("node committed"),
            "failed before the search: {stderr}"
        );
    }
    let mut left: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["a-directory", "blocker"], "nothing else written");
    assert_eq!(
        std::fs::read_dir(dir.path().join("a-directory"))
            .unwrap()
            .count(),
        0
    );
}

#[test]
fn the_default_max_length_is_lowered_to_the_number_of_sources_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(
        dir.path(),
        &["run", "--sources", "4,step", "--budget", "100k"],
    );
    let stderr = text(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert_contains_each(
        &stderr,
        &[
            "default max length exceeds the number of sources",
            "default=3",
            "sources=2",
        ],
    );
    assert!(
        stderr.contains("max_length=2"),
        "the run uses L = 2: {stderr}"
    );
}

#[test]
fn an_interrupted_run_says_so_and_how_many_nodes_the_cache_keeps() {
    let dir = tempfile::tempdir().unwrap();
    let run = support::Process::spawn(
        "run",
        dir.path(),
        &["run", "--budget", "unlimited", "--workers", "1"],
    );
    run.wait_for(&["node committed"], 2, support::MINUTE);
    run.signal(libc::SIGINT);
    let (status, _, log) = run.wait_exit(support::MINUTE);
    assert_eq!(status.code(), Some(130), "{}", log.join("\n"));
    let last = log.last().expect("a last line");
    assert!(
        last.starts_with("error: interrupted: the cache at .cursus/cache keeps the ")
            && last.ends_with(
                "node(s) committed so far; run the same command again to resume from them"
            ),
        "{last}"
    );
    // At least the two nodes seen committed; the number is what the log's commits say.
    let kept: usize = last
        .split("keeps the ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|count| count.parse().ok())
        .unwrap_or_else(|| panic!("no count in {last}"));
    let committed = log
        .iter()
        .filter(|line| line.contains("node committed"))
        .count();
    assert!(
        kept >= 2 && kept == committed,
        "{kept} kept, {committed} committed"
    );
}

#[test]
fn tasks_check_stops_a_files_searches_at_its_bound_and_counts_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("many-seeds.txt");
    let seeds: Vec<String> = (1..=500).map(|seed| seed.to_string()).collect();
    std::fs::write(
        &file,
        format!(
            "source S6R3 room_size 6 num_rows 3 seeds {}\ntarget S4R3 room_size 4 num_rows 3\ntarget_training_seeds 1\ntarget_test_seeds 2\n",
            seeds.join(" ")
        ),
    )
    .unwrap();
    let path = file.to_str().unwrap();
    let output = cursus(
        dir.path(),
        &["tasks", "check", "--max-file-states", "50000", path],
    );
    let stdout = text(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{stdout}");
    assert_contains_each(
        &stdout,
        &[
            "not searched: the file's --max-file-states 50000 were spent",
            "task(s) not searched: the file's searches reached --max-file-states 50000 (raise it to check them)",
        ],
    );
}

#[test]
fn a_cache_directory_that_cannot_be_created_is_named_not_called_damaged() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("file"), b"").unwrap();
    let arguments = ["run", "--budget", "1k", "--cache-dir", "file/cache"];
    let output = cursus(dir.path(), &arguments);
    let stderr = assert_usage_error(
        &output,
        &arguments,
        "cannot create the policy cache directory file/cache: ",
    );
    // The run-started line, then the error; nothing is called damaged or moved aside.
    assert!(!stderr.contains("damaged"), "{stderr}");
    assert_eq!(std::fs::read(dir.path().join("file")).unwrap(), b"");
}

#[test]
fn a_worker_for_https_without_a_ca_fails_at_once_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let arguments = [
        "worker",
        "--coordinator",
        "https://127.0.0.1:1",
        "--token",
        "t",
    ];
    let output = cursus(dir.path(), &arguments);
    assert_one_line_usage_error(
        &output,
        &arguments,
        "tls-ca: `https://127.0.0.1:1` is https:// but no --tls-ca is given",
    );
}

#[test]
fn a_run_that_fails_mid_search_writes_its_results_file_marked_failed() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = support::table_without_row_b(dir.path(), 0);
    let output_path = dir.path().join("out.json");
    let cache = dir.path().join("cache");
    let args = [
        "run",
        "--domain",
        "synthetic",
        "--tasks",
        tasks.to_str().unwrap(),
        "--max-length",
        "2",
        "--budget",
        "unlimited",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--output",
        output_path.to_str().unwrap(),
    ];
    let output = cursus(dir.path(), &args);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output.stderr));
    assert!(
        text(&output.stderr).contains("no row for curriculum [1]"),
        "{}",
        text(&output.stderr)
    );
    // Where the failed run's results are, on stdout (before the fix: nothing, and no file).
    let stdout = text(&output.stdout);
    assert!(
        stdout.contains(&format!("results:         {}", output_path.display()))
            && stdout.contains("marked failed"),
        "{stdout}"
    );
    let file = support::assert_marked_failed(&output_path, "no row for curriculum [1]");
    // The root and, if it came first in the ranking, `a`: every node committed before `b`.
    let evaluations = file["evaluations"].as_array().unwrap();
    assert!(evaluations.len() <= 2, "{file}");
    assert!(dir.path().join("out.evaluations.csv").exists());
    // The same run in JSON mode says so in its summary object.
    let mut json = vec!["--log-format", "json"];
    json.extend_from_slice(&args);
    let output = cursus(dir.path(), &json);
    let summary: serde_json::Value = serde_json::from_str(text(&output.stdout).trim()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert_eq!(summary["results"], output_path.display().to_string());
}

/// The sections of a `--help` text in order: each heading (`Problem:`) with the long names of the
/// options listed under it (`--domain`, `-h, --help` as `--help`).
fn help_sections(help: &str) -> Vec<(String, Vec<String>)> {
    let mut sections: Vec<(String, Vec<String>)> = Vec::new();
    for line in help.lines() {
        if let Some(heading) = line.strip_suffix(':').filter(|_| !line.starts_with(' ')) {
            sections.push((heading.to_string(), Vec::new()));
            continue;
        }
        let flag = line.trim_start();
        let flag = flag.split_once(", ").map_or(flag, |(short, long)| {
            if short.len() == 2 && short.starts_with('-') {
                long
            } else {
                flag
            }
        });
        if let (Some(name), Some((_, options))) = (
            flag.strip_prefix("--")
                .and_then(|rest| rest.split([' ', '=']).next()),
            sections.last_mut(),
        ) {
            // Only the lines that start an option (indented by two to six spaces), not the
            // indented descriptions of long help.
            if line.len() - line.trim_start().len() <= 6 {
                options.push(format!("--{name}"));
            }
        }
    }
    sections
}

/// Checks that `cursus COMMAND --help` lists its headings in `headings`' order, every option once,
/// the generic `Options` heading only `ungrouped`, and each option of `placed` under its heading.
fn assert_grouped_help(
    command: &str,
    headings: &[&str],
    ungrouped: &[&str],
    placed: &[(&str, &[&str])],
) {
    let output = cursus(std::path::Path::new("."), &[command, "--help"]);
    assert!(output.status.success(), "{command} --help");
    let help = text(&output.stdout);
    let sections = help_sections(&help);
    let names: Vec<&str> = sections
        .iter()
        .map(|(heading, _)| heading.as_str())
        .collect();
    assert_eq!(names, headings, "{command} --help headings:\n{help}");
    let mut all: Vec<&str> = sections
        .iter()
        .flat_map(|(_, options)| options.iter().map(String::as_str))
        .collect();
    let listed = all.len();
    all.sort_unstable();
    all.dedup();
    assert_eq!(
        all.len(),
        listed,
        "{command} --help lists an option twice:\n{help}"
    );
    let under = |heading: &str| -> Vec<&str> {
        sections
            .iter()
            .find(|(name, _)| name == heading)
            .map(|(_, options)| options.iter().map(String::as_str).collect())
            .unwrap_or_default()
    };
    // A new option must choose its heading: only the configuration files and --help are left
    // under clap's generic one.
    assert_eq!(under("Options"), ungrouped, "{command} --help:\n{help}");
    for (heading, options) in placed {
        let listed = under(heading);
        for option in *options {
            assert!(
                listed.contains(option),
                "{command} --help: {option} under {heading}:\n{help}"
            );
        }
    }
}

#[test]
fn run_and_coordinator_help_group_their_options_under_headings() {
    let run_headings: &[(&str, &[&str])] = &[
        (
            "Problem",
            &["--domain", "--tasks", "--sources", "--max-length"],
        ),
        (
            "Search",
            &["--generator", "--budget", "--budget-unit", "--seed"],
        ),
        (
            "Evaluation",
            &[
                "--workers",
                "--score-seeds",
                "--speculation",
                "--speculation-cap",
            ],
        ),
        ("Cache and output", &["--cache-dir", "--output"]),
        (
            "Verification",
            &["--verify-top", "--verify-share", "--verify-rounds"],
        ),
        (
            "Logging",
            &["--log-format", "--verbose", "--quiet", "--status-interval"],
        ),
    ];
    assert_grouped_help(
        "run",
        &[
            "Options",
            "Problem",
            "Search",
            "Evaluation",
            "Cache and output",
            "Verification",
            "Logging",
            "Monitoring",
        ],
        &["--config", "--help"],
        &[
            run_headings,
            &[
                ("Cache and output", &["--cache-wait"]),
                ("Monitoring", &["--metrics-listen"]),
            ],
        ]
        .concat(),
    );
    // The coordinator: the same run options, then the server's.
    assert_grouped_help(
        "coordinator",
        &[
            "Options",
            "Problem",
            "Search",
            "Evaluation",
            "Cache and output",
            "Verification",
            "TLS and auth",
            "Cluster",
            "Connections",
            "Logging",
            "Monitoring",
        ],
        &["--config", "--server-config", "--help"],
        &[
            run_headings,
            &[
                (
                    "TLS and auth",
                    &["--token", "--token-file", "--tls-cert", "--tls-key"],
                ),
                (
                    "Cluster",
                    &[
                        "--listen",
                        "--worker-timeout",
                        "--evaluation-timeout",
                        "--finish-linger",
                    ],
                ),
                (
                    "Connections",
                    &["--max-connections", "--idle-timeout", "--tcp-keepalive"],
                ),
                ("Monitoring", &["--metrics-listen"]),
            ],
        ]
        .concat(),
    );
}

#[test]
fn completions_and_the_man_page_come_from_the_command_line_itself() {
    let dir = std::path::Path::new(".");
    let bash = cursus(dir, &["completions", "bash"]);
    assert!(bash.status.success());
    assert_contains_each(
        &text(&bash.stdout),
        &["experiment", "--budget", "--verify-top"],
    );
    for shell in ["zsh", "fish"] {
        let script = cursus(dir, &["completions", shell]);
        assert!(script.status.success(), "{shell}");
        assert_contains_each(&text(&script.stdout), &["experiment", "budget"]);
    }
    let unknown = cursus(dir, &["completions", "tcsh"]);
    assert_usage_error(&unknown, &["completions", "tcsh"], "tcsh");

    // The page opens with the string roff needs for apostrophes (`.ie`/`.el`), then the title.
    let first_macro = |page: &str| {
        page.lines()
            .find(|line| !line.starts_with(".ie ") && !line.starts_with(".el "))
            .unwrap_or_default()
            .to_string()
    };
    let man = cursus(dir, &["man"]);
    assert!(man.status.success());
    let page = text(&man.stdout);
    assert!(first_macro(&page).starts_with(".TH cursus 1 "), "{page}");
    for command in [
        "run",
        "bench",
        "coordinator",
        "worker",
        "experiment",
        "tasks",
        "completions",
        "man",
    ] {
        assert!(
            page.contains(&format!("cursus\\-{command}(1)")),
            "{command} in {page}"
        );
    }
    // Each command's page, by its words; its options under the same headings as --help.
    let run = text(&cursus(dir, &["man", "run"]).stdout);
    assert!(first_macro(&run).starts_with(".TH cursus-run 1 "), "{run}");
    assert_contains_each(&run, &[".SH SEARCH", "\\-\\-budget", ".SH VERIFICATION"]);
    let check = text(&cursus(dir, &["man", "tasks", "check"]).stdout);
    assert!(
        first_macro(&check).starts_with(".TH cursus-tasks-check 1 "),
        "{check}"
    );
    let missing = cursus(dir, &["man", "walk"]);
    assert_one_line_usage_error(&missing, &["man", "walk"], "man: no command `walk`");
}

#[test]
fn text_logs_write_curricula_as_the_summary_does_and_round_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(
        dir.path(),
        &["run", "--budget", "300k", "--status-interval", "0.005"],
    );
    assert!(output.status.success());
    let stdout = text(&output.stdout);
    let best = stdout
        .lines()
        .find_map(|line| line.strip_prefix("best curriculum: "))
        .expect("a best curriculum");
    let stderr = text(&output.stderr);
    let line = |message: &str| {
        stderr
            .lines()
            .find(|line| line.contains(&format!(" {message} ")))
            .unwrap_or_else(|| panic!("no {message} line in {stderr}"))
    };
    // The same curriculum as the summary's, `a -> b`, not JSON text with escaped quotes.
    let finished = line("run finished");
    assert_eq!(
        field_value(finished, "best_curriculum"),
        Some(best),
        "{finished}"
    );
    assert!(!stderr.contains("\\\""), "no escaped JSON: {stderr}");
    assert_eq!(
        field_value(line("node committed"), "node"),
        Some("[]"),
        "the root first"
    );
    // Rates, seconds and scores with 3 decimals; counts as they are.
    // The last status line with a best so far (the first may come before the root is in).
    let status = stderr
        .lines()
        .rfind(|line| line.contains(" status ") && line.contains(" best_score="))
        .unwrap_or_else(|| panic!("no status line with a best score in {stderr}"));
    for (line, field) in [
        (status, "rate"),
        (status, "best_score"),
        (finished, "seconds"),
        (finished, "best_score"),
    ] {
        let value = field_value(line, field).unwrap_or_else(|| panic!("{field} in {line}"));
        let decimals = value.split_once('.').map(|(_, decimals)| decimals.len());
        assert_eq!(decimals, Some(3), "{field}={value} in {line}");
    }
    assert!(field_value(finished, "spent").is_some_and(|spent| spent.parse::<u64>().is_ok()));
    // What the status line counts while the run goes on: trained, not committed yet.
    assert!(
        field_value(status, "trained_uncommitted").is_some(),
        "{status}"
    );
}

#[test]
fn the_default_run_says_in_words_why_it_trained_more_nodes_than_it_counts() {
    let dir = tempfile::tempdir().unwrap();
    let output = cursus(dir.path(), &["run"]);
    assert!(output.status.success(), "{}", text(&output.stderr));
    let stdout = text(&output.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "best curriculum: 4 -> step_min -> 1_L");
    assert_eq!(lines[1], "score:           13057.000");
    // LazyDFS hands out all children of a node at once: the child that did not fit the budget
    // and the one after it were both trained, and neither is charged (design.md §6).
    assert_eq!(
        lines[2],
        "spent:           1988628 of 2000000 steps in 172 evaluations (174 trained, 0 from cache; \
         2 of them past the budget, not counted: the node that did not fit and the rest of its batch)"
    );
    assert!(lines[3].starts_with("results:         "));
    assert_eq!(lines.len(), 4, "{stdout}");
    // Speculation is off: nothing calls that cost speculative.
    let stderr = text(&output.stderr);
    assert!(!stderr.contains("speculative_overhead"), "{stderr}");
    assert_contains_each(&stderr, &["run finished", "trained_past_budget=42287"]);

    // The same from the cache, in JSON: every node read back, the same 2 past the budget.
    let output = support::cursus_command(dir.path(), &["--log-format", "json", "run"])
        .output()
        .unwrap();
    let summary: serde_json::Value = text(&output.stdout)
        .lines()
        .find_map(|line| serde_json::from_str(line).ok())
        .expect("a JSON summary");
    assert_eq!(summary["evaluations"], 172);
    assert_eq!(
        (summary["trained"].as_u64(), summary["cache_hits"].as_u64()),
        (Some(0), Some(174))
    );
    assert_eq!(summary["trained_past_budget"], 0, "nothing trained");
    assert!(summary.get("speculative_overhead").is_none(), "{summary}");
}

#[test]
fn the_coordinator_reads_five_run_settings_from_the_environment_and_a_flag_wins() {
    // Each fails at start, before listening: what it names shows where the value came from.
    let dir = tempfile::tempdir().unwrap();
    let coordinator = |variables: &[(&str, &str)], arguments: &[&str]| {
        let mut command = support::cursus_command(dir.path(), &["coordinator"]);
        command.args(arguments).envs(variables.iter().copied());
        command.output().unwrap()
    };
    for (variables, arguments, expected) in [
        (
            &[("CURSUS_DOMAIN", "nope")][..],
            &[][..],
            "domain: unknown domain `nope`",
        ),
        (
            &[("CURSUS_DOMAIN", "external")],
            &[],
            "tasks: the external domain needs --tasks FILE",
        ),
        (
            &[
                ("CURSUS_DOMAIN", "keycorridor"),
                ("CURSUS_TASKS", "missing.txt"),
            ],
            &[],
            "cannot read task file missing.txt",
        ),
        (
            &[("CURSUS_DOMAIN", "nope"), ("CURSUS_BUDGET", "-5")],
            &["--domain", "chain"],
            "budget: `-5` is not a budget",
        ),
        (
            &[("CURSUS_GENERATOR", "FooDFS"), ("CURSUS_SEED", "1")],
            &[],
            "generator: unknown curriculum generator `FooDFS`",
        ),
        (&[("CURSUS_SEED", "x")], &[], "--seed <SEED>"),
    ] {
        let output = coordinator(variables, arguments);
        assert_usage_error(&output, arguments, expected);
    }
    // `cursus run` reads none of them.
    let help = text(&cursus(dir.path(), &["run", "--help"]).stdout);
    assert!(!help.contains("CURSUS_"), "{help}");
}
