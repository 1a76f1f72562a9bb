//! Golden results: the results files of two runs, recorded at commit 72510fb and committed in
//! `tests/data/golden/`, pin the search's behaviour across every later change. Each test runs the
//! `cursus` binary as a user would and compares the new results file with the recorded one field by
//! field. Only fields that are not part of the search may differ (`support::golden`): the version,
//! the worker count (`settings.workers`, which a later change may drop), and how each node was
//! obtained (`trained`, `cache_hits`, `from_cache`).

use serde_json::Value;

use crate::support;
use crate::support::golden::{golden, search_part, KEYCORRIDOR_SUB_PROBLEM};

/// Runs `cursus run ARGS --output results.json` in a fresh directory and reads the results file.
fn run(args: &[&str]) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let output = support::cursus_command(dir.path(), &["run", "--output", "results.json"])
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("cursus starts");
    assert!(
        output.status.success(),
        "cursus run {args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(dir.path().join("results.json")).expect("results written");
    serde_json::from_str(&text).expect("results file is JSON")
}

/// Compares field by field, so that a failure names the first field that differs.
fn assert_same(path: &str, got: &Value, want: &Value) {
    match (got, want) {
        (Value::Object(got), Value::Object(want)) => {
            let mut keys: Vec<&String> = got.keys().chain(want.keys()).collect();
            keys.sort();
            keys.dedup();
            for key in keys {
                let (Some(g), Some(w)) = (got.get(key), want.get(key)) else {
                    panic!("{path}.{key}: present on one side only");
                };
                assert_same(&format!("{path}.{key}"), g, w);
            }
        }
        (Value::Array(got), Value::Array(want)) => {
            assert_eq!(got.len(), want.len(), "{path}: lengths differ");
            for (index, (g, w)) in got.iter().zip(want).enumerate() {
                assert_same(&format!("{path}[{index}]"), g, w);
            }
        }
        _ => assert_eq!(got, want, "{path} differs from the golden results"),
    }
}

#[test]
fn the_default_block_dude_run_matches_its_golden_results() {
    // `cursus run` with no options: best 4 -> step_min -> 1_L, score 13057, 172 evaluations.
    let got = search_part(run(&[]));
    let want = search_part(golden("blockdude-default.json"));
    assert_eq!(want["evaluations"].as_array().unwrap().len(), 172);
    assert_same("results", &got, &want);
}

#[test]
fn a_keycorridor_sub_problem_matches_its_golden_results() {
    // 2 sources, L = 2: the whole 5-node tree (root, S3R1, S3R2, S3R1 -> S3R2, S3R2 -> S3R1).
    let got = search_part(run(&KEYCORRIDOR_SUB_PROBLEM));
    let want = search_part(golden("keycorridor-sources-S3R1-S3R2-L2.json"));
    assert_eq!(want["evaluations"].as_array().unwrap().len(), 5);
    assert_same("results", &got, &want);
}
