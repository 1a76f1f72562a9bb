//! A damaged policy cache never stops a run: real `cursus run` processes on a real filled cache,
//! damaged on disk in the ways files get damaged (bit flips at seeded random offsets, truncation,
//! a zeroed 4 KiB block, a missing or damaged blob file). Every run exits 0 with the clean run's
//! result; when sled notices the damage, one WARN line says what it found and where the damaged
//! copy went, the copy is kept, and nothing panics on the user's screen. A valid record whose
//! child policy does not belong to the run (as a version that did not check policies stored a
//! worker's bytes) is recomputed, with one WARN line naming the node.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use cursus_cache::{Lookup, Namespace, PolicyCache, PolicyStore};
use cursus_common::agent::codec::{encode_policy, Policy, PolicyKind};
use cursus_common::curriculum::Curriculum;
use cursus_common::domain::blockdude::TileWeights;
use cursus_common::domain::keycorridor::QTable;
use cursus_common::node_result::NodeRecord;
use cursus_common::rng::Rng;
use cursus_coordinator::run_config::{RunConfig, RunOptions};
use serde_json::Value;

/// The seed of the damage offsets.
const DAMAGE_SEED: u64 = 0xDA4A_6ED0;

/// A search problem and a place to run it.
struct Problem {
    /// The working directory of every run (the cache and results live inside).
    dir: PathBuf,
    /// `cursus run` options after `run`.
    options: Vec<String>,
}

/// What one run left behind.
struct Run {
    /// The comparable part of the results file.
    result: String,
    /// stderr, for the report checks.
    stderr: String,
}

impl Problem {
    fn new(dir: &Path, options: &[&str]) -> Self {
        Problem {
            dir: dir.to_path_buf(),
            options: options.iter().map(|option| option.to_string()).collect(),
        }
    }

    fn cache(&self) -> PathBuf {
        self.dir.join("cache")
    }

    /// Runs `cursus run` on the cache; asserts exit 0.
    fn run(&self, label: &str) -> Run {
        let output_file = self.dir.join(format!("{label}.json"));
        let output = Command::new(env!("CARGO_BIN_EXE_cursus"))
            .arg("run")
            .args(&self.options)
            .arg("--cache-dir")
            .arg(self.cache())
            .arg("--output")
            .arg(&output_file)
            .current_dir(&self.dir)
            .output()
            .expect("cursus runs");
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        assert!(
            output.status.success(),
            "{label}: exit {:?}\n{stderr}",
            output.status
        );
        let results: Value =
            serde_json::from_str(&std::fs::read_to_string(&output_file).unwrap()).unwrap();
        Run {
            result: comparable(&results),
            stderr,
        }
    }

    /// The damaged copies set aside so far.
    fn damaged_copies(&self) -> Vec<PathBuf> {
        let mut copies: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .unwrap()
            .map(|entry| entry.unwrap().path())
            .filter(|path| {
                path.file_name()
                    .is_some_and(|name| name.to_string_lossy().starts_with("cache.damaged-"))
            })
            .collect();
        copies.sort();
        copies
    }
}

/// The results without the `from_cache` flags (a damaged cache recomputes what a clean one has).
fn comparable(results: &Value) -> String {
    let mut evaluations = results["evaluations"].clone();
    for evaluation in evaluations.as_array_mut().unwrap() {
        evaluation.as_object_mut().unwrap().remove("from_cache");
    }
    serde_json::to_string(&(&results["best"], &results["spent"], evaluations)).unwrap()
}

/// Every file under `dir`, with its size, in a fixed order.
fn files(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut found = Vec::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(directory) = pending.pop() {
        for entry in std::fs::read_dir(&directory).unwrap() {
            let entry = entry.unwrap();
            let metadata = entry.metadata().unwrap();
            if metadata.is_dir() {
                pending.push(entry.path());
            } else {
                found.push((entry.path(), metadata.len()));
            }
        }
    }
    found.sort();
    found
}

fn copy_dir(from: &Path, to: &Path) {
    for (file, _) in files(from) {
        let target = to.join(file.strip_prefix(from).unwrap());
        std::fs::create_dir_all(target.parent().unwrap()).unwrap();
        std::fs::copy(&file, &target).unwrap();
    }
    std::fs::create_dir_all(to.join("blobs")).unwrap();
}

/// One way to damage the cache's files.
#[derive(Debug, Clone, Copy)]
enum Damage {
    /// Flip one bit at a random offset of a random file (chosen by size).
    BitFlip,
    /// Cut the main data file at a random length.
    Truncate,
    /// Zero a random 4 KiB block of the main data file.
    ZeroBlock,
    /// Flip one bit of sled's `conf` file (sled reports corruption).
    ConfFlip,
    /// Delete one blob file.
    MissingBlob,
    /// Flip one bit of one blob file.
    DamagedBlob,
    /// Flip one bit in the first bytes of log segment `n` (sled's default segment is 512 KiB):
    /// on 72510fb sled panicked while opening ("tried to serialize Uninitialized").
    SegmentHeader(usize),
}

/// sled's default log segment size, in bytes.
const SEGMENT_SIZE: usize = 512 * 1024;

/// Applies `damage` with offsets drawn from `rng`; returns what it did, for messages.
fn damage(cache: &Path, damage: Damage, rng: &mut Rng) -> String {
    let all = files(cache);
    let db = cache.join("db");
    let blobs: Vec<&(PathBuf, u64)> = all
        .iter()
        .filter(|(path, _)| path.parent() == Some(&cache.join("blobs")))
        .collect();
    let pick_blob = |rng: &mut Rng| {
        assert!(
            !blobs.is_empty(),
            "the filled cache has blob files: {all:?}"
        );
        blobs[rng.below(blobs.len())].clone()
    };
    match damage {
        Damage::BitFlip => {
            let total: u64 = all.iter().map(|(_, size)| size).sum();
            let mut at = rng.next_u64() % total;
            let (file, size) = all
                .iter()
                .find(|(_, size)| {
                    let here = at < *size;
                    if !here {
                        at -= size;
                    }
                    here
                })
                .unwrap();
            let bit = rng.below(8);
            let mut bytes = std::fs::read(file).unwrap();
            bytes[at as usize] ^= 1 << bit;
            std::fs::write(file, bytes).unwrap();
            format!(
                "bit {bit} of byte {at} of {} ({size} bytes)",
                file.display()
            )
        }
        Damage::Truncate => {
            let size = std::fs::metadata(&db).unwrap().len();
            let length = rng.next_u64() % size;
            std::fs::OpenOptions::new()
                .write(true)
                .open(&db)
                .unwrap()
                .set_len(length)
                .unwrap();
            format!("db cut from {size} to {length} bytes")
        }
        Damage::ZeroBlock => {
            let mut bytes = std::fs::read(&db).unwrap();
            let blocks = bytes.len().div_ceil(4096);
            let start = rng.below(blocks) * 4096;
            let end = (start + 4096).min(bytes.len());
            bytes[start..end].fill(0);
            std::fs::write(&db, bytes).unwrap();
            format!("db bytes {start}..{end} zeroed")
        }
        Damage::ConfFlip => {
            let conf = cache.join("conf");
            let mut bytes = std::fs::read(&conf).unwrap();
            let at = rng.below(bytes.len());
            bytes[at] ^= 1 << rng.below(8);
            std::fs::write(&conf, bytes).unwrap();
            format!("a bit of byte {at} of conf flipped")
        }
        Damage::MissingBlob => {
            let (blob, _) = pick_blob(rng);
            std::fs::remove_file(&blob).unwrap();
            format!("{} deleted", blob.display())
        }
        Damage::SegmentHeader(segment) => {
            let mut bytes = std::fs::read(&db).unwrap();
            assert!(
                bytes.len() > segment * SEGMENT_SIZE + 16,
                "the filled cache has a segment {segment}: {} bytes",
                bytes.len()
            );
            // Bytes 0, 4, 8 or 12 of the header (its checksum, kind and sequence number), bit 3:
            // each made sled 0.34 panic while opening a cache written by 72510fb.
            let at = segment * SEGMENT_SIZE + 4 * rng.below(4);
            let bit = 3;
            bytes[at] ^= 1 << bit;
            std::fs::write(&db, bytes).unwrap();
            format!("bit {bit} of byte {at} (segment {segment}'s header) of db flipped")
        }
        Damage::DamagedBlob => {
            let (blob, size) = pick_blob(rng);
            let at = rng.next_u64() % size;
            let mut bytes = std::fs::read(&blob).unwrap();
            bytes[at as usize] ^= 1 << rng.below(8);
            std::fs::write(&blob, bytes).unwrap();
            format!("a bit of byte {at} of {} flipped", blob.display())
        }
    }
}

/// Fills a cache with a clean run, then for each damage restores the filled cache, damages it and
/// runs again: exit 0 and the clean result every time, and a clear report when sled noticed.
/// Returns how many runs found (and reported) a damaged cache.
fn check_damages(problem: &Problem, damages: &[Damage], seed: u64) -> usize {
    let clean = problem.run("clean");
    assert!(!clean.stderr.contains("damaged policy cache"));
    let filled = problem.dir.join("filled");
    copy_dir(&problem.cache(), &filled);
    let mut rng = Rng::new(seed);
    let mut reported = 0;
    for (index, &kind) in damages.iter().enumerate() {
        std::fs::remove_dir_all(problem.cache()).unwrap();
        copy_dir(&filled, &problem.cache());
        let copies_before = problem.damaged_copies().len();
        let what = damage(&problem.cache(), kind, &mut rng);
        let run = problem.run(&format!("damaged-{index}"));
        assert_eq!(run.result, clean.result, "{kind:?}: {what}\n{}", run.stderr);
        // A panic that reaches the user prints `thread '…' panicked at`; the report's `found=`
        // may say "sled panicked while opening", which is the caught panic, named.
        assert!(
            !run.stderr.contains("' panicked at"),
            "{kind:?}: {what}: a panic reached the user\n{}",
            run.stderr
        );
        let reports: Vec<&str> = run
            .stderr
            .lines()
            .filter(|line| line.contains("damaged policy cache moved aside"))
            .collect();
        let copies = problem.damaged_copies();
        match reports.as_slice() {
            [] => assert_eq!(copies.len(), copies_before, "{kind:?}: {what}"),
            [report] => {
                reported += 1;
                assert!(
                    report.contains(" WARN ") && report.contains("found="),
                    "{report}"
                );
                assert_eq!(copies.len(), copies_before + 1, "{kind:?}: {what}");
                let copy = copies
                    .iter()
                    .find(|copy| report.contains(&*copy.display().to_string()))
                    .unwrap_or_else(|| panic!("the report names the copy: {report}"));
                assert!(copy.join("db").is_file(), "the damaged files are kept");
            }
            _ => panic!("{kind:?}: {what}: reported more than once\n{}", run.stderr),
        }
        // The run after the damaged one uses the repaired cache: all hits, no report.
        if !reports.is_empty() {
            let again = problem.run(&format!("repaired-{index}"));
            assert_eq!(again.result, clean.result);
            assert!(!again.stderr.contains("damaged policy cache"));
        }
    }
    reported
}

#[test]
fn a_damaged_block_dude_cache_is_set_aside_and_the_result_is_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let problem = Problem::new(
        dir.path(),
        &[
            "--budget",
            "300k",
            "--workers",
            "2",
            "--sources",
            "4,step_min,pit_min,1_L",
        ],
    );
    let mut damages = vec![Damage::BitFlip; 6];
    damages.extend([
        Damage::Truncate,
        Damage::Truncate,
        Damage::ZeroBlock,
        Damage::ZeroBlock,
        Damage::ConfFlip,
    ]);
    let reported = check_damages(&problem, &damages, DAMAGE_SEED);
    assert!(reported >= 1, "the damaged conf file is noticed");
}

#[test]
fn a_damaged_segment_header_never_stops_a_run_and_the_result_is_unchanged() {
    // The default Block Dude run fills 1.8 to 2.1 MB: four or five segments. A damaged segment
    // header makes sled 0.34 panic while opening (caught, reported, set aside), drop some or all
    // entries without an error (recomputed, no report), or not read that segment at all —
    // depending on how the run's flushes laid the log out, which depends on the machine's load
    // (seen here: every one of the three outcomes for the same segment on different runs, and
    // runs where no segment made sled panic). So this test asserts what holds in every case, on
    // each segment after the first in turn; `cursus-cache`'s test
    // `a_store_whose_segment_header_is_damaged_is_set_aside_or_read` pins the panic and its
    // set-aside on a store with more segments.
    let dir = tempfile::tempdir().unwrap();
    let problem = Problem::new(dir.path(), &["--workers", "2"]);
    let damages = [1, 2, 3].map(Damage::SegmentHeader);
    check_damages(&problem, &damages, DAMAGE_SEED + 2);
}

#[test]
fn a_missing_or_damaged_blob_is_set_aside_and_the_result_is_unchanged() {
    // Synthetic policies of 200 000 bytes: sled keeps nodes above 128 KiB in blob files.
    let dir = tempfile::tempdir().unwrap();
    let tasks = dir.path().join("large-policies.txt");
    std::fs::write(&tasks, "sources a b c d\npolicy-bytes 200000\n").unwrap();
    let problem = Problem::new(
        dir.path(),
        &[
            "--domain",
            "synthetic",
            "--tasks",
            tasks.to_str().unwrap(),
            "--budget",
            "unlimited",
            "--workers",
            "2",
        ],
    );
    let damages = [
        Damage::MissingBlob,
        Damage::DamagedBlob,
        Damage::MissingBlob,
        Damage::DamagedBlob,
    ];
    // sled may drop a log record whose blob is gone or damaged (its entries are then recomputed
    // without a report), or refuse the cache (then it is set aside): either way, the same result.
    check_damages(&problem, &damages, DAMAGE_SEED + 1);
}

#[test]
fn a_cached_policy_that_does_not_belong_to_the_run_is_recomputed() {
    let dir = tempfile::tempdir().unwrap();
    let problem = Problem::new(
        dir.path(),
        &[
            "--sources",
            "4,step_min",
            "--max-length",
            "2",
            "--budget",
            "unlimited",
            "--workers",
            "2",
        ],
    );
    let clean = problem.run("clean");
    let config = RunConfig::resolve(RunOptions {
        sources: Some(vec!["4".into(), "step_min".into()]),
        ..Default::default()
    })
    .unwrap();
    let namespace = Namespace::of(&config.task_set, &config.settings, config.seed);
    let root = Curriculum::root();
    let root_record = {
        let cache = PolicyCache::open(&problem.cache()).unwrap();
        let Lookup::Hit(record) = cache.get(&namespace.key(&root), &config.task_set).unwrap()
        else {
            panic!("the clean run cached the root");
        };
        record
    };
    let real = encode_policy(&Policy::new(
        PolicyKind::TILE_WEIGHTS,
        TileWeights::new().to_payload(),
    ));
    let mut flipped = real.clone();
    let last_payload_byte = flipped.len() - 5; // before the Adler-32 trailer
    flipped[last_payload_byte] ^= 1;
    let mut out_of_range = TileWeights::new();
    out_of_range.tile_values_mut(12 << 28)[0] = 1.0;
    let poisons = [
        ("garbage", b"not a policy".to_vec(), "does not decode"),
        ("empty", Vec::new(), "does not decode"),
        ("flipped", flipped, "does not decode"),
        (
            "opaque",
            encode_policy(&Policy::opaque(vec![7; 64])),
            "of kind opaque",
        ),
        (
            "q-table",
            encode_policy(&Policy::new(
                PolicyKind::Q_TABLE,
                QTable::new().to_payload(),
            )),
            "of kind q-table",
        ),
        (
            "out-of-range",
            encode_policy(&Policy::new(
                PolicyKind::TILE_WEIGHTS,
                out_of_range.to_payload(),
            )),
            "has a coordinate above 11",
        ),
    ];
    for (name, policy, reason) in poisons {
        std::fs::remove_dir_all(problem.cache()).unwrap();
        {
            // A cache holding only the root: its real numbers around the poisoned policy, in a
            // valid record. The root is committed from it, and its child policy is the parent of
            // every depth-1 node, which is evaluated.
            let cache = PolicyCache::open(&problem.cache()).unwrap();
            let poisoned = NodeRecord {
                policy: Arc::new(policy),
                ..root_record.clone()
            };
            cache.overwrite_record(namespace, &root, &poisoned).unwrap();
            let runtime = tokio::runtime::Builder::new_current_thread()
                .build()
                .unwrap();
            runtime.block_on(cache.flush()).unwrap();
        }
        let run = problem.run(&format!("poisoned-{name}"));
        assert_eq!(run.result, clean.result, "{name}\n{}", run.stderr);
        let warnings: Vec<&str> = run
            .stderr
            .lines()
            .filter(|line| line.contains("invalid cache entry: recomputing"))
            .collect();
        assert_eq!(warnings.len(), 1, "{name}\n{}", run.stderr);
        for needle in [" WARN ", "node=[]", "child policy", reason] {
            assert!(
                warnings[0].contains(needle),
                "{name}: {needle:?} in {}",
                warnings[0]
            );
        }
        // The entry was replaced: the next run is all cache hits, with no warning.
        let again = problem.run(&format!("again-{name}"));
        assert_eq!(again.result, clean.result, "{name}");
        assert!(
            !again.stderr.contains("invalid cache entry"),
            "{name}\n{}",
            again.stderr
        );
    }
}
