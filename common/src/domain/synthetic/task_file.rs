//! The synthetic domain (design.md §9.3): node scores, step costs and policy-change values come from a
//! formula or from a table, with no RL. It tests the search and the distributed layer fast, replays
//! recorded trees, and lets users study generators on their own recorded results.
//!
//! File format (one directive per line, `#` starts a comment, tokens separated by white space):
//!
//! ```text
//! sources a b c d e          # required, first: the source task names, in index order
//! policy-bytes 64            # size of the opaque child policy each node returns (default 64, at most 64 MiB)
//! source-steps 1000          # formula: steps charged per appended source task (default 1000)
//! target-steps 4000          # formula: steps charged for scoring every node (default 4000)
//! noise 1.0                  # formula: amplitude of the per-node noise, drawn from the node seed (default 1)
//! duration-ms 50             # each evaluation takes this long (a sleep, no CPU; default 0, at most 600000)
//! utility a 2.5              # formula: the utility of source `a` (default: derived from its name, in [-1, 1])
//! node -   score=-10 source-steps=0 target-steps=400 policy-change=0      # table: the root
//! node a,b score=3.5 source-steps=120 target-steps=400 policy-change=0.4  # table: curriculum a then b
//! ```
//!
//! With any `node` line the file is a table and every evaluated curriculum needs a row; otherwise the
//! formula gives, for curriculum t1..tk with node seed s:
//! `score = Σ_i utility(t_i) / i + noise · (2·u(s) − 1)` (u uniform in [0, 1) from s),
//! `source steps = k·source-steps` charged for the appended task only (`source-steps` per node but the
//! root), `target steps = target-steps`, `policy change = u'(s)`.

use std::path::Path;

use rustc_hash::FxHashMap;

use crate::curriculum::{Curriculum, TaskIndex};
use crate::rng::{mix_seed, Rng};
use crate::tasks::error::{TaskFileError, TaskFileErrors};
use crate::tasks::words::line_words;

/// The largest `policy-bytes` accepted (64 MiB): every node's policy is that big, in memory, in
/// the cache and on the wire (whose limit is the policy codec's 256 MiB payload).
pub const MAX_POLICY_BYTES: u64 = 64 << 20;

/// One row of a synthetic table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticRow {
    /// The node score.
    pub score: f64,
    /// Steps charged for training on the appended task.
    pub source_steps: u64,
    /// Steps charged for scoring.
    pub target_steps: u64,
    /// The PolicyChange heuristic's value.
    pub policy_change: f64,
}

/// How node results are produced.
#[derive(Debug, Clone, PartialEq)]
pub enum SyntheticModel {
    /// The formula of the module docs.
    Formula {
        /// Per-source utilities, by task index.
        utilities: Vec<f64>,
        /// Steps per appended source task.
        source_steps: u64,
        /// Steps per node for scoring.
        target_steps: u64,
        /// Noise amplitude.
        noise: f64,
    },
    /// One row per curriculum.
    Table(FxHashMap<Curriculum, SyntheticRow>),
}

/// A parsed synthetic task set.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticTaskSet {
    /// Source task names, in index order.
    pub sources: Vec<String>,
    /// Bytes of the opaque child policy each node returns.
    pub policy_bytes: usize,
    /// Where results come from.
    pub model: SyntheticModel,
    /// How long each evaluation takes (a sleep in [`SyntheticTaskSet::row`]), to study parallel
    /// evaluation with real per-node delays.
    pub duration: std::time::Duration,
}

/// The largest `duration-ms` accepted (10 minutes).
pub const MAX_DURATION_MS: u64 = 600_000;

/// A curriculum the table has no row for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the synthetic table has no row for curriculum {0}")]
pub struct MissingRow(pub Curriculum);

impl From<MissingRow> for crate::evaluation::EvaluationError {
    fn from(MissingRow(node): MissingRow) -> Self {
        Self::MissingRow(node)
    }
}

impl SyntheticTaskSet {
    /// The result of node `node` with node seed `seed`, after [`SyntheticTaskSet::duration`].
    pub fn row(&self, node: &Curriculum, seed: u64) -> Result<SyntheticRow, MissingRow> {
        if !self.duration.is_zero() {
            std::thread::sleep(self.duration);
        }
        match &self.model {
            SyntheticModel::Table(rows) => rows
                .get(node)
                .copied()
                .ok_or_else(|| MissingRow(node.clone())),
            SyntheticModel::Formula {
                utilities,
                source_steps,
                target_steps,
                noise,
            } => {
                let mut rng = Rng::new(mix_seed(seed, 0x5359_4e54));
                let utility: f64 = node
                    .tasks()
                    .iter()
                    .enumerate()
                    .map(|(i, &task)| utilities[task as usize] / (i + 1) as f64)
                    .sum();
                let score = utility + noise * (2.0 * rng.next_f64() - 1.0);
                Ok(SyntheticRow {
                    score,
                    source_steps: if node.is_empty() { 0 } else { *source_steps },
                    target_steps: *target_steps,
                    policy_change: rng.next_f64(),
                })
            }
        }
    }

    /// The set with only the sources at `indices` (in that order; they become 0..). Table rows of
    /// curricula using other sources are dropped.
    pub fn restricted_to(&self, indices: &[usize]) -> SyntheticTaskSet {
        let new_index = |old: TaskIndex| {
            indices
                .iter()
                .position(|&i| i == old as usize)
                .map(|i| i as TaskIndex)
        };
        let model = match &self.model {
            SyntheticModel::Formula {
                utilities,
                source_steps,
                target_steps,
                noise,
            } => SyntheticModel::Formula {
                utilities: indices.iter().map(|&i| utilities[i]).collect(),
                source_steps: *source_steps,
                target_steps: *target_steps,
                noise: *noise,
            },
            SyntheticModel::Table(rows) => SyntheticModel::Table(
                rows.iter()
                    .filter_map(|(curriculum, row)| {
                        let tasks: Option<Vec<TaskIndex>> =
                            curriculum.tasks().iter().map(|&t| new_index(t)).collect();
                        Some((Curriculum::from_tasks(tasks?)?, *row))
                    })
                    .collect(),
            ),
        };
        SyntheticTaskSet {
            sources: indices.iter().map(|&i| self.sources[i].clone()).collect(),
            policy_bytes: self.policy_bytes,
            model,
            duration: self.duration,
        }
    }

    /// The opaque child policy of a node: `policy_bytes` bytes drawn from the node seed.
    pub fn policy(&self, seed: u64) -> Vec<u8> {
        let mut rng = Rng::new(mix_seed(seed, 0x504f_4c49));
        let mut bytes = Vec::with_capacity(self.policy_bytes + 8);
        while bytes.len() < self.policy_bytes {
            bytes.extend_from_slice(&rng.next_u64().to_le_bytes());
        }
        bytes.truncate(self.policy_bytes);
        bytes
    }
}

/// Parses a synthetic task-set file; every error is reported with its line and column.
pub fn parse_synthetic_file(text: &str, file: &Path) -> Result<SyntheticTaskSet, TaskFileErrors> {
    let mut errors = Vec::new();
    let mut error = |line: usize, column: usize, reason: String| {
        errors.push(TaskFileError::new(file, line, column, reason))
    };
    let mut sources: Option<Vec<String>> = None;
    let mut policy_bytes = 64usize;
    let mut source_steps = 1000u64;
    let mut target_steps = 4000u64;
    let mut noise = 1.0f64;
    let mut duration_ms = 0u64;
    let mut utilities: FxHashMap<String, f64> = FxHashMap::default();
    let mut rows: FxHashMap<Curriculum, SyntheticRow> = FxHashMap::default();

    for (index, raw_line) in text.lines().enumerate() {
        let line_number = index + 1;
        let tokens = line_words(raw_line);
        let Some(&(directive_column, directive)) = tokens.first() else {
            continue;
        };
        let arguments = &tokens[1..];
        if directive != "sources" && sources.is_none() {
            error(
                line_number,
                directive_column,
                "the first directive must be `sources NAME...`".into(),
            );
            continue;
        }
        match directive {
            "sources" => {
                if sources.is_some() {
                    error(line_number, directive_column, "`sources` given twice".into());
                    continue;
                }
                if arguments.is_empty() {
                    error(line_number, directive_column, "`sources` needs at least one name".into());
                }
                let mut names = Vec::new();
                for &(column, name) in arguments {
                    if names.iter().any(|n| n == name) {
                        error(line_number, column, format!("source `{name}` is listed twice"));
                    } else if name == "-" || name.contains(',') {
                        error(line_number, column, format!("`{name}` is not a valid source name"));
                    } else {
                        names.push(name.to_string());
                    }
                }
                sources = Some(names);
            }
            "policy-bytes" | "source-steps" | "target-steps" => {
                match single_argument::<u64>(arguments, directive_column) {
                    Ok(value) if directive == "policy-bytes" && value > MAX_POLICY_BYTES => error(
                        line_number,
                        arguments[0].0,
                        format!("policy-bytes {value} is above the limit {MAX_POLICY_BYTES} (64 MiB)"),
                    ),
                    Ok(value) => match directive {
                        "policy-bytes" => policy_bytes = value as usize,
                        "source-steps" => source_steps = value,
                        _ => target_steps = value,
                    },
                    Err((column, reason)) => error(line_number, column, format!("{directive}: {reason}")),
                }
            }
            "duration-ms" => match single_argument::<u64>(arguments, directive_column) {
                Ok(value) if value <= MAX_DURATION_MS => duration_ms = value,
                Ok(_) => error(line_number, arguments[0].0, format!("duration-ms must be at most {MAX_DURATION_MS}")),
                Err((column, reason)) => error(line_number, column, format!("duration-ms: {reason}")),
            },
            "noise" => match single_argument::<f64>(arguments, directive_column) {
                Ok(value) if value.is_finite() && value >= 0.0 => noise = value,
                Ok(_) => error(line_number, arguments[0].0, "noise must be a finite number >= 0".into()),
                Err((column, reason)) => error(line_number, column, format!("noise: {reason}")),
            },
            "utility" => {
                let names = sources.as_deref().unwrap_or_default();
                match arguments {
                    [(name_column, name), (value_column, value)] => {
                        if !names.iter().any(|n| n == name) {
                            error(line_number, *name_column, format!("unknown source `{name}`"));
                        } else {
                            match value.parse::<f64>() {
                                Ok(v) if v.is_finite() => {
                                    utilities.insert(name.to_string(), v);
                                }
                                _ => error(line_number, *value_column, format!("`{value}` is not a finite number")),
                            }
                        }
                    }
                    _ => error(line_number, directive_column, "expected `utility NAME VALUE`".into()),
                }
            }
            "node" => {
                let names = sources.as_deref().unwrap_or_default();
                match parse_node_row(arguments, names) {
                    Ok((curriculum, row)) => {
                        if rows.insert(curriculum.clone(), row).is_some() {
                            error(line_number, arguments[0].0, format!("curriculum {curriculum} has two rows"));
                        }
                    }
                    Err((column, reason)) => error(line_number, column.max(directive_column), reason),
                }
            }
            other => error(
                line_number,
                directive_column,
                format!("unknown directive `{other}` (expected sources, policy-bytes, source-steps, target-steps, noise, duration-ms, utility or node)"),
            ),
        }
    }
    if sources.is_none() {
        error(1, 1, "no `sources` line".into());
    }
    if !errors.is_empty() {
        errors.sort_by_key(|error| (error.line, error.column));
        return Err(TaskFileErrors(errors));
    }
    let sources = sources.expect("a missing `sources` line is an error");
    let model = if rows.is_empty() {
        let utilities = sources
            .iter()
            .map(|name| {
                utilities
                    .get(name)
                    .copied()
                    .unwrap_or_else(|| name_utility(name))
            })
            .collect();
        SyntheticModel::Formula {
            utilities,
            source_steps,
            target_steps,
            noise,
        }
    } else {
        SyntheticModel::Table(rows)
    };
    Ok(SyntheticTaskSet {
        sources,
        policy_bytes,
        model,
        duration: std::time::Duration::from_millis(duration_ms),
    })
}

/// True if the first directive of `text` (comments and blank lines skipped by the parser's own
/// rule) is `sources`: how `tasks check` recognises the format.
pub fn opens_as_synthetic_file(text: &str) -> bool {
    text.lines()
        .find_map(|line| line_words(line).first().map(|&(_, word)| word))
        == Some("sources")
}

/// A default utility in [-1, 1] derived from a source's name (stable across runs and machines).
fn name_utility(name: &str) -> f64 {
    let seed = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |hash, byte| {
        (hash ^ byte as u64).wrapping_mul(0x100_0000_01b3)
    });
    2.0 * Rng::new(seed).next_f64() - 1.0
}

fn single_argument<T: std::str::FromStr>(
    arguments: &[(usize, &str)],
    directive_column: usize,
) -> Result<T, (usize, String)> {
    match arguments {
        [(column, value)] => value
            .parse::<T>()
            .map_err(|_| (*column, format!("`{value}` is not a valid number"))),
        _ => Err((directive_column, "expected exactly one value".into())),
    }
}

/// `node a,b score=.. source-steps=.. target-steps=.. policy-change=..`
fn parse_node_row(
    arguments: &[(usize, &str)],
    sources: &[String],
) -> Result<(Curriculum, SyntheticRow), (usize, String)> {
    let Some(&(curriculum_column, curriculum_text)) = arguments.first() else {
        return Err((
            1,
            "expected `node CURRICULUM score=.. source-steps=.. target-steps=.. policy-change=..`"
                .into(),
        ));
    };
    let mut tasks: Vec<TaskIndex> = Vec::new();
    if curriculum_text != "-" {
        for name in curriculum_text.split(',') {
            match sources.iter().position(|s| s == name) {
                Some(index) => tasks.push(index as TaskIndex),
                None => {
                    return Err((
                        curriculum_column,
                        format!("unknown source `{name}` in curriculum `{curriculum_text}`"),
                    ))
                }
            }
        }
    }
    let curriculum = Curriculum::from_tasks(tasks).ok_or_else(|| {
        (
            curriculum_column,
            format!("curriculum `{curriculum_text}` repeats a task"),
        )
    })?;
    let mut row = SyntheticRow {
        score: f64::NAN,
        source_steps: 0,
        target_steps: 0,
        policy_change: 0.0,
    };
    for &(column, field) in &arguments[1..] {
        let Some((key, value)) = field.split_once('=') else {
            return Err((column, format!("expected KEY=VALUE, found `{field}`")));
        };
        let number = |what: &str| {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    (
                        column + key.len() + 1,
                        format!("{what}: `{value}` is not a finite number"),
                    )
                })
        };
        let count = |what: &str| {
            value.parse::<u64>().map_err(|_| {
                (
                    column + key.len() + 1,
                    format!("{what}: `{value}` is not a whole number >= 0"),
                )
            })
        };
        match key {
            "score" => row.score = number("score")?,
            "policy-change" => row.policy_change = number("policy-change")?,
            "source-steps" => row.source_steps = count("source-steps")?,
            "target-steps" => row.target_steps = count("target-steps")?,
            other => return Err((column, format!("unknown field `{other}` (expected score, source-steps, target-steps, policy-change)"))),
        }
    }
    if row.score.is_nan() {
        return Err((
            curriculum_column,
            format!("curriculum `{curriculum_text}` has no score="),
        ));
    }
    Ok((curriculum, row))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<SyntheticTaskSet, TaskFileErrors> {
        parse_synthetic_file(text, Path::new("test.txt"))
    }

    #[test]
    fn a_duration_delays_every_evaluation() {
        let set = parse("sources a b\nduration-ms 30\n").unwrap();
        assert_eq!(set.duration, std::time::Duration::from_millis(30));
        let started = std::time::Instant::now();
        set.row(&Curriculum::root(), 1).unwrap();
        assert!(
            started.elapsed() >= set.duration,
            "the row waits its duration"
        );
        assert!(parse("sources a\n").unwrap().duration.is_zero());
        let error = parse("sources a\nduration-ms 600001\n").unwrap_err();
        assert!(
            error
                .to_string()
                .contains("duration-ms must be at most 600000"),
            "{error}"
        );
    }

    #[test]
    fn formula_is_deterministic_and_charges_costs() {
        let set = parse("sources a b c\nsource-steps 10\ntarget-steps 40\nutility b 5\n").unwrap();
        let node = Curriculum::from_tasks(vec![1, 0]).unwrap();
        let first = set.row(&node, 99).unwrap();
        assert_eq!(first, set.row(&node, 99).unwrap());
        assert_ne!(first.score, set.row(&node, 100).unwrap().score);
        assert_eq!((first.source_steps, first.target_steps), (10, 40));
        assert_eq!(set.row(&Curriculum::root(), 1).unwrap().source_steps, 0);
        // utility(b) = 5 dominates noise 1: b first scores above 4.
        assert!(first.score > 4.0 - 1.0 - 1.0);
        assert_eq!(set.policy(7).len(), 64);
        assert_eq!(set.policy(7), set.policy(7));
    }

    #[test]
    fn table_rows_and_missing_rows() {
        let set = parse("sources a b\nnode - score=-1 target-steps=5\nnode b,a score=2.5 source-steps=3 target-steps=5 policy-change=0.5\n").unwrap();
        let ba = Curriculum::from_tasks(vec![1, 0]).unwrap();
        assert_eq!(
            set.row(&ba, 0).unwrap(),
            SyntheticRow {
                score: 2.5,
                source_steps: 3,
                target_steps: 5,
                policy_change: 0.5
            }
        );
        assert_eq!(set.row(&Curriculum::root(), 0).unwrap().score, -1.0);
        let a = Curriculum::from_tasks(vec![0]).unwrap();
        assert_eq!(set.row(&a, 0), Err(MissingRow(a)));
    }

    #[test]
    fn errors_are_located() {
        let errors =
            parse("sources a a\nnoise x\nnode a,c score=1\nbogus 1\nnode a score=1 colour=red\n")
                .unwrap_err()
                .0;
        let located: Vec<(usize, usize)> = errors.iter().map(|e| (e.line, e.column)).collect();
        assert_eq!(
            located,
            vec![(1, 11), (2, 7), (3, 6), (4, 1), (5, 16)],
            "{errors:?}"
        );
        assert!(errors[0].reason.contains("listed twice"));
        assert!(errors[2].reason.contains("unknown source `c`"));
        assert!(errors[3].reason.contains("unknown directive"));
        let missing = parse("noise 1\n").unwrap_err().0;
        assert!(missing[0].reason.contains("first directive"));
    }

    #[test]
    fn errors_are_sorted_and_columns_count_characters() {
        let located = |text: &str| -> Vec<(usize, usize)> {
            let errors = parse(text).unwrap_err().0;
            errors.iter().map(|e| (e.line, e.column)).collect()
        };
        // Two directives before any `sources`, and no `sources` line at all (reported at 1:1).
        assert_eq!(located("noise 1\nnoise 2\n"), vec![(1, 1), (1, 1), (2, 1)]);
        // `a` listed twice at character 13 (byte 14: `é` takes two).
        assert_eq!(located("sources é a a\n"), vec![(1, 13)]);
    }

    #[test]
    fn policy_bytes_above_the_limit_are_refused() {
        let errors = parse("sources a\npolicy-bytes 1099511627776\n")
            .unwrap_err()
            .0;
        assert_eq!((errors[0].line, errors[0].column), (2, 14), "{errors:?}");
        assert!(errors[0].reason.contains("above the limit"), "{errors:?}");
        assert_eq!(
            parse(&format!("sources a\npolicy-bytes {MAX_POLICY_BYTES}\n"))
                .unwrap()
                .policy_bytes as u64,
            MAX_POLICY_BYTES
        );
    }

    mod fuzz {
        //! Property tests: random and mutated synthetic files never make the parser panic; it
        //! returns task sets whose every row is usable, or errors located inside the text.

        use super::*;
        use crate::tasks::fuzzing::{assert_located_in, fuzz_config, mutated, COMMENT_LINE};
        use proptest::prelude::*;

        fn check(text: &str) {
            let file = Path::new("fuzz.txt");
            let set = match parse_synthetic_file(text, file) {
                Err(errors) => return assert_located_in(&errors, text, file),
                Ok(set) => set,
            };
            assert!(!set.sources.is_empty());
            let mut names = set.sources.clone();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), set.sources.len(), "names are unique");
            assert!(set
                .sources
                .iter()
                .all(|name| name != "-" && !name.contains(',')));
            assert!(set.policy_bytes as u64 <= MAX_POLICY_BYTES);
            if set.policy_bytes <= 4096 {
                assert_eq!(set.policy(7).len(), set.policy_bytes);
            }
            match &set.model {
                SyntheticModel::Formula {
                    utilities, noise, ..
                } => {
                    assert_eq!(utilities.len(), set.sources.len());
                    assert!(noise.is_finite() && *noise >= 0.0);
                    let every_source: Vec<TaskIndex> =
                        (0..set.sources.len() as TaskIndex).collect();
                    for node in [
                        Curriculum::root(),
                        Curriculum::from_tasks(every_source).unwrap(),
                    ] {
                        let row = set.row(&node, 11).unwrap();
                        assert!(row.score.is_finite() && row.policy_change.is_finite());
                    }
                }
                SyntheticModel::Table(rows) => {
                    assert!(!rows.is_empty());
                    for (curriculum, row) in rows {
                        assert!(curriculum
                            .tasks()
                            .iter()
                            .all(|&task| (task as usize) < set.sources.len()));
                        assert!(row.score.is_finite() && row.policy_change.is_finite());
                        assert_eq!(set.row(curriculum, 0), Ok(*row));
                    }
                }
            }
        }

        fn token() -> impl Strategy<Value = String> {
            prop_oneof![
                4 => prop::sample::select(vec![
                    "sources", "policy-bytes", "source-steps", "target-steps", "noise", "utility",
                    "node", "a", "b", "c", "-", "a,b", "b,a", "a,a", "a,z", ",", "1", "-1", "0.5",
                    "NaN", "inf", "1e400", "18446744073709551615", "18446744073709551616",
                    "67108864", "67108865", "score=1", "score=NaN", "source-steps=3",
                    "target-steps=-1", "policy-change=0.5", "colour=red", "=", "score=", "#",
                    "é", "x#y",
                ])
                .prop_map(str::to_string),
                1 => "[ -~]{1,5}",
            ]
        }

        fn line() -> impl Strategy<Value = String> {
            prop_oneof![
                6 => prop::collection::vec(token(), 0..8).prop_map(|tokens| tokens.join(" ")),
                1 => COMMENT_LINE,
                1 => any::<String>(),
            ]
        }

        proptest! {
            #![proptest_config(fuzz_config(256))]

            #[test]
            fn random_lines_give_task_sets_or_located_errors(
                lines in prop::collection::vec(line(), 0..12),
                sources_first in any::<bool>(),
            ) {
                let mut text = if sources_first { "sources a b c\n".to_string() } else { String::new() };
                text.push_str(&lines.join("\n"));
                check(&text);
            }

            #[test]
            fn mutated_valid_files_give_task_sets_or_located_errors(
                table in any::<bool>(),
                position in any::<prop::sample::Index>(),
                replacement in prop::sample::select(vec!["", "#", "\n", " ", "9", "x", "é", ",", "="]),
            ) {
                let valid = if table {
                    "sources a b\nnode - score=-1 target-steps=5\nnode b,a score=2.5 source-steps=3 target-steps=5 policy-change=0.5\n"
                } else {
                    "sources a b c\npolicy-bytes 16\nsource-steps 10\ntarget-steps 40\nnoise 0.5\nutility b 5\n"
                };
                check(&mutated(valid, position, replacement));
            }
        }
    }
}
