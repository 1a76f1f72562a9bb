//! Block Dude map files (`tasks/blockdude-maps.txt`): the format and its parser.
//!
//! A file is a list of maps. Each map is a header line followed by its rows, top row first:
//!
//! ```text
//! [pit]  role=target  width=10 height=9
//! ..........
//! #B..<....#
//! ```
//!
//! - Header: `[name]` at column 1, then whitespace-separated fields in any order: `width=W` and
//!   `height=H` (required, 1..=255), and optionally `role=source N` (source task number N) or
//!   `role=target`. A map without a role is a spare task (`Unassigned`). Names are unique and
//!   contain no whitespace.
//! - Rows: exactly `height` rows of exactly `width` symbols: `#` brick, `B` movable block, `E` exit,
//!   `<` / `>` the agent facing west / east, `.` empty. The bottom row is y = 0, the left column
//!   x = 0. Exactly one agent (never holding at the start) and one exit. A map's rows end at the
//!   first blank line, the next header or the end of the file. Trailing whitespace is ignored.
//!   Blocks and the agent may float in the air: BURLAP applies no gravity until the agent moves.
//! - Comments: a line starting with `#` followed by a space or tab is a comment anywhere (map rows
//!   never contain whitespace). Outside a map's rows a line that is just `#` is a comment too;
//!   inside them it is a one-cell row.
//! - Across the file: source numbers are 0..n−1 for n sources, each used once; at most one target.
//!
//! The parser reports every problem it finds, each with file, line, column and reason.

use crate::domain::blockdude::env::{BlockDudeMap, BlockDudeState, MAX_MAP_SIDE};
use crate::tasks::error::{read_task_file, TaskFileError, TaskFileErrors};
use crate::tasks::words::words_at;
use rustc_hash::FxHashMap;
use std::path::{Path, PathBuf};

/// The shipped task set: the 9 sources and the target `pit` of design.md §9.1, plus spare maps.
pub const SHIPPED_BLOCKDUDE_MAPS: &str = include_str!("../../../tasks/blockdude-maps.txt");

/// The names of design.md §9.1's nine source maps in index order, as the shipped file's tests
/// expect them.
#[cfg(test)]
pub(crate) const DESIGN_SOURCE_NAMES: [&str; 9] = [
    "1_L",
    "2_L2",
    "3_min",
    "4",
    "pit_min",
    "reverse_min",
    "step_min",
    "step",
    "useless_bc",
];

/// The part a map plays in the task set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockDudeRole {
    /// Source task number N (`role=source N`).
    Source(usize),
    /// The target task (`role=target`).
    Target,
    /// No role: a spare map.
    Unassigned,
}

/// One map of a file with its name and role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockDudeTask {
    /// The name in the header's brackets.
    pub name: String,
    /// The role given in the header.
    pub role: BlockDudeRole,
    /// The map (its name is `name`).
    pub map: BlockDudeMap,
    /// 1-based line of the header.
    pub line: usize,
}

/// Reads and parses the file at `path`. An unreadable file is one error at line 1, column 1.
pub fn load_blockdude_file(path: &Path) -> Result<Vec<BlockDudeTask>, TaskFileErrors> {
    parse_blockdude_file(&read_task_file(path)?, path)
}

/// Parses a map file; `file` names it in the errors. Returns every map in file order, or every
/// error found, sorted by line and column.
pub fn parse_blockdude_file(text: &str, file: &Path) -> Result<Vec<BlockDudeTask>, TaskFileErrors> {
    let mut parser = Parser {
        file: file.to_path_buf(),
        errors: Vec::new(),
    };
    let mut sections: Vec<Section<'_>> = Vec::new();
    let mut open_section: Option<Section<'_>> = None;
    for (index, raw_line) in text.lines().enumerate() {
        let line_number = index + 1;
        let line = raw_line.trim_end();
        match (LineKind::of(line), open_section.as_mut()) {
            (LineKind::Blank, _) => sections.extend(open_section.take()),
            // A comment, also between the rows of a map.
            (LineKind::Comment, _) => {}
            (LineKind::Header, _) => {
                sections.extend(open_section.take());
                open_section = Some(parser.header(line_number, line));
            }
            (LineKind::BareHash | LineKind::Text, Some(section)) => {
                section.rows.push((line_number, line))
            }
            // Outside a map's rows, a lone '#' is a comment.
            (LineKind::BareHash, None) => {}
            (LineKind::Text, None) => parser.error(
                line_number,
                1,
                "text outside a map: a map starts with a header like '[name] width=W height=H', \
                 and comments start with '# '"
                    .to_string(),
            ),
        }
    }
    sections.extend(open_section);

    let tasks: Vec<Option<BlockDudeTask>> = sections.iter().map(|s| parser.map(s)).collect();
    parser.check_names(&sections);
    parser.check_roles(&sections);
    if !parser.errors.is_empty() {
        parser
            .errors
            .sort_by_key(|error| (error.line, error.column));
        return Err(TaskFileErrors(parser.errors));
    }
    Ok(tasks.into_iter().flatten().collect())
}

/// What a line is to the parser (trailing whitespace already removed).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LineKind {
    /// Nothing: ends a map's rows.
    Blank,
    /// `#` followed by a space or tab: a comment anywhere.
    Comment,
    /// Just `#`: a comment outside a map's rows, a one-cell row inside them.
    BareHash,
    /// `[` at column 1: a map header.
    Header,
    /// Anything else: a row inside a map, an error outside.
    Text,
}

impl LineKind {
    fn of(line: &str) -> Self {
        if line.is_empty() {
            LineKind::Blank
        } else if line.starts_with("# ") || line.starts_with("#\t") {
            LineKind::Comment
        } else if line == "#" {
            LineKind::BareHash
        } else if line.starts_with('[') {
            LineKind::Header
        } else {
            LineKind::Text
        }
    }
}

/// The first line of `text` that this parser does not skip as blank or a comment (by its own
/// rule), with its 1-based number, trailing whitespace removed.
pub fn first_statement(text: &str) -> Option<(usize, &str)> {
    text.lines()
        .map(str::trim_end)
        .enumerate()
        .find(|(_, line)| {
            !matches!(
                LineKind::of(line),
                LineKind::Blank | LineKind::Comment | LineKind::BareHash
            )
        })
        .map(|(index, line)| (index + 1, line))
}

/// True if [`first_statement`] is a map header: how `tasks check` recognises the format.
pub fn opens_as_blockdude_file(text: &str) -> bool {
    first_statement(text).is_some_and(|(_, line)| LineKind::of(line) == LineKind::Header)
}

/// The sources of `tasks` in source-number order.
pub fn sources(tasks: &[BlockDudeTask]) -> Vec<&BlockDudeTask> {
    let mut sources: Vec<(usize, &BlockDudeTask)> = tasks
        .iter()
        .filter_map(|task| match task.role {
            BlockDudeRole::Source(number) => Some((number, task)),
            _ => None,
        })
        .collect();
    sources.sort_by_key(|&(number, _)| number);
    sources.into_iter().map(|(_, task)| task).collect()
}

/// The target of `tasks`, if one has the target role.
pub fn target(tasks: &[BlockDudeTask]) -> Option<&BlockDudeTask> {
    tasks.iter().find(|task| task.role == BlockDudeRole::Target)
}

/// A value read from the header, with the 1-based column it was written at.
#[derive(Debug, Clone, Copy)]
struct Located<T> {
    value: T,
    column: usize,
}

/// One map as written: the header fields that could be read and the raw rows.
struct Section<'a> {
    line: usize,
    name: Option<Located<String>>,
    role: Option<Located<BlockDudeRole>>,
    width: Option<Located<usize>>,
    height: Option<Located<usize>>,
    rows: Vec<(usize, &'a str)>,
}

impl Section<'_> {
    fn display_name(&self) -> &str {
        self.name.as_ref().map_or("?", |name| name.value.as_str())
    }
}

/// Collects the errors while the file is read.
struct Parser {
    file: PathBuf,
    errors: Vec<TaskFileError>,
}

impl Parser {
    fn error(&mut self, line: usize, column: usize, reason: String) {
        self.errors
            .push(TaskFileError::new(&self.file, line, column, reason));
    }

    /// Reads a header line (it starts with '[').
    fn header<'a>(&mut self, line_number: usize, line: &str) -> Section<'a> {
        let mut section = Section {
            line: line_number,
            name: None,
            role: None,
            width: None,
            height: None,
            rows: Vec::new(),
        };
        let Some(close) = line.find(']') else {
            let column = line.chars().count() + 1;
            self.error(
                line_number,
                column,
                "the header needs ']' after the map's name".into(),
            );
            return section;
        };
        let name = &line[1..close];
        if name.is_empty() {
            self.error(
                line_number,
                2,
                "the map's name between '[' and ']' is empty".into(),
            );
        } else if let Some(offset) = name.chars().position(char::is_whitespace) {
            self.error(
                line_number,
                offset + 2,
                format!("the map name '{name}' contains whitespace"),
            );
        } else {
            section.name = Some(Located {
                value: name.to_string(),
                column: 2,
            });
        }
        let fields_column = line[..=close].chars().count() + 1;
        let tokens = words_at(&line[close + 1..], fields_column);
        let mut tokens = tokens.into_iter().peekable();
        let mut mentioned: Vec<&str> = Vec::new();
        while let Some((column, token)) = tokens.next() {
            let Some((key, value)) = token.split_once('=') else {
                self.error(
                    line_number,
                    column,
                    format!("unexpected '{token}' in the header: fields are written key=value"),
                );
                continue;
            };
            let value_column = column + key.chars().count() + 1;
            mentioned.push(key);
            match key {
                "width" | "height" => {
                    let Some(side) = self.side(line_number, value_column, key, value) else {
                        continue;
                    };
                    let slot = if key == "width" {
                        &mut section.width
                    } else {
                        &mut section.height
                    };
                    if let Some(first) = slot {
                        let first_column = first.column;
                        self.duplicate_field(line_number, column, key, first_column);
                    } else {
                        *slot = Some(Located {
                            value: side,
                            column,
                        });
                    }
                }
                "role" => {
                    let role = match value {
                        "target" => Some(BlockDudeRole::Target),
                        "source" => self.source_number(line_number, column, &mut tokens),
                        _ => {
                            self.error(
                                line_number,
                                value_column,
                                format!("unknown role '{value}': write 'role=source N' or 'role=target'"),
                            );
                            None
                        }
                    };
                    let Some(role) = role else { continue };
                    if let Some(first) = section.role {
                        self.duplicate_field(line_number, column, key, first.column);
                    } else {
                        section.role = Some(Located {
                            value: role,
                            column,
                        });
                    }
                }
                _ => self.error(
                    line_number,
                    column,
                    format!("unknown header field '{key}': the fields are role, width and height"),
                ),
            }
        }
        let end_column = line.chars().count() + 1;
        for key in ["width", "height"] {
            // A field written with a bad value has its own error already.
            if !mentioned.contains(&key) {
                let example = key.to_uppercase();
                self.error(
                    line_number,
                    end_column,
                    format!("the header has no {key}={example}"),
                );
            }
        }
        section
    }

    fn side(&mut self, line: usize, column: usize, key: &str, value: &str) -> Option<usize> {
        match value.parse::<usize>() {
            Ok(side) if (1..=MAX_MAP_SIDE).contains(&side) => Some(side),
            _ => {
                self.error(
                    line,
                    column,
                    format!(
                        "the {key} must be a whole number from 1 to {MAX_MAP_SIDE}, not '{value}'"
                    ),
                );
                None
            }
        }
    }

    /// Reads the N of `role=source N` (the token after `role=source`).
    fn source_number(
        &mut self,
        line: usize,
        role_column: usize,
        tokens: &mut std::iter::Peekable<std::vec::IntoIter<(usize, &str)>>,
    ) -> Option<BlockDudeRole> {
        match tokens.peek() {
            Some(&(column, token)) if !token.contains('=') => {
                tokens.next();
                match token.parse::<usize>() {
                    Ok(number) => Some(BlockDudeRole::Source(number)),
                    Err(_) => {
                        self.error(
                            line,
                            column,
                            format!("the source number must be a whole number 0, 1, 2, ..., not '{token}'"),
                        );
                        None
                    }
                }
            }
            _ => {
                self.error(
                    line,
                    role_column,
                    "role=source needs its number after a space, e.g. 'role=source 0'".into(),
                );
                None
            }
        }
    }

    fn duplicate_field(&mut self, line: usize, column: usize, key: &str, first_column: usize) {
        self.error(
            line,
            column,
            format!("the {key} field is given twice (first at column {first_column})"),
        );
    }

    /// Checks a section's rows and builds its map if the section has no errors.
    fn map(&mut self, section: &Section<'_>) -> Option<BlockDudeTask> {
        let errors_before = self.errors.len();
        let name = section.display_name().to_string();
        let width = section.width.map(|width| width.value);
        let mut agents: Vec<(usize, usize, (usize, usize), bool)> = Vec::new();
        let mut exits: Vec<(usize, usize, (usize, usize))> = Vec::new();
        let mut blocks = Vec::new();
        let mut brick_positions = Vec::new();
        let row_count = section.rows.len();
        for (row_index, &(line, row)) in section.rows.iter().enumerate() {
            let y = row_count - 1 - row_index;
            let mut length = 0;
            for (offset, symbol) in row.chars().enumerate() {
                length += 1;
                let (column, position) = (offset + 1, (offset, y));
                match symbol {
                    '.' => {}
                    '#' => brick_positions.push(position),
                    'B' => blocks.push(position),
                    'E' => exits.push((line, column, position)),
                    '<' | '>' => agents.push((line, column, position, symbol == '>')),
                    _ => self.error(
                        line,
                        column,
                        format!("unknown map symbol '{symbol}': the symbols are # B E < > and ."),
                    ),
                }
            }
            if let Some(width) = width.filter(|&width| width != length) {
                self.error(
                    line,
                    length.min(width) + 1,
                    format!("this row of map '{name}' has {length} cells but the header says width={width}"),
                );
            }
        }
        if let Some(height) = section.height {
            let height_value = height.value;
            if row_count < height_value {
                self.error(
                    section.line,
                    height.column,
                    format!("map '{name}' has {row_count} rows but its header says height={height_value}"),
                );
            } else if row_count > height_value {
                let (line, _) = section.rows[height_value];
                self.error(
                    line,
                    1,
                    format!(
                        "map '{name}' has {row_count} rows but its header says height={height_value} \
                         (a blank line ends a map)"
                    ),
                );
            }
        }
        let agent_positions: Vec<(usize, usize)> = agents.iter().map(|a| (a.0, a.1)).collect();
        let exit_positions: Vec<(usize, usize)> = exits.iter().map(|e| (e.0, e.1)).collect();
        self.exactly_one(section, "agent", "'<' or '>'", &agent_positions);
        self.exactly_one(section, "exit", "'E'", &exit_positions);
        if self.errors.len() > errors_before {
            return None;
        }
        let (Some(width), Some(height), Some(role_name)) =
            (width, section.height, section.name.as_ref())
        else {
            return None;
        };
        let height = height.value;
        let mut bricks = vec![false; width * height];
        for (x, y) in brick_positions {
            bricks[x * height + y] = true;
        }
        let (_, _, agent, facing_east) = agents[0];
        let initial_state = BlockDudeState::new(agent, facing_east, false, blocks);
        match BlockDudeMap::new(
            role_name.value.clone(),
            width,
            height,
            bricks,
            exits[0].2,
            initial_state,
        ) {
            Ok(map) => Some(BlockDudeTask {
                name: role_name.value.clone(),
                role: section
                    .role
                    .map_or(BlockDudeRole::Unassigned, |role| role.value),
                map,
                line: section.line,
            }),
            Err(error) => {
                self.error(section.line, 1, format!("map '{name}': {error}"));
                None
            }
        }
    }

    /// Reports a missing `what` at the header, or each one after the first where it is written.
    fn exactly_one(
        &mut self,
        section: &Section<'_>,
        what: &str,
        symbols: &str,
        positions: &[(usize, usize)],
    ) {
        let name = section.display_name().to_string();
        let Some(&(first_line, first_column)) = positions.first() else {
            self.error(
                section.line,
                1,
                format!("map '{name}' has no {what}: draw one with {symbols}"),
            );
            return;
        };
        for &(line, column) in &positions[1..] {
            self.error(
                line,
                column,
                format!(
                    "map '{name}' has a second {what} here; the first is at line {first_line}, \
                     column {first_column} (a map has exactly one)"
                ),
            );
        }
    }

    fn check_names(&mut self, sections: &[Section<'_>]) {
        let mut first_line: FxHashMap<&str, usize> = FxHashMap::default();
        for section in sections {
            let Some(name) = &section.name else { continue };
            if let Some(&line) = first_line.get(name.value.as_str()) {
                self.error(
                    section.line,
                    name.column,
                    format!(
                        "the name '{}' is already used by the map at line {line}",
                        name.value
                    ),
                );
            } else {
                first_line.insert(&name.value, section.line);
            }
        }
    }

    fn check_roles(&mut self, sections: &[Section<'_>]) {
        let mut source_lines: FxHashMap<usize, usize> = FxHashMap::default();
        let mut sources: Vec<(usize, usize, usize)> = Vec::new();
        let mut first_target: Option<(usize, String)> = None;
        for section in sections {
            let Some(role) = section.role else { continue };
            match role.value {
                BlockDudeRole::Source(number) => {
                    sources.push((number, section.line, role.column));
                    if let Some(&line) = source_lines.get(&number) {
                        self.error(
                            section.line,
                            role.column,
                            format!(
                                "source number {number} is already used by the map at line {line}"
                            ),
                        );
                    } else {
                        source_lines.insert(number, section.line);
                    }
                }
                BlockDudeRole::Target => {
                    if let Some((line, name)) = &first_target {
                        let reason = format!(
                            "a second target: '{name}' at line {line} is the target (a file has at most one)"
                        );
                        self.error(section.line, role.column, reason);
                    } else {
                        first_target = Some((section.line, section.display_name().to_string()));
                    }
                }
                BlockDudeRole::Unassigned => {}
            }
        }
        let count = sources.len();
        for &(number, line, column) in &sources {
            if number >= count {
                self.error(
                    line,
                    column,
                    format!(
                        "source number {number} is out of range: the file has {count} sources, \
                         numbered 0 to {}",
                        count - 1
                    ),
                );
            }
        }
        let Some(&(_, last_line, last_column)) = sources.last() else {
            return;
        };
        for number in (0..count).filter(|number| !source_lines.contains_key(number)) {
            self.error(
                last_line,
                last_column,
                format!(
                    "no map is source {number}: the {count} sources must be numbered 0 to {} once each",
                    count - 1
                ),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Vec<BlockDudeTask>, TaskFileErrors> {
        parse_blockdude_file(text, Path::new("maps.txt"))
    }

    /// The (line, column, reason) of every error of `text`.
    fn errors(text: &str) -> Vec<(usize, usize, String)> {
        let errors = parse(text).expect_err("the text has errors");
        for error in &errors.0 {
            assert_eq!(error.file, Path::new("maps.txt"));
        }
        errors
            .0
            .into_iter()
            .map(|error| (error.line, error.column, error.reason))
            .collect()
    }

    /// The one error of `text`, with its reason checked to contain `words`.
    fn only_error(text: &str, words: &str) -> (usize, usize) {
        let errors = errors(text);
        assert_eq!(errors.len(), 1, "{errors:?}");
        let (line, column, reason) = &errors[0];
        assert!(reason.contains(words), "'{reason}' lacks '{words}'");
        (*line, *column)
    }

    /// A file of 3 x 2 maps (header lines 1, 5, 9, ...) with the given headers.
    fn small_maps(headers: &[&str]) -> String {
        headers
            .iter()
            .map(|header| format!("{header}\n<.E\n###\n"))
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn shipped_file_is_the_design_task_set() {
        let tasks = parse(SHIPPED_BLOCKDUDE_MAPS).unwrap();
        assert_eq!(tasks.len(), 36);
        let source_names: Vec<&str> = sources(&tasks).iter().map(|t| t.name.as_str()).collect();
        assert_eq!(source_names, DESIGN_SOURCE_NAMES);
        let pit = target(&tasks).unwrap();
        assert_eq!(pit.name, "pit");
        assert_eq!(pit.map.name(), "pit");
        assert_eq!(
            (pit.map.width(), pit.map.height(), pit.map.exit()),
            (10, 9, (8, 3))
        );
        let start = pit.map.initial_state();
        assert_eq!(
            (start.agent(), start.facing_east(), start.holding()),
            ((4, 4), false, false)
        );
        assert_eq!(start.blocks().collect::<Vec<_>>(), [(1, 4)]);
        assert!(pit.map.is_brick(0, 4) && pit.map.is_brick(4, 0) && !pit.map.is_brick(5, 2));
        let spare = tasks
            .iter()
            .filter(|t| t.role == BlockDudeRole::Unassigned)
            .count();
        assert_eq!(spare, 26);
    }

    #[test]
    fn shipped_maps_render_back_to_their_rows() {
        let lines: Vec<&str> = SHIPPED_BLOCKDUDE_MAPS.lines().collect();
        for task in parse(SHIPPED_BLOCKDUDE_MAPS).unwrap() {
            let rows = lines[task.line..task.line + task.map.height()].join("\n") + "\n";
            assert_eq!(
                task.map.render(task.map.initial_state()),
                rows,
                "{}",
                task.name
            );
        }
    }

    #[test]
    fn load_reads_a_file_and_reports_an_unreadable_one() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/blockdude-maps.txt");
        assert_eq!(
            load_blockdude_file(&path).unwrap(),
            parse(SHIPPED_BLOCKDUDE_MAPS).unwrap()
        );
        let missing = Path::new("/nonexistent/maps.txt");
        let errors = load_blockdude_file(missing).unwrap_err().0;
        assert_eq!(errors.len(), 1);
        assert_eq!(
            (errors[0].file.as_path(), errors[0].line, errors[0].column),
            (missing, 1, 1)
        );
        assert!(errors[0].reason.starts_with("cannot read the file"));
    }

    #[test]
    fn comments_blank_lines_and_line_endings() {
        let text = "# A comment.\n#\n\n[a] width=3 height=3 role=target\n...\n# between rows\n<.E  \n###\n\n#\n\
                    # A one-column map: inside a map a lone '#' is a row.\n[w] width=1 height=3\n<\nE\n#\n";
        let tasks = parse(text).unwrap();
        assert_eq!(tasks.len(), 2);
        assert_eq!((tasks[0].line, tasks[0].role), (4, BlockDudeRole::Target));
        assert_eq!(tasks[0].map.initial_state().agent(), (0, 1));
        assert_eq!(tasks[1].role, BlockDudeRole::Unassigned);
        assert!(tasks[1].map.is_brick(0, 0));
        assert_eq!(tasks[1].map.exit(), (0, 1));
        let windows = parse("[a] width=3 height=2\r\n<.E\r\n###\r\n").unwrap();
        assert_eq!(windows[0].map.exit(), (2, 1));
    }

    #[test]
    fn floating_agents_and_blocks_are_legal() {
        let tasks = parse("[a] width=3 height=3\n<.B\n...\n#.E\n").unwrap();
        let start = tasks[0].map.initial_state();
        assert_eq!(
            (start.agent(), start.blocks().collect::<Vec<_>>()),
            ((0, 2), vec![(2, 2)])
        );
    }

    #[test]
    fn unknown_symbol_at_its_column() {
        let at = only_error(
            "[a] width=4 height=2\n<xE.\n####\n",
            "unknown map symbol 'x'",
        );
        assert_eq!(at, (2, 2));
    }

    #[test]
    fn missing_agent_or_exit_at_the_header() {
        assert_eq!(
            only_error("[a] width=3 height=2\n..E\n###\n", "has no agent"),
            (1, 1)
        );
        assert_eq!(
            only_error("[a] width=3 height=2\n<..\n###\n", "has no exit"),
            (1, 1)
        );
    }

    #[test]
    fn second_agent_or_exit_names_both_positions() {
        let text = "[a] width=4 height=2\n<.>E\n####\n";
        assert_eq!(
            only_error(text, "second agent here; the first is at line 2, column 1"),
            (2, 3)
        );
        let text = "[a] width=4 height=2\n<E.E\n####\n";
        assert_eq!(
            only_error(text, "second exit here; the first is at line 2, column 2"),
            (2, 4)
        );
    }

    #[test]
    fn ragged_rows_at_the_first_cell_that_does_not_fit() {
        let errors = errors("[a] width=4 height=3\n<..E.\n###\n####\n");
        let positions: Vec<(usize, usize)> = errors.iter().map(|e| (e.0, e.1)).collect();
        assert_eq!(positions, [(2, 5), (3, 4)]);
        assert!(errors[0]
            .2
            .contains("has 5 cells but the header says width=4"));
        assert!(errors[1].2.contains("has 3 cells"));
    }

    #[test]
    fn row_count_differing_from_height() {
        let text = "[a] width=3 height=3\n<.E\n###\n";
        assert_eq!(
            only_error(text, "has 2 rows but its header says height=3"),
            (1, 13)
        );
        let text = "[a] width=3 height=1\n<.E\n###\n";
        assert_eq!(
            only_error(text, "has 2 rows but its header says height=1"),
            (3, 1)
        );
    }

    #[test]
    fn malformed_headers() {
        let map = "\n<.E\n###\n";
        let cases: [(&str, &str, usize); 12] = [
            ("[a width=3 height=2", "needs ']'", 20),
            (
                "[] width=3 height=2",
                "name between '[' and ']' is empty",
                2,
            ),
            ("[a b] width=3 height=2", "contains whitespace", 3),
            (
                "[a] width=3 height=2 colour=red",
                "unknown header field 'colour'",
                22,
            ),
            ("[a] width=3 height=2 big", "unexpected 'big'", 22),
            (
                "[a] width=x height=2",
                "width must be a whole number from 1 to 255, not 'x'",
                11,
            ),
            ("[a] width=3 height=0", "height must be a whole number", 20),
            ("[a] width=3", "the header has no height=HEIGHT", 12),
            (
                "[a] role=source width=3 height=2",
                "role=source needs its number",
                5,
            ),
            (
                "[a] role=source x width=3 height=2",
                "source number must be a whole number",
                17,
            ),
            ("[a] role=boss width=3 height=2", "unknown role 'boss'", 10),
            (
                "[a] width=3 width=3 height=2",
                "width field is given twice (first at column 5)",
                13,
            ),
        ];
        for (header, words, column) in cases {
            assert_eq!(
                only_error(&format!("{header}{map}"), words),
                (1, column),
                "{header}"
            );
        }
    }

    #[test]
    fn duplicate_names() {
        let text = small_maps(&["[a] width=3 height=2", "[a] width=3 height=2"]);
        assert_eq!(
            only_error(&text, "'a' is already used by the map at line 1"),
            (5, 2)
        );
    }

    #[test]
    fn source_numbers_are_zero_to_n_minus_one_once_each() {
        let text = small_maps(&[
            "[b] role=source 1 width=3 height=2",
            "[a] role=source 0 width=3 height=2",
        ]);
        let tasks = parse(&text).unwrap();
        let names: Vec<&str> = sources(&tasks).iter().map(|t| t.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);

        let text = small_maps(&[
            "[a] role=source 0 width=3 height=2",
            "[b] role=source 0 width=3 height=2",
        ]);
        let found = errors(&text);
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!((found[0].0, found[0].1), (5, 5));
        assert!(found[0]
            .2
            .contains("source number 0 is already used by the map at line 1"));
        assert_eq!((found[1].0, found[1].1), (5, 5));
        assert!(found[1].2.contains("no map is source 1"));

        let text = small_maps(&[
            "[a] role=source 0 width=3 height=2",
            "[b] role=source 2 width=3 height=2",
        ]);
        let reasons: Vec<String> = errors(&text).into_iter().map(|e| e.2).collect();
        assert_eq!(reasons.len(), 2);
        assert!(reasons[0].contains("source number 2 is out of range: the file has 2 sources"));
        assert!(reasons[1].contains("no map is source 1"));
    }

    #[test]
    fn at_most_one_target() {
        let text = small_maps(&[
            "[a] role=target width=3 height=2",
            "[b] width=3 height=2",
            "[c] width=3 height=2 role=target",
        ]);
        assert_eq!(only_error(&text, "second target: 'a' at line 1"), (9, 22));
    }

    #[test]
    fn text_outside_a_map() {
        let text = "# comment\n#\n<.E\n";
        assert_eq!(only_error(text, "text outside a map"), (3, 1));
        // A blank line inside a map ends it: the rest is outside.
        let text = "[a] width=3 height=2\n<.E\n\n###\n";
        let positions: Vec<(usize, usize)> = errors(text).iter().map(|e| (e.0, e.1)).collect();
        assert_eq!(positions, [(1, 13), (4, 1)]);
    }

    #[test]
    fn every_error_is_reported_in_file_order() {
        let text = "[a] width=3 height=2\n<.>\n#x#\n\n[b] width=3 hieght=2\n<.E\n###\n\n\
                    [a] width=3 height=2\n<.E\n###\n";
        let found = errors(text);
        let positions: Vec<(usize, usize)> = found.iter().map(|e| (e.0, e.1)).collect();
        // a: second agent, unknown symbol, no exit; b: unknown field, no height; second a: name.
        assert_eq!(
            positions,
            [(1, 1), (2, 3), (3, 2), (5, 13), (5, 21), (9, 2)],
            "{found:?}"
        );
    }

    mod fuzz {
        //! Property tests: random and mutated map files never make the parser panic; it returns
        //! maps that keep the format's rules, or errors located inside the text.

        use super::*;
        use crate::tasks::fuzzing::{assert_located_in, fuzz_config, mutated, random_file};
        use proptest::prelude::*;

        /// Checks one parse of `text`: a located error report, or maps that obey the format.
        fn check(text: &str) {
            let file = Path::new("fuzz.txt");
            match parse_blockdude_file(text, file) {
                Err(errors) => assert_located_in(&errors, text, file),
                Ok(tasks) => {
                    let mut names: Vec<&str> =
                        tasks.iter().map(|task| task.name.as_str()).collect();
                    names.sort_unstable();
                    names.dedup();
                    assert_eq!(names.len(), tasks.len(), "names are unique");
                    let mut numbers: Vec<usize> = tasks
                        .iter()
                        .filter_map(|task| match task.role {
                            BlockDudeRole::Source(number) => Some(number),
                            _ => None,
                        })
                        .collect();
                    numbers.sort_unstable();
                    assert!(numbers.iter().copied().eq(0..numbers.len()), "{numbers:?}");
                    let targets = tasks.iter().filter(|t| t.role == BlockDudeRole::Target);
                    assert!(targets.count() <= 1);
                    for task in &tasks {
                        let map = &task.map;
                        assert!(!task.name.is_empty() && !task.name.contains(char::is_whitespace));
                        assert_eq!(map.name(), task.name);
                        assert!((1..=MAX_MAP_SIDE).contains(&map.width()));
                        assert!((1..=MAX_MAP_SIDE).contains(&map.height()));
                        assert_eq!(map.check_state(map.initial_state()), Ok(()));
                        let rendered = map.render(map.initial_state());
                        assert_eq!(rendered.lines().count(), map.height());
                        assert!(rendered
                            .lines()
                            .all(|row| row.chars().count() == map.width()));
                    }
                }
            }
        }

        /// One line of a would-be map file: headers, rows, comments, blanks and noise.
        fn line() -> impl Strategy<Value = String> {
            let name = prop_oneof![
                Just("a".to_string()),
                Just("b".to_string()),
                "[a-z_0-9]{0,4}",
                Just("x y".to_string()),
            ];
            let side = prop_oneof![1usize..6, Just(0), Just(255), Just(256), Just(usize::MAX)]
                .prop_map(|side| side.to_string());
            let field = prop_oneof![
                side.clone().prop_map(|w| format!("width={w}")),
                side.prop_map(|h| format!("height={h}")),
                (0usize..4).prop_map(|n| format!("role=source {n}")),
                Just("role=target".to_string()),
                Just("role=source".to_string()),
                Just("role=boss".to_string()),
                Just("colour=red".to_string()),
                Just("width=".to_string()),
                "[a-z=0-9]{1,6}",
            ];
            let header = (name, prop::collection::vec(field, 0..5), any::<bool>()).prop_map(
                |(name, fields, closed)| {
                    let close = if closed { "]" } else { "" };
                    format!("[{name}{close} {}", fields.join(" "))
                },
            );
            prop_oneof![
                4 => header,
                8 => "[.#BE<>]{0,6}",
                1 => "[.#BEX<>é]{0,6}",
                1 => Just(String::new()),
                1 => Just("#".to_string()),
                1 => "# [ -~]{0,8}",
                1 => "#\t[ -~]{0,8}",
                1 => "#[ -~]{0,8}",
                1 => "[ \t]{1,3}",
                1 => any::<String>(),
            ]
        }

        /// A valid map file of up to three maps, each `width` × `height` with one agent and one
        /// exit at different cells and random bricks, blocks and empty cells elsewhere.
        fn valid_file() -> impl Strategy<Value = String> {
            let sides = (1usize..7, 1usize..5).prop_filter("two cells", |(w, h)| w * h >= 2);
            let map = sides.prop_flat_map(|(width, height)| {
                let cells = width * height;
                (
                    Just((width, height)),
                    prop::collection::vec(prop::sample::select(vec!['.', '#', 'B']), cells),
                    0..cells,
                    0..cells,
                    any::<bool>(),
                )
                    .prop_filter("agent and exit differ", |(_, _, agent, exit, _)| {
                        agent != exit
                    })
            });
            prop::collection::vec(map, 1..4).prop_map(|maps| {
                let mut text = String::new();
                for (index, ((width, height), mut symbols, agent, exit, east)) in
                    maps.into_iter().enumerate()
                {
                    symbols[agent] = if east { '>' } else { '<' };
                    symbols[exit] = 'E';
                    let role = if index == 0 { "role=target" } else { "" };
                    text.push_str(&format!(
                        "[m{index}] width={width} height={height} {role}\n"
                    ));
                    for row in symbols.chunks(width) {
                        text.extend(row);
                        text.push('\n');
                    }
                    text.push('\n');
                }
                text
            })
        }

        proptest! {
            #![proptest_config(fuzz_config(256))]

            #[test]
            fn random_lines_give_maps_or_located_errors(text in random_file(line(), 0..24)) {
                check(&text);
            }

            #[test]
            fn valid_files_parse_and_render_back(text in valid_file()) {
                let tasks = parse_blockdude_file(&text, Path::new("fuzz.txt"));
                let tasks = tasks.unwrap_or_else(|errors| panic!("{errors}\n{text}"));
                let rendered: String = tasks
                    .iter()
                    .map(|task| {
                        let map = &task.map;
                        let role = if task.role == BlockDudeRole::Target { "role=target" } else { "" };
                        format!(
                            "[{}] width={} height={} {role}\n{}\n",
                            task.name,
                            map.width(),
                            map.height(),
                            map.render(map.initial_state())
                        )
                    })
                    .collect();
                prop_assert_eq!(rendered, text);
            }

            #[test]
            fn mutated_valid_files_give_maps_or_located_errors(
                text in valid_file(),
                position in any::<prop::sample::Index>(),
                replacement in prop::sample::select(vec!["", "X", "#", "\n", " ", "]", "B", "<", "9", "é"]),
            ) {
                check(&mutated(&text, position, replacement));
            }
        }
    }
}
