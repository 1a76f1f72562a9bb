//! The golden results files of `tests/data/golden/` (recorded at commit 72510fb), the runs that
//! made them, and the part of a results file they pin: everything but the fields that describe
//! the process rather than the search — the version, the worker count (`settings.workers`, which a
//! later change may drop), and how each node was obtained (`trained`, `cache_hits`,
//! `from_cache`).

use std::path::Path;

use serde_json::Value;

/// Fields that describe the process, not the search; everything else must be equal.
pub const NOT_PART_OF_THE_SEARCH: [&str; 3] = ["cursus_version", "trained", "cache_hits"];

/// The `cursus run` options of `keycorridor-sources-S3R1-S3R2-L2.json`: 2 sources, L = 2, the
/// whole 5-node tree.
pub const KEYCORRIDOR_SUB_PROBLEM: [&str; 8] = [
    "--domain",
    "keycorridor",
    "--sources",
    "S3R1,S3R2",
    "--max-length",
    "2",
    "--budget",
    "unlimited",
];

/// The golden results file `name`, as recorded.
pub fn golden(name: &str) -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/golden")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("golden file exists");
    serde_json::from_str(&text).expect("golden file is JSON")
}

/// `results` without the fields that may differ, at the top level, in the settings and in every
/// evaluation.
pub fn search_part(mut results: Value) -> Value {
    let top = results.as_object_mut().expect("results are an object");
    for field in NOT_PART_OF_THE_SEARCH {
        top.remove(field);
    }
    if let Some(settings) = top.get_mut("settings").and_then(Value::as_object_mut) {
        settings.remove("workers");
    }
    for evaluation in top["evaluations"].as_array_mut().expect("evaluations") {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    results
}
