//! Two `cursus run` processes started side by side on one cache directory (a seed or problem
//! sweep): sled lets one process hold the cache at a time, so with `--cache-wait` the second one
//! waits its turn, and both end with exactly the results each gets alone (the golden results
//! files of `tests/data/golden/`).

use std::io::BufRead;
use std::path::Path;
use std::process::Stdio;
use std::sync::mpsc;
use std::time::Duration;

use crate::support;
use crate::support::golden::{golden, search_part, KEYCORRIDOR_SUB_PROBLEM};

/// The timestamp (RFC 3339, so ordered as text) of the first text log line holding `message`.
fn timestamp<'a>(log: &'a str, message: &str) -> &'a str {
    let line = log
        .lines()
        .find(|line| line.contains(message))
        .unwrap_or_else(|| panic!("no `{message}` line in\n{log}"));
    line.split_whitespace().next().expect("a timestamp")
}

fn start(directory: &Path, arguments: &[&str]) -> std::process::Child {
    support::cursus_command(directory, &["run"])
        .args(arguments)
        .args(["--cache-dir", "shared-cache", "--cache-wait", "300"])
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cursus starts")
}

#[test]
fn two_runs_on_one_cache_take_turns_and_both_get_their_results() {
    let dir = tempfile::tempdir().unwrap();
    // The default Block Dude run on one thread takes seconds; the second run starts once the
    // first has committed a node, so holds the cache.
    let mut first = start(dir.path(), &["--workers", "1", "--output", "first.json"]);
    let first_log = first.stderr.take().unwrap();
    let (lines, received) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut log = String::new();
        for line in std::io::BufReader::new(first_log).lines() {
            let line = line.unwrap();
            if line.contains("node committed") {
                let _ = lines.send(());
            }
            log.push_str(&line);
            log.push('\n');
        }
        log
    });
    received
        .recv_timeout(Duration::from_secs(60))
        .expect("the first run commits a node");
    let mut second_arguments = KEYCORRIDOR_SUB_PROBLEM.to_vec();
    second_arguments.extend(["--output", "second.json"]);
    let second = start(dir.path(), &second_arguments);
    let first_status = first.wait().unwrap();
    let first_log = reader.join().unwrap();
    let second = second.wait_with_output().unwrap();
    let second_log = String::from_utf8_lossy(&second.stderr);
    assert!(first_status.success(), "{first_log}");
    assert!(second.status.success(), "{second_log}");
    // They ran side by side: the second started before the first finished, and searched only
    // once the first had let go of the cache (after its `run finished` line). A wait longer than
    // a second is also logged (`policy cache in use by another process: waiting`).
    let second_started = timestamp(&second_log, "run started");
    let first_finished = timestamp(&first_log, "run finished");
    let second_searched = timestamp(&second_log, "node committed");
    assert!(second_started < first_finished, "{first_log}\n{second_log}");
    assert!(
        first_finished <= second_searched,
        "{first_log}\n{second_log}"
    );
    let read = |name: &str| {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        search_part(serde_json::from_str(&text).expect("a results file is JSON"))
    };
    let want = |name: &str| search_part(golden(name));
    assert_eq!(read("first.json"), want("blockdude-default.json"));
    assert_eq!(
        read("second.json"),
        want("keycorridor-sources-S3R1-S3R2-L2.json")
    );
}
