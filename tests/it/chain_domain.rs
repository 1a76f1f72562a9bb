//! The chain, the domain added as docs/adding-a-domain.md's worked example, used as a user would
//! after registering it, with no change anywhere else: `tasks check` solves its file, `cursus run`
//! searches it with the same result for any number of workers, and a real `cursus coordinator` with
//! a `cursus worker` process gives that result too.

use std::path::Path;
use std::time::Duration;

use crate::support::{
    as_strs, coordinator, coordinator_args, cursus, evaluations, local_run, text, worker, MINUTE,
};

fn shipped_chain_file() -> String {
    format!("{}/common/tasks/chain.txt", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn tasks_check_detects_and_solves_the_chain_file() {
    let output = cursus(Path::new("."), &["tasks", "check", &shipped_chain_file()]);
    let stdout = text(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(stdout.contains("chain"), "the domain is named: {stdout}");
    let target = stdout
        .lines()
        .find(|line| line.contains("c20"))
        .unwrap_or_else(|| panic!("the target is listed: {stdout}"));
    assert!(
        target.contains("19"),
        "the target's shortest walk is 19 steps: {target}"
    );
}

#[test]
fn a_run_is_the_same_for_one_and_two_workers_and_over_the_wire() {
    let dir = tempfile::tempdir().unwrap();
    let run = ["--domain", "chain", "--budget", "unlimited"];
    let one = evaluations(&local_run(
        dir.path(),
        &[&run[..], &["--workers", "1"]].concat(),
    ));
    // 4 sources, L = 3: 1 + 4 + 12 + 24 nodes, each evaluated once.
    assert_eq!(one.len(), 41);
    assert!(one[1..]
        .iter()
        .all(|node| node["source_steps"].as_u64() > Some(0)));
    let two_dir = dir.path().join("two");
    std::fs::create_dir(&two_dir).unwrap();
    let two = evaluations(&local_run(
        &two_dir,
        &[&run[..], &["--workers", "2"]].concat(),
    ));
    assert_eq!(one, two);

    let args = coordinator_args(dir.path(), &run, &[]);
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let worker = worker(dir.path(), port, "chain-worker", &[]);
    coordinator.wait_success(MINUTE);
    worker.wait_success(Duration::from_secs(10));
    assert_eq!(evaluations(&dir.path().join("distributed.json")), one);
}
