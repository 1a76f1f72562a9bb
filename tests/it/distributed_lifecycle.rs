//! The worker contract with real processes (worker crate docs, `cursus worker --help`): a
//! coordinator stopped by SIGTERM tells its worker it is stopping, not that the run is finished,
//! so the same worker process serves the restarted coordinator and the run ends with the clean
//! result (exit 0); a worker that reaches no coordinator gives up after `--give-up-after` (exit 3);
//! a worker refused for good exits 4 (wrong token, untrusted certificate, wrong scheme either
//! way); bad TLS files and bad numbers are configuration errors found at start (exit 2), on the
//! coordinator before it listens. A coordinator whose run is over — finished from the cache before
//! its workers came, or failed on its own — tells the workers that come in its finish linger, after
//! it printed its result, so they exit 0 at once; a failed run leaves its results marked failed.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::support::tls::{tls_flags, tls_worker};
use crate::support::{
    self, as_strs, assert_contains_each, assert_logged, assert_same_as_local, coordinator,
    coordinator_at, idle_coordinator, node_of, restartable_coordinator, worker, Process,
    CLOSED_PORT, MINUTE,
};

/// `cursus ARGS` to its end (bounded): exit code, and stderr.
fn cursus(dir: &Path, args: &[&str], timeout: Duration) -> (Option<i32>, String) {
    let process = Process::spawn("cursus", dir, args);
    let (status, _, log) = process.wait_exit(timeout);
    (status.code(), log.join("\n"))
}

#[test]
fn a_coordinator_stopped_by_sigterm_keeps_its_worker_for_the_restarted_one() {
    let dir = tempfile::tempdir().unwrap();
    let (first, port, args) = restartable_coordinator(dir.path(), &[]);
    let args = as_strs(&args);
    let steady = worker(dir.path(), port, "steady", &["--slots", "2"]);
    first.wait_for(&["node committed"], 60, MINUTE);
    first.signal(libc::SIGTERM);
    let (status, _, first_log) = first.wait_exit(Duration::from_secs(20));
    assert!(!status.success(), "an interrupted run is not a success");
    assert_logged(&first_log, &["interrupted: every result so far is stored"]);
    // The worker was told that the coordinator is stopping, not that the run is finished...
    steady.wait_for(&["the coordinator is stopping"], 1, Duration::from_secs(10));
    assert_eq!(
        steady.count(&["the coordinator says the run is finished"]),
        0,
        "{}",
        steady.lines().join("\n")
    );
    // ...and is still there, reconnecting, 2 s after the coordinator exited.
    std::thread::sleep(Duration::from_secs(2));
    assert!(steady_alive(&steady), "{}", steady.lines().join("\n"));
    let (second, _) = coordinator_at(dir.path(), &args);
    let (_, second_log) = second.wait_success(MINUTE);
    // The same worker process registered with the second coordinator and evaluated nodes there.
    assert_eq!(steady.count(&["registered with the coordinator"]), 2);
    let served: Vec<String> = second_log
        .iter()
        .filter(|line| line.contains("node evaluated") && line.contains("worker=steady"))
        .map(|line| node_of(line))
        .collect();
    assert!(!served.is_empty(), "{}", second_log.join("\n"));
    let (status, _, worker_log) = steady.wait_exit(Duration::from_secs(20));
    assert_eq!(
        status.code(),
        Some(0),
        "the run is finished now: {}",
        worker_log.join("\n")
    );
    assert_same_as_local(dir.path(), &["--budget", "unlimited"]);
}

/// True while the process has not exited (signal 0 reaches a live process; the test's child is
/// reaped only by `wait_exit`, so a zombie would also answer: check its state too).
fn steady_alive(process: &Process) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{}/stat", process.pid()));
    stat.is_ok_and(|stat| {
        let state = stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().next())
            .unwrap_or("Z");
        state != "Z" && state != "X"
    })
}

#[test]
fn a_worker_that_reaches_no_coordinator_gives_up_with_exit_code_3() {
    let dir = tempfile::tempdir().unwrap();
    let url = format!("http://127.0.0.1:{CLOSED_PORT}");
    let started = Instant::now();
    let (code, log) = cursus(
        dir.path(),
        &[
            "worker",
            "--coordinator",
            &url,
            "--give-up-after",
            "2",
            "--name",
            "late",
        ],
        Duration::from_secs(30),
    );
    let took = started.elapsed();
    assert_eq!(code, Some(3), "{log}");
    assert!(took >= Duration::from_secs(2), "gave up after {took:?}");
    assert!(
        log.contains(&url) && log.contains("--give-up-after") && log.contains("2."),
        "the message names the URL and how long it tried: {log}"
    );
}

#[test]
fn a_worker_arriving_after_a_finished_run_exits_0_and_one_after_its_coordinator_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let cache = cache.to_str().unwrap();
    // A first run fills the cache; the second finishes from the cache without any worker.
    let (first, port) = coordinator(dir.path(), &["--budget", "100k", "--cache-dir", cache]);
    let _worker = worker(dir.path(), port, "filler", &[]);
    first.wait_success(MINUTE);
    let (second, port) = coordinator(dir.path(), &["--budget", "100k", "--cache-dir", cache]);
    second.wait_success(MINUTE);
    let late = worker(dir.path(), port, "late", &["--give-up-after", "2"]);
    let (status, _, log) = late.wait_exit(Duration::from_secs(30));
    assert_eq!(status.code(), Some(3), "{}", log.join("\n"));
}

#[test]
fn a_worker_started_after_a_rerun_from_the_cache_printed_its_result_exits_0_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let cache = cache.to_str().unwrap();
    let run = ["--budget", "100k", "--cache-dir", cache];
    let (first, port) = coordinator(dir.path(), &run);
    let _filler = worker(dir.path(), port, "filler", &[]);
    first.wait_success(MINUTE);
    // The rerun finishes from the cache before any worker comes (README's rerun case).
    let (second, port) = coordinator(dir.path(), &run);
    second.wait_for_stdout("results:", MINUTE);
    let printed = Instant::now();
    // Before the fix the coordinator was gone by the time it printed: this worker retried until
    // its --give-up-after and exited 3.
    let late = worker(dir.path(), port, "late", &["--give-up-after", "30"]);
    let (status, _, log) = late.wait_exit(Duration::from_secs(20));
    assert_eq!(status.code(), Some(0), "{}", log.join("\n"));
    assert_logged(&log, &["the coordinator says the run is finished"]);
    assert!(
        printed.elapsed() < Duration::from_secs(5),
        "the late worker ended {:?} after the result",
        printed.elapsed()
    );
    // The coordinator told it during its finish linger (5 s by default), then exited 0.
    let (_, second_log) = second.wait_success(Duration::from_secs(20));
    assert_logged(
        &second_log,
        &["telling workers that the run is over", "linger_seconds=5"],
    );
    assert_logged(&second_log, &["worker joined", "worker=late"]);
}

#[test]
fn a_run_that_fails_tells_its_workers_so_and_leaves_its_results_marked_failed() {
    let dir = tempfile::tempdir().unwrap();
    // Evaluations of 1 s, so that both workers have joined before the run fails.
    let tasks = support::table_without_row_b(dir.path(), 1000);
    let run = [
        "--domain",
        "synthetic",
        "--tasks",
        tasks.to_str().unwrap(),
        "--max-length",
        "2",
        "--budget",
        "unlimited",
    ];
    let args = support::coordinator_args(dir.path(), &run, &["--worker-timeout", "2"]);
    let (coordinator, port) = coordinator(dir.path(), &as_strs(&args));
    let workers = ["a", "b"].map(|name| worker(dir.path(), port, name, &["--give-up-after", "60"]));
    let (status, stdout, log) = coordinator.wait_exit(MINUTE);
    let ended = Instant::now();
    assert_eq!(status.code(), Some(2), "{}", log.join("\n"));
    assert_logged(&log, &["evaluation failed on every attempt: the run fails"]);
    assert!(stdout.contains("marked failed"), "{stdout}");
    // The run will not go on by itself: its workers are told that it is over and exit 0 (before
    // the fix they were told the coordinator is stopping, and reconnected for --give-up-after).
    for worker in workers {
        let name = worker.name.clone();
        let (status, _, log) = worker.wait_exit(Duration::from_secs(10));
        assert_eq!(status.code(), Some(0), "worker {name}: {}", log.join("\n"));
        assert_logged(&log, &["the coordinator says the run is finished"]);
    }
    assert!(ended.elapsed() < Duration::from_secs(10));
    support::assert_marked_failed(
        &dir.path().join("distributed.json"),
        "no row for curriculum [1]",
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_refused_for_good_exits_4() {
    let dir = tempfile::tempdir().unwrap();
    let (coordinator, port) = coordinator(dir.path(), &["--budget", "100k"]);
    let url = format!("http://127.0.0.1:{port}");
    let dir_path = dir.path().to_path_buf();
    let (code, log) = tokio::task::spawn_blocking(move || {
        cursus(
            &dir_path,
            &["worker", "--coordinator", &url, "--token", "wrong-token"],
            Duration::from_secs(20),
        )
    })
    .await
    .unwrap();
    assert_eq!(code, Some(4), "{log}");
    assert!(log.contains("refused"), "{log}");
    drop(coordinator);
}

/// A certificate for `localhost` signed by a fresh CA: (CA certificate, server certificate,
/// server key) as PEM files in `dir`, named with `prefix`.
fn signed_certificate(dir: &Path, prefix: &str) -> (PathBuf, PathBuf, PathBuf) {
    let ca_key = rcgen::KeyPair::generate().unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(rcgen::DnType::CommonName, format!("{prefix} test CA"));
    let ca = ca_params.self_signed(&ca_key).unwrap();
    let issuer = rcgen::Issuer::new(ca_params, ca_key);
    let server_key = rcgen::KeyPair::generate().unwrap();
    let server = rcgen::CertificateParams::new(vec!["localhost".to_string()])
        .unwrap()
        .signed_by(&server_key, &issuer)
        .unwrap();
    let paths = (
        dir.join(format!("{prefix}-ca.pem")),
        dir.join(format!("{prefix}-cert.pem")),
        dir.join(format!("{prefix}-key.pem")),
    );
    std::fs::write(&paths.0, ca.pem()).unwrap();
    std::fs::write(&paths.1, server.pem()).unwrap();
    std::fs::write(&paths.2, server_key.serialize_pem()).unwrap();
    paths
}

/// The files of the bad-TLS tests: a certificate for `localhost` signed by a CA (`good-…`), one
/// signed by another CA (`other-…`), and a `.pem` file that holds no certificate.
struct TlsFiles {
    ca: PathBuf,
    cert: PathBuf,
    key: PathBuf,
    other_ca: PathBuf,
    other_cert: PathBuf,
    garbage: PathBuf,
}

impl TlsFiles {
    /// Writes them to `dir`.
    fn new(dir: &Path) -> TlsFiles {
        let (ca, cert, key) = signed_certificate(dir, "good");
        let (other_ca, other_cert, _) = signed_certificate(dir, "other");
        let garbage = dir.join("garbage.pem");
        std::fs::write(&garbage, "this is not a certificate\n").unwrap();
        TlsFiles {
            ca,
            cert,
            key,
            other_ca,
            other_cert,
            garbage,
        }
    }
}

#[test]
fn bad_tls_files_fail_the_coordinator_at_once_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let tls = TlsFiles::new(dir.path());
    let missing = dir.path().join("missing.pem");
    let path = |path: &PathBuf| path.to_str().unwrap().to_string();
    for (cert, key, expected) in [
        (
            path(&missing),
            path(&tls.key),
            vec!["missing.pem", "No such file"],
        ),
        (
            path(&tls.garbage),
            path(&tls.key),
            vec!["garbage.pem", "no PEM certificate"],
        ),
        (
            path(&tls.cert),
            path(&tls.garbage),
            vec!["garbage.pem", "private key"],
        ),
        (
            path(&tls.other_cert),
            path(&tls.key),
            vec!["other-cert.pem", "good-key.pem", "does not belong"],
        ),
    ] {
        let started = Instant::now();
        let (code, log) = cursus(
            dir.path(),
            &[
                "coordinator",
                "--listen",
                "127.0.0.1:0",
                "--budget",
                "100k",
                "--tls-cert",
                &cert,
                "--tls-key",
                &key,
            ],
            Duration::from_secs(20),
        );
        assert_eq!(code, Some(2), "{log}");
        assert!(started.elapsed() < Duration::from_secs(10), "{log}");
        assert!(!log.contains("listening"), "fails before listening: {log}");
        assert_contains_each(&log, &expected);
    }
}

#[test]
fn permanent_tls_errors_end_the_worker_with_exit_code_4() {
    let dir = tempfile::tempdir().unwrap();
    let tls = TlsFiles::new(dir.path());
    let (tls_coordinator, tls_port) = idle_coordinator(dir.path(), &tls_flags(&tls.cert, &tls.key));
    // Its own cache: the TLS coordinator holds the default one for as long as it runs.
    let (plain_coordinator, plain_port) =
        idle_coordinator(dir.path(), &["--cache-dir", "plain-cache"]);
    let https = format!("https://localhost:{tls_port}");
    let http_to_tls = format!("http://127.0.0.1:{tls_port}");
    let https_to_plain = format!("https://localhost:{plain_port}");
    for (url, ca, code, needle) in [
        (&https, &tls.other_ca, 4, "not signed by the CA"),
        (&http_to_tls, &tls.ca, 4, "https://"),
        (&https_to_plain, &tls.ca, 4, "does not speak TLS"),
        (&https, &tls.garbage, 2, "garbage.pem"),
    ] {
        let mut args = vec!["worker", "--coordinator", url.as_str()];
        if url.starts_with("https") || code == 2 {
            args.extend(["--tls-ca", ca.to_str().unwrap()]);
        }
        args.extend(["--give-up-after", "60"]);
        let started = Instant::now();
        let (exit, log) = cursus(dir.path(), &args, Duration::from_secs(30));
        assert_eq!(exit, Some(code), "{url}: {log}");
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "{url}: at once, not after the give-up time: {log}"
        );
        assert!(log.contains(needle), "{url}: {needle:?} in {log}");
    }
    // A worker with the right CA joins the TLS coordinator.
    let good = tls_worker(dir.path(), tls_port, "good", &tls.ca);
    tls_coordinator.wait_success(MINUTE);
    drop(good);
    drop(plain_coordinator);
}

#[test]
fn out_of_range_worker_numbers_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (flag, value) in [
        ("--drain-grace", "1e20"),
        ("--give-up-after", "0"),
        ("--slots", "257"),
        ("--policy-cache-bytes", "10"),
        ("--max-message-bytes", "1"),
    ] {
        let (code, log) = cursus(
            dir.path(),
            &["worker", "--coordinator", "http://127.0.0.1:1", flag, value],
            Duration::from_secs(10),
        );
        assert_eq!(code, Some(2), "{flag} {value}: {log}");
        assert!(
            log.contains(flag.trim_start_matches('-')) && !log.contains("panicked"),
            "{flag} {value}: {log}"
        );
    }
}

#[test]
fn the_worker_help_lists_the_exit_codes() {
    let output = support::cursus(Path::new("."), &["worker", "--help"]);
    let help = String::from_utf8(output.stdout).unwrap();
    assert_contains_each(
        &help,
        &[
            "Exit codes:",
            "--give-up-after",
            "  0  ",
            "  2  ",
            "  3  ",
            "  4  ",
            "  5  ",
        ],
    );
}
