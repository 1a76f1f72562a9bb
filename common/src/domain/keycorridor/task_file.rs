//! KeyCorridor task-set files (`tasks/keycorridor.txt`, format in `docs/keycorridor-task-format.md`).
//!
//! A task set names the source task classes with the layout seeds of their fixed layouts, and
//! the target class with its target-training and target-test seeds. One statement per line,
//! tokens separated by whitespace, `#` to the end of the line is a comment:
//!
//! ```text
//! source S3R1 room_size 3 num_rows 1 seeds 101 102 103
//! target S4R3 room_size 4 num_rows 3
//! target_training_seeds 601 602 603 604 605
//! target_test_seeds 701 702 703
//! ```
//!
//! The parser reports every error it finds, each at its line and column.

use crate::tasks::error::{read_task_file, TaskFileError, TaskFileErrors};
use rustc_hash::FxHashMap;
use std::path::{Path, PathBuf};

/// The shipped task set (design.md §9.2).
pub const SHIPPED_KEYCORRIDOR_TASKS: &str = include_str!("../../../tasks/keycorridor.txt");

/// Smallest room size (MiniGrid's `RoomGrid` asserts `room_size >= 3`).
pub const MIN_ROOM_SIZE: usize = 3;
/// Largest room size accepted (MiniGrid registers up to 6).
pub const MAX_ROOM_SIZE: usize = 32;
/// Largest number of room rows (the doors of 8 rows fill the 32-door state).
pub const MAX_NUM_ROWS: usize = 8;

/// One source task class and the seeds of its fixed layouts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyCorridorSource {
    pub name: String,
    pub room_size: usize,
    pub num_rows: usize,
    pub layout_seeds: Vec<u64>,
}

/// A parsed task-set file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyCorridorTaskSet {
    /// In file order (a source's index is its position here).
    pub sources: Vec<KeyCorridorSource>,
    pub target_name: String,
    pub target_room_size: usize,
    pub target_num_rows: usize,
    pub target_training_seeds: Vec<u64>,
    pub target_test_seeds: Vec<u64>,
}

/// Reads and parses the task-set file at `path`.
pub fn load_keycorridor_file(path: &Path) -> Result<KeyCorridorTaskSet, TaskFileErrors> {
    parse_keycorridor_file(&read_task_file(path)?, path)
}

/// Parses task-set `text`; `file` names it in errors.
pub fn parse_keycorridor_file(
    text: &str,
    file: &Path,
) -> Result<KeyCorridorTaskSet, TaskFileErrors> {
    let mut parser = Parser {
        file: file.to_path_buf(),
        errors: Vec::new(),
        sources: Vec::new(),
        saw_source_statement: false,
        source_lines: FxHashMap::default(),
        target: None,
        training: None,
        test: None,
    };
    let mut line_count = 0;
    for (index, line) in text.lines().enumerate() {
        line_count = index + 1;
        let tokens = tokenize(line);
        if let Some(first) = tokens.first() {
            parser.statement(index + 1, line, first, &tokens);
        }
    }
    parser.finish(line_count.max(1))
}

/// The statements of the format, by their first word.
pub const STATEMENT_KEYWORDS: [&str; 4] = [
    "source",
    "target",
    "target_training_seeds",
    "target_test_seeds",
];

/// The first word of `text` outside comments (by the parser's own tokenizer), with its 1-based
/// line and column.
pub fn first_word(text: &str) -> Option<(usize, usize, &str)> {
    text.lines().enumerate().find_map(|(index, line)| {
        tokenize(line)
            .first()
            .map(|token| (index + 1, token.column, token.text))
    })
}

/// True if [`first_word`] is a statement keyword of this format: how `tasks check` recognises it.
pub fn opens_as_keycorridor_file(text: &str) -> bool {
    first_word(text).is_some_and(|(_, _, word)| STATEMENT_KEYWORDS.contains(&word))
}

/// A whitespace-separated word with its 1-based column.
#[derive(Debug, Clone, Copy)]
struct Token<'a> {
    text: &'a str,
    column: usize,
}

/// The tokens of `line` before any `#`.
fn tokenize(line: &str) -> Vec<Token<'_>> {
    let content = line.split('#').next().unwrap_or("");
    let mut tokens = Vec::new();
    let mut start: Option<usize> = None;
    for (byte, character) in content
        .char_indices()
        .chain(std::iter::once((content.len(), ' ')))
    {
        match (character.is_whitespace(), start) {
            (false, None) => start = Some(byte),
            (true, Some(begin)) => {
                tokens.push(Token {
                    text: &content[begin..byte],
                    column: content[..begin].chars().count() + 1,
                });
                start = None;
            }
            _ => {}
        }
    }
    tokens
}

/// A seed list with the line it came from and each seed's column.
struct SeedList {
    line: usize,
    seeds: Vec<(u64, usize)>,
}

/// The target class line.
struct Target {
    line: usize,
    name: String,
    room_size: usize,
    num_rows: usize,
}

struct Parser {
    file: PathBuf,
    errors: Vec<TaskFileError>,
    sources: Vec<KeyCorridorSource>,
    /// A `source` line was seen (even one with errors).
    saw_source_statement: bool,
    /// Source (and target) name → the line defining it.
    source_lines: FxHashMap<String, usize>,
    target: Option<Target>,
    training: Option<SeedList>,
    test: Option<SeedList>,
}

impl Parser {
    fn error(&mut self, line: usize, column: usize, reason: impl Into<String>) {
        self.errors
            .push(TaskFileError::new(&self.file, line, column, reason));
    }

    fn statement(&mut self, line: usize, text: &str, keyword: &Token<'_>, tokens: &[Token<'_>]) {
        let end_column = text
            .split('#')
            .next()
            .unwrap_or("")
            .trim_end()
            .chars()
            .count()
            + 1;
        match keyword.text {
            "source" => {
                self.saw_source_statement = true;
                self.source(line, end_column, tokens);
            }
            "target" => self.target(line, end_column, tokens),
            "target_training_seeds" | "target_test_seeds" => {
                let training = keyword.text == "target_training_seeds";
                let previous = if training { &self.training } else { &self.test };
                if let Some(previous) = previous {
                    let first = previous.line;
                    self.error(
                        line,
                        keyword.column,
                        format!(
                            "second `{}` line (the first is on line {first})",
                            keyword.text
                        ),
                    );
                    return;
                }
                let seeds = self.seeds(line, end_column, &tokens[1..], keyword.text);
                let list = Some(SeedList { line, seeds });
                if training {
                    self.training = list;
                } else {
                    self.test = list;
                }
            }
            other => self.error(
                line,
                keyword.column,
                format!(
                    "unknown statement `{other}`: expected `source`, `target`, \
                     `target_training_seeds` or `target_test_seeds`"
                ),
            ),
        }
    }

    /// `NAME room_size S num_rows R` starting at `tokens[1]`; `None` after reporting an error.
    fn class(
        &mut self,
        line: usize,
        end_column: usize,
        tokens: &[Token<'_>],
    ) -> Option<(String, usize, usize)> {
        let Some(name) = tokens.get(1) else {
            self.error(
                line,
                end_column,
                format!("expected a task name after `{}`", tokens[0].text),
            );
            return None;
        };
        if let Some(&first) = self.source_lines.get(name.text) {
            self.error(
                line,
                name.column,
                format!("task name `{}` is already used on line {first}", name.text),
            );
        } else {
            self.source_lines.insert(name.text.to_string(), line);
        }
        let room_size = self.keyword_number(
            line,
            end_column,
            tokens,
            2,
            "room_size",
            MIN_ROOM_SIZE,
            MAX_ROOM_SIZE,
        )?;
        let num_rows =
            self.keyword_number(line, end_column, tokens, 4, "num_rows", 1, MAX_NUM_ROWS)?;
        Some((name.text.to_string(), room_size, num_rows))
    }

    /// `KEYWORD N` at `tokens[at..]`, with `N` in `low..=high`.
    #[allow(clippy::too_many_arguments)]
    fn keyword_number(
        &mut self,
        line: usize,
        end_column: usize,
        tokens: &[Token<'_>],
        at: usize,
        keyword: &str,
        low: usize,
        high: usize,
    ) -> Option<usize> {
        match tokens.get(at) {
            None => {
                self.error(line, end_column, format!("expected `{keyword}` here"));
                return None;
            }
            Some(token) if token.text != keyword => {
                self.error(
                    line,
                    token.column,
                    format!("expected `{keyword}`, found `{}`", token.text),
                );
                return None;
            }
            Some(_) => {}
        }
        let Some(value) = tokens.get(at + 1) else {
            self.error(
                line,
                end_column,
                format!("expected a number after `{keyword}`"),
            );
            return None;
        };
        match value.text.parse::<usize>() {
            Ok(number) if (low..=high).contains(&number) => Some(number),
            Ok(number) => {
                self.error(
                    line,
                    value.column,
                    format!("{keyword} {number} is outside {low}..={high}"),
                );
                None
            }
            Err(_) => {
                self.error(
                    line,
                    value.column,
                    format!("{keyword} must be a whole number, found `{}`", value.text),
                );
                None
            }
        }
    }

    fn source(&mut self, line: usize, end_column: usize, tokens: &[Token<'_>]) {
        let Some((name, room_size, num_rows)) = self.class(line, end_column, tokens) else {
            return;
        };
        match tokens.get(6) {
            None => {
                self.error(
                    line,
                    end_column,
                    "expected `seeds` and the layout seeds here",
                );
                return;
            }
            Some(token) if token.text != "seeds" => {
                self.error(
                    line,
                    token.column,
                    format!("expected `seeds`, found `{}`", token.text),
                );
                return;
            }
            Some(_) => {}
        }
        let seeds = self.seeds(line, end_column, &tokens[7..], "seeds");
        self.sources.push(KeyCorridorSource {
            name,
            room_size,
            num_rows,
            layout_seeds: seeds.into_iter().map(|(seed, _)| seed).collect(),
        });
    }

    fn target(&mut self, line: usize, end_column: usize, tokens: &[Token<'_>]) {
        if let Some(first) = &self.target {
            let first = first.line;
            self.error(
                line,
                tokens[0].column,
                format!("second `target` line (the first is on line {first})"),
            );
            return;
        }
        let Some((name, room_size, num_rows)) = self.class(line, end_column, tokens) else {
            return;
        };
        if let Some(extra) = tokens.get(6) {
            self.error(
                line,
                extra.column,
                format!(
                    "unexpected `{}`: the target's seeds go on their own lines",
                    extra.text
                ),
            );
        }
        self.target = Some(Target {
            line,
            name,
            room_size,
            num_rows,
        });
    }

    /// One or more distinct seeds; each parsed seed with its column.
    fn seeds(
        &mut self,
        line: usize,
        end_column: usize,
        tokens: &[Token<'_>],
        what: &str,
    ) -> Vec<(u64, usize)> {
        if tokens.is_empty() {
            self.error(
                line,
                end_column,
                format!("expected at least one seed after `{what}`"),
            );
        }
        let mut seeds: Vec<(u64, usize)> = Vec::new();
        for token in tokens {
            match token.text.parse::<u64>() {
                Err(_) => self.error(
                    line,
                    token.column,
                    format!(
                        "a seed must be a whole number below 2^64, found `{}`",
                        token.text
                    ),
                ),
                Ok(seed) if seeds.iter().any(|&(other, _)| other == seed) => {
                    self.error(line, token.column, format!("seed {seed} is listed twice"))
                }
                Ok(seed) => seeds.push((seed, token.column)),
            }
        }
        seeds
    }

    fn finish(mut self, last_line: usize) -> Result<KeyCorridorTaskSet, TaskFileErrors> {
        if !self.saw_source_statement {
            self.error(
                last_line,
                1,
                "no `source` line: a task set needs at least one source class",
            );
        }
        let target = self.target.take();
        let training = self.training.take();
        let test = self.test.take();
        if target.is_none() {
            self.error(
                last_line,
                1,
                "no `target` line: the task set needs a target class",
            );
        }
        if training.is_none() {
            self.error(last_line, 1, "no `target_training_seeds` line");
        }
        if test.is_none() {
            self.error(last_line, 1, "no `target_test_seeds` line");
        }
        if let (Some(training), Some(test)) = (&training, &test) {
            for &(seed, column) in &test.seeds {
                if training.seeds.iter().any(|&(other, _)| other == seed) {
                    let training_line = training.line;
                    self.error(
                        test.line,
                        column,
                        format!(
                            "seed {seed} is also a target training seed (line {training_line}): \
                             test tasks must differ from training tasks"
                        ),
                    );
                }
            }
        }
        if !self.errors.is_empty() {
            self.errors.sort_by_key(|error| (error.line, error.column));
            return Err(TaskFileErrors(self.errors));
        }
        let (Some(target), Some(training), Some(test)) = (target, training, test) else {
            unreachable!("missing parts were reported as errors");
        };
        Ok(KeyCorridorTaskSet {
            sources: self.sources,
            target_name: target.name,
            target_room_size: target.room_size,
            target_num_rows: target.num_rows,
            target_training_seeds: training.seeds.into_iter().map(|(seed, _)| seed).collect(),
            target_test_seeds: test.seeds.into_iter().map(|(seed, _)| seed).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<KeyCorridorTaskSet, TaskFileErrors> {
        parse_keycorridor_file(text, Path::new("tasks.txt"))
    }

    /// The (line, column) of every error, and the reasons.
    fn errors(text: &str) -> Vec<(usize, usize, String)> {
        parse(text)
            .expect_err("the text has errors")
            .0
            .into_iter()
            .map(|error| (error.line, error.column, error.reason))
            .collect()
    }

    const VALID: &str = "\
# a comment
source S3R1 room_size 3 num_rows 1 seeds 1 2 3   # trailing comment
source  S4R2  room_size 4  num_rows 2  seeds 7
target S4R3 room_size 4 num_rows 3
target_training_seeds 10 11
target_test_seeds 20 21 22
";

    #[test]
    fn the_shipped_task_set_has_the_designed_classes_and_seed_counts() {
        let tasks = parse_keycorridor_file(SHIPPED_KEYCORRIDOR_TASKS, Path::new("keycorridor.txt"))
            .unwrap_or_else(|errors| panic!("{errors}"));
        let classes: Vec<(&str, usize, usize, usize)> = tasks
            .sources
            .iter()
            .map(|s| {
                (
                    s.name.as_str(),
                    s.room_size,
                    s.num_rows,
                    s.layout_seeds.len(),
                )
            })
            .collect();
        assert_eq!(
            classes,
            [
                ("S3R1", 3, 1, 3),
                ("S3R2", 3, 2, 3),
                ("S3R3", 3, 3, 3),
                ("S4R1", 4, 1, 3),
                ("S4R2", 4, 2, 3)
            ]
        );
        assert_eq!(
            (
                tasks.target_name.as_str(),
                tasks.target_room_size,
                tasks.target_num_rows
            ),
            ("S4R3", 4, 3)
        );
        assert_eq!(tasks.target_training_seeds.len(), 5);
        assert_eq!(tasks.target_test_seeds.len(), 15);
    }

    #[test]
    fn a_valid_file_parses_in_order_with_comments_and_extra_spaces() {
        let tasks = parse(VALID).expect("valid");
        assert_eq!(tasks.sources.len(), 2);
        assert_eq!(tasks.sources[0].layout_seeds, [1, 2, 3]);
        assert_eq!(tasks.sources[1].name, "S4R2");
        assert_eq!(tasks.sources[1].num_rows, 2);
        assert_eq!(tasks.target_training_seeds, [10, 11]);
        assert_eq!(tasks.target_test_seeds, [20, 21, 22]);
    }

    #[test]
    fn bad_tokens_are_reported_at_their_line_and_column() {
        let text = "\
source S3R1 room_size 2 num_rows 1 seeds 1
source S3R2 room_size 3 rows 2 seeds 1
source S3R3 room_size 3 num_rows 3 seeds 5 x 5
frobnicate
target S4R3 room_size 4 num_rows 3
target_training_seeds 10 11
target_test_seeds 11 12
";
        let found = errors(text);
        let positions: Vec<(usize, usize)> = found.iter().map(|(l, c, _)| (*l, *c)).collect();
        assert_eq!(
            positions,
            [(1, 23), (2, 25), (3, 44), (3, 46), (4, 1), (7, 19)],
            "{found:?}"
        );
        assert!(found[0].2.contains("room_size 2 is outside 3..=32"));
        assert!(found[1].2.contains("expected `num_rows`, found `rows`"));
        assert!(found[2].2.contains("found `x`"));
        assert!(found[3].2.contains("seed 5 is listed twice"));
        assert!(found[4].2.contains("unknown statement `frobnicate`"));
        assert!(found[5].2.contains("also a target training seed (line 6)"));
    }

    #[test]
    fn missing_parts_and_repeats_are_reported() {
        let text = "\
source S3R1 room_size 3 num_rows 1
source S3R1 room_size 3 num_rows 1 seeds 4
target S4R3 room_size 4 num_rows 3 seeds 9
target S4R3 room_size 4 num_rows 3
target_training_seeds
";
        let found = errors(text);
        let positions: Vec<(usize, usize)> = found.iter().map(|(l, c, _)| (*l, *c)).collect();
        assert_eq!(
            positions,
            [(1, 35), (2, 8), (3, 36), (4, 1), (5, 1), (5, 22)],
            "{found:?}"
        );
        assert!(found[0].2.contains("expected `seeds`"));
        assert!(found[1].2.contains("already used on line 1"));
        assert!(found[2].2.contains("own lines"));
        assert!(found[3]
            .2
            .contains("second `target` line (the first is on line 3)"));
        assert!(found[4].2.contains("no `target_test_seeds` line"));
        assert!(found[5].2.contains("at least one seed"));
    }

    #[test]
    fn an_empty_file_names_every_missing_statement() {
        let found = errors("# nothing\n");
        assert_eq!(found.len(), 4);
        assert!(found
            .iter()
            .all(|(line, column, _)| (*line, *column) == (1, 1)));
    }

    #[test]
    fn load_reports_an_unreadable_file_and_reads_a_real_one() {
        let missing =
            load_keycorridor_file(Path::new("/nonexistent/keycorridor.txt")).expect_err("missing");
        assert_eq!(missing.0[0].line, 1);
        assert!(missing
            .to_string()
            .starts_with("/nonexistent/keycorridor.txt:1:1: cannot read"));
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/keycorridor.txt");
        assert_eq!(
            load_keycorridor_file(&path)
                .expect("shipped file loads")
                .sources
                .len(),
            5
        );
    }

    mod fuzz {
        //! Property tests: random and mutated task-set files never make the parser panic; it
        //! returns task sets that keep the format's rules, or errors located inside the text.
        //! The layouts of every size the parser accepts generate without panicking.

        use super::*;
        use crate::domain::keycorridor::env::{KeyCorridor, KeyCorridorConfig};
        use crate::env::Environment;
        use crate::tasks::fuzzing::{
            assert_located_in, fuzz_config, mutated, random_file, COMMENT_LINE,
        };
        use proptest::prelude::*;

        fn distinct(seeds: &[u64]) -> bool {
            let mut sorted = seeds.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            sorted.len() == seeds.len()
        }

        fn check(text: &str) {
            let file = Path::new("fuzz.txt");
            match parse_keycorridor_file(text, file) {
                Err(errors) => assert_located_in(&errors, text, file),
                Ok(set) => {
                    assert!(!set.sources.is_empty());
                    let classes = set
                        .sources
                        .iter()
                        .map(|source| (source.room_size, source.num_rows, &source.layout_seeds))
                        .chain(std::iter::once((
                            set.target_room_size,
                            set.target_num_rows,
                            &set.target_training_seeds,
                        )));
                    for (room_size, num_rows, seeds) in classes {
                        assert!((MIN_ROOM_SIZE..=MAX_ROOM_SIZE).contains(&room_size));
                        assert!((1..=MAX_NUM_ROWS).contains(&num_rows));
                        assert!(!seeds.is_empty() && distinct(seeds), "{seeds:?}");
                    }
                    assert!(!set.target_test_seeds.is_empty() && distinct(&set.target_test_seeds));
                    assert!(set
                        .target_test_seeds
                        .iter()
                        .all(|seed| !set.target_training_seeds.contains(seed)));
                    let mut names: Vec<&str> = set
                        .sources
                        .iter()
                        .map(|source| source.name.as_str())
                        .collect();
                    names.push(&set.target_name);
                    names.sort_unstable();
                    names.dedup();
                    assert_eq!(names.len(), set.sources.len() + 1, "names are unique");
                }
            }
        }

        fn token() -> impl Strategy<Value = String> {
            prop_oneof![
                4 => prop::sample::select(vec![
                    "source", "target", "target_training_seeds", "target_test_seeds",
                    "room_size", "num_rows", "seeds", "S3R1", "S4R3", "#", "#x", "-1", "0", "3",
                    "4", "32", "33", "8", "9", "18446744073709551615", "18446744073709551616",
                    "1e3", "é",
                ])
                .prop_map(str::to_string),
                1 => (0u64..20).prop_map(|seed| seed.to_string()),
                1 => "[ -~]{1,5}",
            ]
        }

        fn line() -> impl Strategy<Value = String> {
            prop_oneof![
                6 => prop::collection::vec(token(), 0..10).prop_map(|tokens| tokens.join(" ")),
                1 => (MIN_ROOM_SIZE..=MAX_ROOM_SIZE + 1, 0..=MAX_NUM_ROWS + 1, 0u64..5)
                    .prop_map(|(size, rows, seed)| {
                        format!("source S{size}R{rows} room_size {size} num_rows {rows} seeds {seed}")
                    }),
                1 => COMMENT_LINE,
                1 => any::<String>(),
            ]
        }

        proptest! {
            #![proptest_config(fuzz_config(256))]

            #[test]
            fn random_lines_give_task_sets_or_located_errors(text in random_file(line(), 0..12)) {
                check(&text);
            }

            #[test]
            fn mutated_valid_files_give_task_sets_or_located_errors(
                position in any::<prop::sample::Index>(),
                replacement in prop::sample::select(vec!["", "#", "\n", " ", "9", "x", "é", "-"]),
            ) {
                check(&mutated(VALID, position, replacement));
            }
        }

        proptest! {
            #![proptest_config(fuzz_config(32))]

            #[test]
            fn every_accepted_size_generates_its_layouts(
                room_size in MIN_ROOM_SIZE..=MAX_ROOM_SIZE,
                num_rows in 1..=MAX_NUM_ROWS,
                seed in any::<u64>(),
            ) {
                let mut env = KeyCorridor::new(KeyCorridorConfig { room_size, num_rows, max_steps: 400 });
                env.reset(seed);
                prop_assert!(!env.is_terminal(), "the start is not the exit");
            }
        }
    }
}
