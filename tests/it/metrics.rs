//! The metrics endpoint (`--metrics-listen`) of real `cursus coordinator` (with a real `cursus
//! worker`) and `cursus run` processes, scraped over HTTP while they run: the Prometheus text
//! parses, the evaluations grow, the budget spent stays within the budget (spent + left = δ), a
//! worker is alive while jobs complete, and nothing fails; a local run has no cluster figures. An
//! address that cannot be bound (a port in use, or no address at all) is refused at start, with
//! an error naming `--metrics-listen`, before any work.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::support::metrics::{metrics_address, scrape, Scrape};
use crate::support::{self, coordinator, field_value, text, worker, Process, MINUTE};

/// Each synthetic evaluation takes this long, so that a run lasts a few seconds and is scraped
/// many times.
const DURATION_MS: u64 = 100;

/// The shipped synthetic task set with a delay per evaluation, written in `dir`.
fn slow_synthetic(dir: &Path) -> PathBuf {
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("common/tasks/synthetic-example.txt"),
    )
    .unwrap();
    let path = dir.join("slow-synthetic.txt");
    std::fs::write(&path, format!("{shipped}duration-ms {DURATION_MS}\n")).unwrap();
    path
}

/// Scrapes `process`'s endpoint every 50 ms until it no longer answers (the process is gone) or
/// a minute has passed; returns the scrapes in order.
fn scrape_until_gone(process: &Process) -> Vec<Scrape> {
    let address = metrics_address(process);
    let deadline = Instant::now() + MINUTE;
    let mut scrapes = Vec::new();
    while Instant::now() < deadline {
        match scrape(address) {
            Some(scraped) => scrapes.push(scraped),
            None => break,
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    scrapes
}

/// Checks what every scrape of a run with budget `budget` shows, and that the evaluations grow
/// while it runs; returns the scrapes taken while it ran (`cursus_run_ended` 0).
fn assert_sane_run<'a>(scrapes: &'a [Scrape], budget: f64, run_id: &str) -> Vec<&'a Scrape> {
    assert!(!scrapes.is_empty(), "the endpoint answered");
    let mut last_evaluations = 0.0;
    let mut last_spent = 0.0;
    for scraped in scrapes {
        let info = scraped.labels("cursus_run_info");
        assert_eq!(
            info,
            [
                ("run".to_string(), run_id.to_string()),
                ("domain".into(), "synthetic".into()),
                ("generator".into(), "SourceTaskUtilityLazyDFS".into()),
                ("unit".into(), "steps".into()),
            ]
        );
        let evaluations = scraped.get("cursus_evaluations_committed_total");
        let spent = scraped.get("cursus_budget_spent_total");
        assert!(evaluations >= last_evaluations, "evaluations never fall");
        assert!(spent >= last_spent, "the spend never falls");
        assert!(spent <= budget, "spent {spent} within the budget {budget}");
        assert_eq!(scraped.get("cursus_budget"), budget);
        assert_eq!(spent + scraped.get("cursus_budget_left"), budget);
        assert!(scraped.get("cursus_spend_rate") >= 0.0);
        assert!(scraped.get("cursus_trained_uncommitted") >= 0.0);
        assert_eq!(
            scraped.types["cursus_evaluations_committed_total"],
            "counter"
        );
        assert_eq!(scraped.types["cursus_budget_left"], "gauge");
        last_evaluations = evaluations;
        last_spent = spent;
    }
    let running: Vec<&Scrape> = scrapes
        .iter()
        .filter(|scraped| scraped.get("cursus_run_ended") == 0.0)
        .collect();
    let committed: Vec<f64> = running
        .iter()
        .map(|scraped| scraped.get("cursus_evaluations_committed_total"))
        .collect();
    let (first, last) = (committed[0], committed[committed.len() - 1]);
    // About 20 nodes of 100 ms each, scraped every 50 ms: many scrapes see the count move.
    assert!(
        last > first && last >= 5.0,
        "the evaluations grow while the run runs: {committed:?}"
    );
    running
}

/// The run id a process logged in its `run started` line.
fn run_id(process: &Process) -> String {
    let line = process.wait_for(&["run started", "run="], 1, Duration::from_secs(20));
    field_value(&line, "run").unwrap().to_string()
}

#[test]
fn a_coordinators_metrics_follow_the_run_while_a_worker_evaluates() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = slow_synthetic(dir.path());
    let cache = dir.path().join("cache");
    let output = dir.path().join("results.json");
    let (coordinator, port) = coordinator(
        dir.path(),
        &[
            "--domain",
            "synthetic",
            "--tasks",
            tasks.to_str().unwrap(),
            "--budget",
            "100k",
            "--cache-dir",
            cache.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
            "--metrics-listen",
            "127.0.0.1:0",
        ],
    );
    let run_id = run_id(&coordinator);
    let worker = worker(dir.path(), port, "w", &[]);
    let scrapes = scrape_until_gone(&coordinator);
    let (stdout, _) = coordinator.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    let running = assert_sane_run(&scrapes, 100_000.0, &run_id);
    for scraped in &scrapes {
        assert_eq!(scraped.get("cursus_attempts_failed_total"), 0.0);
        assert_eq!(scraped.get("cursus_workers_lost_total"), 0.0);
        let (queued, in_flight) = (
            scraped.get("cursus_jobs_queued"),
            scraped.get("cursus_jobs_in_flight"),
        );
        assert!(queued >= 0.0 && in_flight <= 1.0, "one worker of one slot");
    }
    // While the run runs and its worker has completed jobs, the worker is alive (it leaves only
    // once told the run is over).
    let working: Vec<&&Scrape> = running
        .iter()
        .filter(|scraped| scraped.get("cursus_jobs_completed_total") > 0.0)
        .collect();
    assert!(!working.is_empty(), "jobs completed while the run ran");
    for scraped in working {
        assert!(scraped.get("cursus_workers_alive") >= 1.0);
        assert_eq!(scraped.get("cursus_worker_slots_alive"), 1.0);
    }
    // Never more evaluations than the results file holds.
    let results = support::results(&output);
    let evaluations = results["evaluations"].as_array().unwrap().len() as f64;
    let last = scrapes.last().unwrap();
    assert!(last.get("cursus_evaluations_committed_total") <= evaluations);
    let (status, _, _) = worker.wait_exit(Duration::from_secs(20));
    assert!(status.success());
}

#[test]
fn a_local_runs_metrics_follow_the_run_without_cluster_figures() {
    let dir = tempfile::tempdir().unwrap();
    let tasks = slow_synthetic(dir.path());
    let cache = dir.path().join("cache");
    let output = dir.path().join("results.json");
    let run = Process::spawn(
        "run",
        dir.path(),
        &[
            "run",
            "--domain",
            "synthetic",
            "--tasks",
            tasks.to_str().unwrap(),
            "--budget",
            "100k",
            "--workers",
            "1",
            "--cache-dir",
            cache.to_str().unwrap(),
            "--output",
            output.to_str().unwrap(),
            "--metrics-listen",
            "127.0.0.1:0",
        ],
    );
    let run_id = run_id(&run);
    let scrapes = scrape_until_gone(&run);
    let (stdout, _) = run.wait_success(MINUTE);
    assert!(stdout.contains("best curriculum:"), "{stdout}");
    assert_sane_run(&scrapes, 100_000.0, &run_id);
    for scraped in &scrapes {
        assert_eq!(scraped.value("cursus_workers_alive"), None, "no cluster");
        assert_eq!(scraped.value("cursus_jobs_queued"), None, "no cluster");
    }
}

#[test]
fn a_metrics_address_that_cannot_be_bound_is_refused_at_start_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let in_use = taken.local_addr().unwrap().to_string();
    let cache = dir.path().join("cache");
    let cache_flag = ["--cache-dir", cache.to_str().unwrap()];
    let refused = format!("metrics-listen: cannot listen on {in_use}: ");
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "coordinator",
                "--listen",
                "127.0.0.1:0",
                "--metrics-listen",
                &in_use,
            ],
            &refused,
        ),
        (
            &["run", "--domain", "synthetic", "--metrics-listen", &in_use],
            &refused,
        ),
        (
            &[
                "coordinator",
                "--listen",
                "127.0.0.1:0",
                "--metrics-listen",
                "nowhere",
            ],
            "invalid value 'nowhere' for '--metrics-listen <ADDR>'",
        ),
        (
            &["run", "--metrics-listen", "127.0.0.1"],
            "invalid value '127.0.0.1' for '--metrics-listen <ADDR>'",
        ),
    ];
    for (args, error) in cases {
        let all = [args, &cache_flag[..]].concat();
        let output = support::cursus_command(dir.path(), &all)
            .env("CURSUS_TOKEN", support::TOKEN)
            .output()
            .unwrap();
        let stderr = text(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{all:?}: {stderr}");
        assert!(stderr.contains(error), "{all:?}: {error:?} in {stderr}");
        assert!(stderr.contains("--metrics-listen"), "{stderr}");
        assert!(!stderr.contains("run started"), "no work: {stderr}");
        assert!(!cache.exists(), "{all:?}: no cache opened");
    }
    drop(taken);
}
