//! Helpers the integration tests share (a module of the one test binary, `tests/it/main.rs`):
//! real `cursus` processes with their logs captured and checked, coordinators and workers on free
//! ports, waits bounded in time, one-shot `cursus` commands, results-file comparison, and scrapes
//! of the metrics endpoint.

pub mod golden;
pub mod metrics;
pub mod python;
pub mod raw;
pub mod svg;
pub mod tls;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

pub const TOKEN: &str = "test-token-7f3a";

/// How long a test waits for a run to end.
pub const MINUTE: Duration = Duration::from_secs(60);

/// A running `cursus` process whose stderr (the log) is collected line by line.
pub struct Process {
    pub name: String,
    child: Child,
    log: Arc<(Mutex<Vec<String>>, Condvar)>,
    /// Stdout as it comes (read on its own thread, so that a test can wait for a line of it).
    stdout: Arc<(Mutex<Vec<u8>>, Condvar)>,
    stdout_reader: Option<std::thread::JoinHandle<()>>,
}

impl Process {
    pub fn spawn(name: &str, dir: &Path, args: &[&str]) -> Process {
        let mut command = cursus_command(dir, args);
        command
            .env("CURSUS_TOKEN", TOKEN)
            // The per-node lines the tests wait for (job assigned, evaluation finished) are DEBUG.
            .env(
                "RUST_LOG",
                "info,cursus_coordinator::grpc::service=debug,cursus_worker=debug",
            );
        Process::spawn_command(name, command)
    }

    /// Spawns `command` (any program) with its stderr collected line by line.
    pub fn spawn_command(name: &str, mut command: Command) -> Process {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|error| panic!("{name}: cannot start {command:?}: {error}"));
        let log = Arc::new((Mutex::new(Vec::new()), Condvar::new()));
        let stderr = child.stderr.take().expect("piped");
        let sink = log.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let (lines, changed) = &*sink;
                lines.lock().unwrap().push(line);
                changed.notify_all();
            }
        });
        let stdout = Arc::new((Mutex::new(Vec::new()), Condvar::new()));
        let mut out = child.stdout.take().expect("piped");
        let sink = stdout.clone();
        let stdout_reader = std::thread::spawn(move || {
            let mut buffer = [0u8; 8192];
            loop {
                let read = match std::io::Read::read(&mut out, &mut buffer) {
                    Ok(0) | Err(_) => break,
                    Ok(read) => read,
                };
                let (bytes, changed) = &*sink;
                bytes.lock().unwrap().extend_from_slice(&buffer[..read]);
                changed.notify_all();
            }
        });
        Process {
            name: name.to_string(),
            child,
            log,
            stdout,
            stdout_reader: Some(stdout_reader),
        }
    }

    /// Waits until the process's stdout so far contains `needle`; returns the stdout so far.
    pub fn wait_for_stdout(&self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        let (bytes, changed) = &*self.stdout;
        let mut guard = bytes.lock().unwrap();
        loop {
            let text = String::from_utf8_lossy(&guard).into_owned();
            if text.contains(needle) {
                return text;
            }
            let now = Instant::now();
            assert!(
                now < deadline,
                "{}: no {needle:?} on stdout within {timeout:?}; stdout:\n{text}\nlog:\n{}",
                self.name,
                self.lines().join("\n")
            );
            guard = changed.wait_timeout(guard, deadline - now).unwrap().0;
        }
    }

    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Lines of the log so far.
    pub fn lines(&self) -> Vec<String> {
        self.log.0.lock().unwrap().clone()
    }

    /// How many log lines contain every one of `needles`.
    pub fn count(&self, needles: &[&str]) -> usize {
        self.lines()
            .iter()
            .filter(|line| needles.iter().all(|needle| line.contains(needle)))
            .count()
    }

    /// Waits until `count` log lines contain every one of `needles`; returns the last such line.
    pub fn wait_for(&self, needles: &[&str], count: usize, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        let (lines, changed) = &*self.log;
        let mut guard = lines.lock().unwrap();
        loop {
            let matching: Vec<&String> = guard
                .iter()
                .filter(|line| needles.iter().all(|needle| line.contains(needle)))
                .collect();
            if matching.len() >= count {
                return matching[count - 1].clone();
            }
            let now = Instant::now();
            assert!(
                now < deadline,
                "{}: no {count} log lines with {needles:?} within {timeout:?}; log:\n{}",
                self.name,
                guard.join("\n")
            );
            guard = changed.wait_timeout(guard, deadline - now).unwrap().0;
        }
    }

    #[allow(unsafe_code)] // one libc call, SAFETY note inside
    pub fn signal(&self, signal: i32) {
        // SAFETY: sending a signal to our own child process.
        let result = unsafe { libc::kill(self.pid(), signal) };
        assert_eq!(result, 0, "kill({}, {signal})", self.pid());
    }

    /// Waits for the process to exit; returns its status and stdout.
    pub fn wait_exit(mut self, timeout: Duration) -> (ExitStatus, String, Vec<String>) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                if let Some(reader) = self.stdout_reader.take() {
                    reader.join().expect("the stdout reader");
                }
                let stdout = String::from_utf8_lossy(&self.stdout.0.lock().unwrap()).into_owned();
                std::thread::sleep(Duration::from_millis(50));
                let lines = self.lines();
                return (status, stdout, lines);
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!(
                    "{} did not exit within {timeout:?}; log:\n{}",
                    self.name,
                    self.lines().join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Process {
    /// Waits for the process to exit and checks it succeeded (else panics with its log); returns
    /// its stdout and log.
    pub fn wait_success(self, timeout: Duration) -> (String, Vec<String>) {
        let (status, stdout, log) = self.wait_exit(timeout);
        assert!(status.success(), "{}", log.join("\n"));
        (stdout, log)
    }
}

/// Checks that `text` contains every one of `needles`; else panics naming the first missing one.
pub fn assert_contains_each(text: &str, needles: &[&str]) {
    for needle in needles {
        assert!(text.contains(needle), "{needle:?} in {text}");
    }
}

/// Checks that a line of `log` contains every one of `needles`; else panics with the log.
pub fn assert_logged(log: &[String], needles: &[&str]) {
    assert!(
        log.iter()
            .any(|line| needles.iter().all(|needle| line.contains(needle))),
        "no log line with {needles:?}; log:\n{}",
        log.join("\n")
    );
}

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts a coordinator on a free port; returns it and its port.
pub fn coordinator(dir: &Path, args: &[&str]) -> (Process, u16) {
    let mut all = vec!["coordinator", "--listen", "127.0.0.1:0"];
    all.extend_from_slice(args);
    coordinator_at(dir, &all)
}

/// Starts a coordinator with exactly `args` (which include `coordinator` and `--listen`).
pub fn coordinator_at(dir: &Path, args: &[&str]) -> (Process, u16) {
    let process = Process::spawn("coordinator", dir, args);
    let line = process.wait_for(&["listening", "address="], 1, Duration::from_secs(20));
    let port = line
        .split("address=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|address| address.rsplit(':').next())
        .and_then(|port| port.parse().ok())
        .unwrap_or_else(|| panic!("no port in {line}"));
    (process, port)
}

/// Starts a coordinator of a 100k-step run that waits 120 s for a worker (so that it stays up
/// without one for a while), with the options `extra`.
pub fn idle_coordinator(dir: &Path, extra: &[&str]) -> (Process, u16) {
    let mut args = vec!["--budget", "100k", "--no-worker-grace", "120"];
    args.extend_from_slice(extra);
    coordinator(dir, &args)
}

/// Starts a worker named `name` for the coordinator on `port`.
pub fn worker(dir: &Path, port: u16, name: &str, extra: &[&str]) -> Process {
    let url = format!("http://127.0.0.1:{port}");
    let mut args = vec!["worker", "--coordinator", &url, "--name", name];
    args.extend_from_slice(extra);
    Process::spawn(name, dir, &args)
}

/// A port that was free a moment ago (for a coordinator that must come back at the same place;
/// until it binds the port, another test's coordinator could be given it).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A port no coordinator of any test listens on, for a worker that must find none: the kernel
/// assigns the tests' ports from its ephemeral range (32768 and up), far above port 1, and no test
/// asks for this one. A [`free_port`] would do only until another test's coordinator is given it.
pub const CLOSED_PORT: u16 = 1;

/// The evaluations of a results file without the fields that may differ between runs with the
/// same settings (`from_cache`).
pub fn evaluations(path: &Path) -> Vec<serde_json::Value> {
    let file = results(path);
    file["evaluations"]
        .as_array()
        .expect("evaluations")
        .iter()
        .map(|evaluation| {
            let mut evaluation = evaluation.clone();
            evaluation.as_object_mut().unwrap().remove("from_cache");
            evaluation
        })
        .collect()
}

pub fn results(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|error| panic!("results file {}: {error}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The options of a coordinator running `run` with its cache and results file in `dir`
/// (`cache`, `distributed.json`), then `extra`.
pub fn coordinator_args(dir: &Path, run: &[&str], extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = run.iter().map(|s| s.to_string()).collect();
    for arg in [
        "--cache-dir",
        dir.join("cache").to_str().unwrap(),
        "--output",
        dir.join("distributed.json").to_str().unwrap(),
    ]
    .into_iter()
    .chain(extra.iter().copied())
    {
        args.push(arg.to_string());
    }
    args
}

/// Starts a coordinator on a fixed free port (so that one started again with the same arguments,
/// by [`coordinator_at`], is found at the same place) evaluating the whole tree with its cache and
/// results file in `dir` (as [`coordinator_args`]), then `extra`; returns it, its port and its
/// arguments.
pub fn restartable_coordinator(dir: &Path, extra: &[&str]) -> (Process, u16, Vec<String>) {
    let listen = format!("127.0.0.1:{}", free_port());
    let mut args = vec!["coordinator".to_string(), "--listen".into(), listen];
    args.extend(coordinator_args(dir, &["--budget", "unlimited"], extra));
    let (process, port) = coordinator_at(dir, &as_strs(&args));
    (process, port, args)
}

/// `args` as `&str`s, for [`coordinator`].
pub fn as_strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Checks that the results file of a coordinator started with [`coordinator_args`] in `dir`
/// (`distributed.json`) holds the evaluations a local `cursus run` with `run` makes (run in
/// `dir`); returns them.
pub fn assert_same_as_local(dir: &Path, run: &[&str]) -> Vec<serde_json::Value> {
    let local = local_run(dir, run);
    let got = evaluations(&dir.join("distributed.json"));
    assert_eq!(
        got,
        evaluations(&local),
        "the distributed run equals a local one"
    );
    got
}

/// `cursus ARGS` run in `dir`, with the test's environment (set or remove variables on it).
pub fn cursus_command(dir: &Path, args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_cursus"));
    command.args(args).current_dir(dir);
    command
}

/// Runs `cursus ARGS` in `dir` to its end; returns its exit status, stdout and stderr.
pub fn cursus(dir: &Path, args: &[&str]) -> Output {
    cursus_command(dir, args).output().expect("cursus runs")
}

/// A process's stdout or stderr as text.
pub fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Runs `cursus run` with `args` (plus a fresh cache and output in `dir`); returns the results path.
pub fn local_run(dir: &Path, args: &[&str]) -> PathBuf {
    let output = dir.join("local.json");
    let cache = dir.join("local-cache");
    let mut all = vec![
        "run",
        "--cache-dir",
        cache.to_str().unwrap(),
        "--output",
        output.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let status = Command::new(env!("CARGO_BIN_EXE_cursus"))
        .args(&all)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "cursus run {all:?}");
    output
}

/// The `node=` field of a text log line: a curriculum (`4 -> step_min`, the root `[]`).
pub fn node_of(line: &str) -> String {
    field_value(line, "node")
        .unwrap_or_default()
        .trim_matches('"')
        .to_string()
}

/// The value of `field=` in a text log line: up to the next ` name=` (curricula hold spaces).
pub fn field_value<'a>(line: &'a str, field: &str) -> Option<&'a str> {
    let start = line.find(&format!(" {field}="))? + field.len() + 2;
    let rest = &line[start..];
    let end = rest
        .match_indices(' ')
        .map(|(at, _)| at)
        .find(|&at| {
            let next = &rest[at + 1..];
            next.split_once('=').is_some_and(|(name, _)| {
                !name.is_empty()
                    && name
                        .chars()
                        .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            })
        })
        .unwrap_or(rest.len());
    Some(&rest[..end])
}

/// A synthetic table in `dir` (`no-row-b.txt`) with sources `a` and `b`, each evaluation taking
/// `duration_ms`, and rows for the root and `a` only: a search with `--max-length 2` commits the
/// root, then fails at its first expansion, since curriculum `b` has no row (an evaluation
/// failure on every attempt, local or remote). Returns its path.
pub fn table_without_row_b(dir: &Path, duration_ms: u64) -> PathBuf {
    let path = dir.join("no-row-b.txt");
    std::fs::write(
        &path,
        format!(
            "sources a b\nduration-ms {duration_ms}\n\
             node - score=-10 source-steps=0 target-steps=400 policy-change=0\n\
             node a score=3 source-steps=100 target-steps=400 policy-change=0.5\n"
        ),
    )
    .unwrap();
    path
}

/// Checks that the results file at `path` is marked failed, with an error holding `error` and
/// the root committed first; returns the file.
pub fn assert_marked_failed(path: &Path, error: &str) -> serde_json::Value {
    let file = results(path);
    assert_eq!(file["status"], "failed", "{file}");
    let message = file["error"].as_str().unwrap_or_default();
    assert!(message.contains(error), "{error:?} in {message}");
    let evaluations = file["evaluations"].as_array().expect("evaluations");
    assert!(!evaluations.is_empty(), "{file}");
    assert_eq!(
        evaluations[0]["curriculum"],
        serde_json::json!([]),
        "{file}"
    );
    file
}

/// The files of an experiment's output directory whose bytes do not depend on timings: every CSV
/// and every figure, by name.
pub fn experiment_outputs(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(out)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "csv" || e == "svg"))
        .map(|path| {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}
