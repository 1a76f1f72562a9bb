//! The external task-file format (`docs/external-tasks.md`): TOML naming the source tasks, the
//! target training and test tasks, the domain workers must declare (name and version), and a
//! free-form `[settings]` table that Cursus passes to the workers unread.
//!
//! ```toml
//! format = "cursus-external-tasks"     # the first statement
//! version = 1                          # of this format
//! domain = "frozenlake"                # the name workers declare
//! domain-version = 1                   # the version workers declare
//! sources = ["open-4x4", "holes-4x4"]  # source tasks, in index order
//! target-training = ["lake-8x8"]       # the tasks that score a node
//! target-test = ["lake-8x8"]           # the test phase's tasks
//!
//! [settings]                           # anything; read by the workers only
//! slippery = false
//! ```
//!
//! Every problem is reported at its line and column, all of them at once. Each list holds at most
//! [`MAX_TASKS`] names, and its checks take time linear in its length (a set finds the repeats).

use std::collections::HashSet;
use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use crate::tasks::error::{TaskFileError, TaskFileErrors};

/// The value of the `format` key that opens an external task file.
pub const EXTERNAL_FORMAT: &str = "cursus-external-tasks";
/// The version of the format this build reads.
pub const EXTERNAL_FORMAT_VERSION: i64 = 1;
/// The longest task or domain name.
const MAX_NAME_LENGTH: usize = 64;
/// The most task names one list (`sources`, `target-training`, `target-test`) may hold: far more
/// than a search can use (every source is a child of the root, evaluated before any deeper node).
pub const MAX_TASKS: usize = 10_000;

/// A parsed external task file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExternalTaskSet {
    /// The domain's name, as workers declare it.
    pub domain: String,
    /// The domain's version, as workers declare it.
    pub domain_version: u32,
    /// Source task names in index order.
    pub sources: Vec<String>,
    /// The target training tasks (they score a node).
    pub target_training: Vec<String>,
    /// The target test tasks (the test phase).
    pub target_test: Vec<String>,
}

/// The file's shape, with the position of every value for the error messages.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
struct RawFile {
    format: Spanned<String>,
    version: Spanned<i64>,
    domain: Spanned<String>,
    domain_version: Spanned<i64>,
    sources: Spanned<Vec<Spanned<String>>>,
    target_training: Spanned<Vec<Spanned<String>>>,
    target_test: Spanned<Vec<Spanned<String>>>,
    /// Passed to the workers unread; only its being a table is checked.
    #[serde(default)]
    #[allow(dead_code)]
    settings: Option<toml::Table>,
}

/// True if the first statement of `text` (after blank lines and comments) sets `format` to
/// [`EXTERNAL_FORMAT`].
pub fn opens_as_external_file(text: &str) -> bool {
    let Some(first) = text
        .lines()
        .map(str::trim)
        .find(|line| !line.is_empty() && !line.starts_with('#'))
    else {
        return false;
    };
    let Some((key, value)) = first.split_once('=') else {
        return false;
    };
    let value = value.split('#').next().unwrap_or_default().trim();
    key.trim() == "format" && value == format!("\"{EXTERNAL_FORMAT}\"")
}

/// Parses an external task file; `file` names it in errors.
pub fn parse_external_file(
    text: &str,
    file: &Path,
    is_built_in: fn(&str) -> bool,
) -> Result<ExternalTaskSet, TaskFileErrors> {
    let located = |span: Option<Range<usize>>, reason: String| {
        let (line, column) = line_and_column(text, span.map_or(0, |span| span.start));
        TaskFileError::new(file, line, column, reason)
    };
    let raw: RawFile = toml::from_str(text).map_err(|error| {
        TaskFileErrors(vec![located(
            error.span(),
            error.message().trim().to_string(),
        )])
    })?;
    let mut errors = Vec::new();
    if raw.format.get_ref() != EXTERNAL_FORMAT {
        errors.push(located(
            Some(raw.format.span()),
            format!("format must be \"{EXTERNAL_FORMAT}\""),
        ));
    }
    if *raw.version.get_ref() != EXTERNAL_FORMAT_VERSION {
        errors.push(located(
            Some(raw.version.span()),
            format!(
                "version must be {EXTERNAL_FORMAT_VERSION} (this build reads version {EXTERNAL_FORMAT_VERSION} of the format), found {}",
                raw.version.get_ref()
            ),
        ));
    }
    let domain = raw.domain.get_ref();
    if let Err(reason) = check_name(domain) {
        errors.push(located(
            Some(raw.domain.span()),
            format!("domain: {reason}"),
        ));
    } else if is_built_in(domain) {
        errors.push(located(
            Some(raw.domain.span()),
            format!("domain: `{domain}` is a built-in domain; name yours otherwise (workers that serve `{domain}` are Cursus's own)"),
        ));
    }
    let domain_version = u32::try_from(*raw.domain_version.get_ref())
        .ok()
        .filter(|&version| version >= 1);
    if domain_version.is_none() {
        errors.push(located(
            Some(raw.domain_version.span()),
            format!(
                "domain-version must be a whole number in 1..={}, found {}",
                u32::MAX,
                raw.domain_version.get_ref()
            ),
        ));
    }
    let mut lists = Vec::new();
    for (key, list) in [
        ("sources", &raw.sources),
        ("target-training", &raw.target_training),
        ("target-test", &raw.target_test),
    ] {
        if list.get_ref().is_empty() {
            errors.push(located(
                Some(list.span()),
                format!("{key} is empty: name at least one task"),
            ));
        }
        if list.get_ref().len() > MAX_TASKS {
            errors.push(located(
                Some(list.span()),
                format!(
                    "{key} names {} tasks: a list holds at most {MAX_TASKS}",
                    list.get_ref().len()
                ),
            ));
            continue;
        }
        let mut seen: HashSet<&str> = HashSet::with_capacity(list.get_ref().len());
        for name in list.get_ref() {
            if let Err(reason) = check_name(name.get_ref()) {
                errors.push(located(Some(name.span()), format!("{key}: {reason}")));
            } else if !seen.insert(name.get_ref()) {
                errors.push(located(
                    Some(name.span()),
                    format!("{key}: task `{}` is listed twice", name.get_ref()),
                ));
            }
        }
        lists.push(
            list.get_ref()
                .iter()
                .map(|name| name.get_ref().clone())
                .collect(),
        );
    }
    if !errors.is_empty() {
        return Err(TaskFileErrors(errors));
    }
    let target_test = lists.pop().unwrap_or_default();
    let target_training = lists.pop().unwrap_or_default();
    let sources = lists.pop().unwrap_or_default();
    Ok(ExternalTaskSet {
        domain: domain.clone(),
        domain_version: domain_version.expect("checked above"),
        sources,
        target_training,
        target_test,
    })
}

/// Checks a task or domain name: 1 to 64 characters, letters, digits, `-`, `_` and `.`, starting
/// with a letter or digit (names appear in logs, file names and curriculum labels). The rule of
/// the domain names a worker declares too (`cursus_proto::convert::served_domains_from_wire`).
pub fn check_name(name: &str) -> Result<(), String> {
    let valid_start = name
        .chars()
        .next()
        .is_some_and(|first| first.is_ascii_alphanumeric());
    let valid_chars = name
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if name.is_empty() || name.len() > MAX_NAME_LENGTH || !valid_start || !valid_chars {
        return Err(format!(
            "`{}` is not a name: use 1 to {MAX_NAME_LENGTH} letters, digits, `-`, `_` or `.`, starting with a letter or digit",
            name.escape_debug()
        ));
    }
    Ok(())
}

/// The 1-based line and column (in characters) of byte `offset` of `text`.
fn line_and_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |index| index + 1);
    (line, before[line_start..].chars().count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The registry's answer, as the external domain gets it.
    fn built_in(name: &str) -> bool {
        crate::registry::DomainKind::from_name(name).is_some()
    }

    const FILE: &str = r#"# FrozenLake curricula
format = "cursus-external-tasks"
version = 1
domain = "frozenlake"
domain-version = 2
sources = ["open-4x4", "holes-4x4"]
target-training = ["lake-8x8"]
target-test = ["lake-8x8", "lake-8x8-b"]

[settings]
slippery = false
maps = { open-4x4 = ["SFFF", "FFFF", "FFFF", "FFFG"] }
"#;

    fn errors_of(text: &str) -> Vec<String> {
        parse_external_file(text, Path::new("tasks.toml"), built_in)
            .unwrap_err()
            .0
            .iter()
            .map(ToString::to_string)
            .collect()
    }

    #[test]
    fn a_valid_file_gives_its_names_and_domain() {
        assert!(opens_as_external_file(FILE));
        let set = parse_external_file(FILE, Path::new("tasks.toml"), built_in).unwrap();
        assert_eq!(
            set,
            ExternalTaskSet {
                domain: "frozenlake".into(),
                domain_version: 2,
                sources: vec!["open-4x4".into(), "holes-4x4".into()],
                target_training: vec!["lake-8x8".into()],
                target_test: vec!["lake-8x8".into(), "lake-8x8-b".into()],
            }
        );
    }

    #[test]
    fn only_a_file_that_opens_with_the_format_is_recognised() {
        assert!(!opens_as_external_file(
            "version = 1\nformat = \"cursus-external-tasks\"\n"
        ));
        assert!(!opens_as_external_file("format = \"other\"\n"));
        assert!(opens_as_external_file(
            "\n# c\nformat = \"cursus-external-tasks\" # the format\n"
        ));
        assert!(!opens_as_external_file(""));
    }

    #[test]
    fn every_problem_is_reported_at_its_line_and_column() {
        let text = FILE
            .replace("version = 1", "version = 3")
            .replace("domain-version = 2", "domain-version = 0")
            .replace("\"holes-4x4\"]", "\"open-4x4\", \"bad name\"]")
            .replace("target-training = [\"lake-8x8\"]", "target-training = []");
        assert_eq!(
            errors_of(&text),
            [
                "tasks.toml:3:11: version must be 1 (this build reads version 1 of the format), found 3",
                "tasks.toml:5:18: domain-version must be a whole number in 1..=4294967295, found 0",
                "tasks.toml:6:24: sources: task `open-4x4` is listed twice",
                "tasks.toml:6:36: sources: `bad name` is not a name: use 1 to 64 letters, digits, `-`, `_` or `.`, starting with a letter or digit",
                "tasks.toml:7:19: target-training is empty: name at least one task",
            ]
        );
    }

    #[test]
    fn toml_errors_and_unknown_or_missing_keys_are_located() {
        // The TOML parser notices the unclosed array where the next line starts.
        let errors = errors_of(&FILE.replace("sources = [", "sources = [[["));
        assert!(errors[0].starts_with("tasks.toml:7:1: "), "{errors:?}");
        let errors = errors_of(&FILE.replace("target-test", "target-tests"));
        assert!(
            errors[0].starts_with("tasks.toml:8:1: unknown field `target-tests`"),
            "{errors:?}"
        );
        let errors = errors_of(&FILE.replace("domain = \"frozenlake\"\n", ""));
        assert!(errors[0].contains("missing field `domain`"), "{errors:?}");
    }

    /// `FILE` with `sources` set to `names`.
    fn with_sources(names: &[String]) -> String {
        let list: Vec<String> = names.iter().map(|name| format!("\"{name}\"")).collect();
        FILE.replace(
            "sources = [\"open-4x4\", \"holes-4x4\"]",
            &format!("sources = [{}]", list.join(", ")),
        )
    }

    #[test]
    fn every_repeat_of_a_name_is_reported_and_only_repeats() {
        let names: Vec<String> = ["a", "b", "a", "c", "b", "a"].map(String::from).to_vec();
        // `sources = [` is 11 characters: the names open at columns 12, 17, 22, 27, 32, 37; the
        // repeats are the third, fifth and sixth.
        assert_eq!(
            errors_of(&with_sources(&names)),
            [
                "tasks.toml:6:22: sources: task `a` is listed twice",
                "tasks.toml:6:32: sources: task `b` is listed twice",
                "tasks.toml:6:37: sources: task `a` is listed twice",
            ]
        );
    }

    #[test]
    fn a_list_of_up_to_the_maximum_parses_and_a_longer_one_is_refused_once() {
        let names: Vec<String> = (0..MAX_TASKS).map(|i| format!("t{i}")).collect();
        let set =
            parse_external_file(&with_sources(&names), Path::new("tasks.toml"), built_in).unwrap();
        assert_eq!(set.sources, names);
        // One more name, and all of them repeats of one: a single error for the list, at its
        // opening bracket (column 11), naming the maximum, instead of one per name.
        let names = vec!["same".to_string(); MAX_TASKS + 1];
        assert_eq!(
            errors_of(&with_sources(&names)),
            ["tasks.toml:6:11: sources names 10001 tasks: a list holds at most 10000"]
        );
    }

    #[test]
    fn a_built_in_domain_name_is_refused() {
        let errors = errors_of(&FILE.replace("\"frozenlake\"", "\"blockdude\""));
        assert_eq!(errors.len(), 1);
        assert!(errors[0].starts_with("tasks.toml:4:10: domain: `blockdude` is a built-in"));
    }
}
