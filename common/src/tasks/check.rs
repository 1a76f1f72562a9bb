//! `cursus tasks check`: parse task files of any format, collect every located error, and solve
//! each valid task by breadth-first search over its full state, each file within its
//! [`FileBudget`] (the tasks after it is spent are reported not searched).

use std::path::Path;

use crate::domain::blockdude::task_file as blockdude_file;
use crate::domain::keycorridor::task_file as keycorridor_file;
use crate::domain::TaskFile;
use crate::registry::DomainKind;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::{read_task_file, TaskFileError, TaskFileErrors};
use crate::tasks::file_budget::FileBudget;

/// The domain whose task-file format `text` is: the one that recognises its opening statement
/// ([`crate::domain::Domain::recognises`]; the formats' openings differ, so at most one does).
pub fn detect(text: &str) -> Option<DomainKind> {
    DomainKind::ALL
        .iter()
        .copied()
        .find(|kind| kind.domain().recognises(text))
}

/// Parses and solves every task of one file, all searches within `budget` (a fresh one per
/// file); every parse error is returned, located.
pub fn check_file(
    path: &Path,
    budget: &FileBudget,
) -> Result<(DomainKind, Vec<CheckedTask>), TaskFileErrors> {
    let text = read_task_file(path)?;
    let kind = detect(&text).ok_or_else(|| unknown_format(path, &text))?;
    let tasks = kind
        .domain()
        .check_tasks(TaskFile { text: &text, path }, budget)?;
    Ok((kind, tasks))
}

/// The error of a file no format recognises: what the Block Dude parser and the others (whose
/// comments all start with `#`) find first, located at the earlier of the two, and how every
/// registered format opens.
fn unknown_format(path: &Path, text: &str) -> TaskFileErrors {
    let shorten = |line: &str| -> String {
        let mut short: String = line.chars().take(40).collect();
        if short.len() < line.len() {
            short.push('…');
        }
        short
    };
    // Block Dude comments are `# `, `#<TAB>` and `#`; the other formats skip anything after a
    // `#`, so they share one first word.
    let blockdude = blockdude_file::first_statement(text);
    let keyword = keycorridor_file::first_word(text);
    let (line, column) = match (blockdude, keyword) {
        (Some((line, _)), Some((word_line, column, _))) if word_line <= line => (word_line, column),
        (Some((line, _)), _) => (line, 1),
        (None, Some((line, column, _))) => (line, column),
        (None, None) => (1, 1),
    };
    let reason = match (blockdude, keyword) {
        (None, None) => {
            "unknown task-file format: the file has only blank lines and comments".into()
        }
        _ => {
            let as_blockdude = match blockdude {
                Some((line, text)) => format!(
                    "as Block Dude maps, line {line} `{}` is not a map header `[name] ...` at column 1",
                    shorten(text)
                ),
                None => "as Block Dude maps, it has no map header".to_string(),
            };
            let as_others = match keyword {
                Some((line, _, word)) => format!(
                    "as another format, its first word `{}` (line {line}) opens none",
                    shorten(word)
                ),
                None => "as another format, it has no statement".to_string(),
            };
            format!("unknown task-file format: {as_blockdude}; {as_others}")
        }
    };
    let reason = format!("{reason}; a task file opens with {}", openings());
    TaskFileErrors(vec![TaskFileError::new(path, line, column, reason)])
}

/// How each registered format opens, with its domain's name: "a … (blockdude), …, or a … (external)".
fn openings() -> String {
    let openings: Vec<String> = DomainKind::ALL
        .iter()
        .map(|kind| format!("{} ({})", kind.domain().task_file_opening(), kind.name()))
        .collect();
    match openings.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{}, or {last}", rest.join(", ")),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::solver::SolveOutcome;
    use crate::tasks::solver::{SolverLimit, SolverLimits};

    fn check_file_with_defaults(
        path: &Path,
    ) -> Result<(DomainKind, Vec<CheckedTask>), TaskFileErrors> {
        check_file(path, &FileBudget::default())
    }

    #[test]
    fn formats_are_detected() {
        assert_eq!(
            detect("# c\n\n[pit] width=1 height=1\n"),
            Some(DomainKind::BlockDude)
        );
        assert_eq!(detect("sources a b\n"), Some(DomainKind::Synthetic));
        assert_eq!(
            detect("source S3R1 room_size 3\n"),
            Some(DomainKind::KeyCorridor)
        );
        assert_eq!(detect("hello\n"), None);
    }

    #[test]
    fn detection_skips_comments_as_each_parser_does() {
        // KeyCorridor and synthetic files: `#` starts a comment anywhere, `#x` included.
        let keycorridor = "#x comment\n  # indented\nsource S3R1 room_size 3 num_rows 1 seeds 1\n";
        assert_eq!(detect(keycorridor), Some(DomainKind::KeyCorridor));
        assert_eq!(
            detect("#!synthetic\nsources a b\n"),
            Some(DomainKind::Synthetic)
        );
        // Block Dude: `# `, `#<TAB>` and a lone `#` are comments; the header is at column 1.
        assert_eq!(
            detect("#\tmaps\n#\n[pit] width=1 height=1\n"),
            Some(DomainKind::BlockDude)
        );
        // `#x` is not a Block Dude comment (the parser reports it as text outside a map), and an
        // indented header is not a header.
        assert_eq!(detect("#x\n[pit] width=1 height=1\n"), None);
        assert_eq!(detect("  [pit] width=1 height=1\n"), None);
    }

    #[test]
    fn an_unknown_format_is_located_at_what_each_parser_reads_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "# maps\n#x\n[pit] width=2 height=1\n<E\n").unwrap();
        let errors = check_file_with_defaults(&path).unwrap_err().0;
        assert_eq!((errors.len(), errors[0].line, errors[0].column), (1, 2, 1));
        assert!(
            errors[0].reason.contains("line 2 `#x` is not a map header")
                && errors[0].reason.contains("first word `[pit]` (line 3)"),
            "{}",
            errors[0].reason
        );
        std::fs::write(&path, "# only a comment\n\n").unwrap();
        let errors = check_file_with_defaults(&path).unwrap_err().0;
        assert!(errors[0].reason.contains("only blank lines and comments"));
    }

    #[test]
    fn an_unknown_format_names_how_every_registered_format_opens() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        for text in ["chain-sorce c3 3\n", "# only a comment\n"] {
            std::fs::write(&path, text).unwrap();
            let reason = check_file_with_defaults(&path).unwrap_err().0[0]
                .reason
                .clone();
            for kind in DomainKind::ALL {
                let opening = format!("{} ({})", kind.domain().task_file_opening(), kind.name());
                assert!(reason.contains(&opening), "{opening} missing: {reason}");
            }
        }
    }

    #[test]
    fn the_solver_limits_reach_every_task() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks");
        let limits = SolverLimits {
            max_states: 3,
            max_memory: usize::MAX,
        };
        let budget = FileBudget::new(limits, FileBudget::DEFAULT_MAX_FILE_STATES);
        let (_, tasks) = check_file(&root.join("blockdude-maps.txt"), &budget).unwrap();
        let pit = tasks.iter().find(|task| task.name == "pit").unwrap();
        assert!(
            matches!(
                pit.solution,
                Some(SolveOutcome::LimitReached {
                    states_explored: 3,
                    limit: SolverLimit::States,
                    ..
                })
            ),
            "{:?}",
            pit.solution
        );
    }

    mod fuzz {
        //! Detection and the parsers agree: a file is detected as a format exactly when that
        //! format's parser accepts how the file opens.

        use super::*;
        use crate::domain::blockdude::task_file::parse_blockdude_file;
        use crate::domain::chain::task_file::parse_chain_file;
        use crate::domain::external::task_file::EXTERNAL_FORMAT;
        use crate::domain::keycorridor::task_file::parse_keycorridor_file;
        use crate::domain::synthetic::task_file::parse_synthetic_file;
        use crate::tasks::fuzzing::fuzz_config;
        use proptest::prelude::*;

        /// True if `kind`'s parser reads the file's first statement as its own opening: it
        /// reports no "this is not how the format starts" error there.
        fn parser_accepts_opening(kind: DomainKind, text: &str) -> bool {
            let file = Path::new("fuzz.txt");
            let (errors, opening_error) = match kind {
                DomainKind::BlockDude => {
                    (parse_blockdude_file(text, file).err(), "text outside a map")
                }
                DomainKind::KeyCorridor => (
                    parse_keycorridor_file(text, file).err(),
                    "unknown statement",
                ),
                DomainKind::Synthetic => (
                    parse_synthetic_file(text, file).err(),
                    "the first directive must be",
                ),
                DomainKind::Chain => (parse_chain_file(text, file).err(), "unknown statement"),
                // A TOML file: its opening is its first statement, read as TOML on its own.
                DomainKind::External => {
                    return keycorridor_file::first_word(text).is_some_and(|(line, _, _)| {
                        let first = text.lines().nth(line - 1).unwrap_or_default();
                        toml::from_str::<toml::Table>(first).is_ok_and(|table| {
                            table.len() == 1
                                && table.get("format").and_then(toml::Value::as_str)
                                    == Some(EXTERNAL_FORMAT)
                        })
                    })
                }
            };
            let has_statement = match kind {
                DomainKind::BlockDude => blockdude_file::first_statement(text).is_some(),
                _ => keycorridor_file::first_word(text).is_some(),
            };
            let first_line = match kind {
                DomainKind::BlockDude => blockdude_file::first_statement(text).map(|(l, _)| l),
                _ => keycorridor_file::first_word(text).map(|(l, _, _)| l),
            };
            has_statement
                && !errors.is_some_and(|errors| {
                    errors.0.iter().any(|error| {
                        Some(error.line) == first_line && error.reason.starts_with(opening_error)
                    })
                })
        }

        fn line() -> impl Strategy<Value = String> {
            prop::sample::select(vec![
                "",
                "   ",
                "#",
                "# comment",
                "#\tcomment",
                "#x",
                "  # indented",
                "\t#",
                "#[a]",
                "[a] width=1 height=1",
                " [a] width=1 height=1",
                "[b] width=2 height=1",
                "<E",
                "source S3R1 room_size 3 num_rows 1 seeds 1",
                "target S4R3 room_size 4 num_rows 3",
                "target_test_seeds 5",
                "sources a b",
                "  sources a",
                "sources",
                "bogus",
                "noise 1",
                "chain-source a 3",
                "chain-target t 5",
                "format = \"cursus-external-tasks\"",
                "format = \"cursus-external-tasks\" # the format",
                "format = \"other\"",
                "version = 1",
            ])
            .prop_map(str::to_string)
        }

        proptest! {
            #![proptest_config(fuzz_config(512))]

            #[test]
            fn a_file_is_detected_as_the_format_whose_parser_accepts_its_opening(
                lines in prop::collection::vec(line(), 0..6),
            ) {
                let text = lines.join("\n");
                let detected = detect(&text);
                for &kind in DomainKind::ALL {
                    prop_assert_eq!(
                        parser_accepts_opening(kind, &text),
                        detected == Some(kind),
                        "{:?} on {:?}", kind, text
                    );
                }
            }
        }
    }

    #[test]
    fn shipped_files_check_and_solve() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks");
        let (kind, tasks) = check_file_with_defaults(&root.join("blockdude-maps.txt")).unwrap();
        assert_eq!((kind, tasks.len()), (DomainKind::BlockDude, 36));
        let pit = tasks.iter().find(|task| task.name == "pit").unwrap();
        assert_eq!(
            pit.solution.as_ref().and_then(SolveOutcome::steps),
            Some(10)
        );
        let (kind, tasks) = check_file_with_defaults(&root.join("keycorridor.txt")).unwrap();
        assert_eq!((kind, tasks.len()), (DomainKind::KeyCorridor, 15 + 5 + 15));
        assert!(tasks.iter().all(|task| task
            .solution
            .as_ref()
            .and_then(SolveOutcome::steps)
            .is_some()));
    }

    #[test]
    fn a_file_of_many_keycorridor_seeds_stops_at_the_files_bound_and_names_the_rest() {
        // 2,000 S6R3 layouts: each search discovers thousands of states, so a file bound of
        // 100,000 states is spent within the first hundred layouts and the rest are not searched.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("many-seeds.txt");
        let seeds: Vec<String> = (1..=2_000).map(|seed| seed.to_string()).collect();
        std::fs::write(
            &path,
            format!(
                "source S6R3 room_size 6 num_rows 3 seeds {}\ntarget S4R3 room_size 4 num_rows 3\n\
                 target_training_seeds 1\ntarget_test_seeds 2\n",
                seeds.join(" ")
            ),
        )
        .unwrap();
        let budget = FileBudget::new(SolverLimits::default(), 100_000);
        let (_, tasks) = check_file(&path, &budget).unwrap();
        assert_eq!(tasks.len(), 2_000 + 2, "every layout is listed");
        assert!(budget.spent() <= 100_000, "{}", budget.spent());
        let searched = tasks
            .iter()
            .take_while(|task| !matches!(task.solution, Some(SolveOutcome::NotSearched)))
            .count();
        assert!((1..100).contains(&searched), "{searched} searched");
        // Every task after the bound is reported not searched, the targets included.
        assert!(tasks[searched..]
            .iter()
            .all(|task| task.solution == Some(SolveOutcome::NotSearched)));
    }

    #[test]
    fn unreadable_and_unknown_files_are_located_errors() {
        let errors = check_file_with_defaults(Path::new("/no/such/file")).unwrap_err();
        assert!(errors
            .to_string()
            .starts_with("/no/such/file:1:1: cannot read the file"));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.txt");
        std::fs::write(&path, "bogus\n").unwrap();
        assert!(check_file_with_defaults(&path)
            .unwrap_err()
            .to_string()
            .contains("unknown task-file format"));
    }
}
