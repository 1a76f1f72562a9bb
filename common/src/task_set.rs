//! The task set of a run: its source tasks (each with one or more configurations), its target
//! training set and its target test set (design.md §1), for any of the three domains, with a digest of
//! its content so that coordinator and workers can check they agree on it (design.md §10).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sha2::{Digest, Sha256};

use crate::curriculum::{Curriculum, TaskIndex};
use crate::env::blockdude::BlockDudeMap;
use crate::settings::DomainKind;
use crate::synthetic::{parse_synthetic_file, SyntheticTaskSet};
use crate::tasks::blockdude_file::{parse_blockdude_file, BlockDudeRole, SHIPPED_BLOCKDUDE_MAPS};
use crate::tasks::error::TaskFileErrors;
use crate::tasks::keycorridor_file::{
    parse_keycorridor_file, KeyCorridorTaskSet, SHIPPED_KEYCORRIDOR_TASKS,
};

/// The synthetic task set shipped as the example of its format.
pub const SHIPPED_SYNTHETIC_TASKS: &str = include_str!("../tasks/synthetic-example.txt");

/// The domain-specific content of a task set.
#[derive(Debug, Clone)]
pub enum DomainTasks {
    /// Block Dude: each source is one map; the single target map is both training and test set.
    BlockDude {
        /// Source maps in index order.
        sources: Vec<Arc<BlockDudeMap>>,
        /// The target map.
        target: Arc<BlockDudeMap>,
    },
    /// KeyCorridor: sizes and fixed layout seeds.
    KeyCorridor(KeyCorridorTaskSet),
    /// Synthetic: formula or table.
    Synthetic(SyntheticTaskSet),
}

/// A parsed, validated task set.
#[derive(Debug, Clone)]
pub struct TaskSet {
    /// Which domain.
    pub kind: DomainKind,
    /// Where it came from: a path, or `shipped:<domain>`.
    pub origin: String,
    /// The file's text, verbatim (a worker that lacks the set is sent this).
    pub content: String,
    /// Hex SHA-256 of the domain name and the content.
    pub digest: String,
    /// Source task names in index order.
    pub source_names: Vec<String>,
    /// The target class's name.
    pub target_name: String,
    /// The domain-specific tasks.
    pub tasks: DomainTasks,
    /// The sources chosen from the file (`None`: all, in file order).
    pub selection: Option<Vec<String>>,
}

/// Why a task set cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum TaskSetError {
    /// The file could not be read.
    #[error("cannot read task file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file has errors (each located).
    #[error("{0}")]
    File(TaskFileErrors),
    /// A Block Dude file with no `role=source` map.
    #[error("{origin}: no map has role=source: a task set needs at least one source task")]
    NoSources {
        /// The file.
        origin: String,
    },
    /// A Block Dude file with no `role=target` map.
    #[error("{origin}: no map has role=target: a task set needs a target task")]
    NoTarget {
        /// The file.
        origin: String,
    },
    /// The worker's copy differs from the coordinator's.
    #[error("task set digest mismatch: expected {expected}, content hashes to {found}")]
    DigestMismatch {
        /// The digest the coordinator announced.
        expected: String,
        /// The digest of the content received.
        found: String,
    },
}

/// Why a selection of sources ([`TaskSet::restricted_to`]) cannot be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SourceSelectionError {
    /// No source has this name.
    #[error("unknown source task `{name}` (the task set has: {known})")]
    Unknown {
        /// The name given.
        name: String,
        /// The task set's source names, comma separated.
        known: String,
    },
    /// The name appears twice in the selection.
    #[error("source task `{0}` is listed twice")]
    ListedTwice(String),
}

impl TaskSet {
    /// The task set shipped with Cursus for `kind` (Block Dude: the 9-source / `pit` set).
    pub fn shipped(kind: DomainKind) -> Self {
        let content = match kind {
            DomainKind::BlockDude => SHIPPED_BLOCKDUDE_MAPS,
            DomainKind::KeyCorridor => SHIPPED_KEYCORRIDOR_TASKS,
            DomainKind::Synthetic => SHIPPED_SYNTHETIC_TASKS,
        };
        let origin = format!("shipped:{}", kind.name());
        Self::parse(kind, &origin, content.to_string())
            .expect("the shipped task sets are valid (tested)")
    }

    /// Reads and parses a task file of domain `kind`.
    pub fn load(kind: DomainKind, path: &Path) -> Result<Self, TaskSetError> {
        let content = std::fs::read_to_string(path).map_err(|source| TaskSetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(kind, &path.display().to_string(), content)
    }

    /// Parses task-file text of domain `kind`; `origin` names it in errors.
    pub fn parse(kind: DomainKind, origin: &str, content: String) -> Result<Self, TaskSetError> {
        let path = Path::new(origin);
        let (source_names, target_name, tasks) = match kind {
            DomainKind::BlockDude => {
                let maps = parse_blockdude_file(&content, path).map_err(TaskSetError::File)?;
                let mut sources: Vec<(usize, Arc<BlockDudeMap>)> = Vec::new();
                let mut target = None;
                for task in maps {
                    match task.role {
                        BlockDudeRole::Source(index) => sources.push((index, Arc::new(task.map))),
                        BlockDudeRole::Target => target = Some(Arc::new(task.map)),
                        BlockDudeRole::Unassigned => {}
                    }
                }
                sources.sort_by_key(|(index, _)| *index);
                if sources.is_empty() {
                    return Err(TaskSetError::NoSources {
                        origin: origin.to_string(),
                    });
                }
                let target = target.ok_or_else(|| TaskSetError::NoTarget {
                    origin: origin.to_string(),
                })?;
                let sources: Vec<Arc<BlockDudeMap>> =
                    sources.into_iter().map(|(_, map)| map).collect();
                let names = sources.iter().map(|map| map.name().to_string()).collect();
                let target_name = target.name().to_string();
                (
                    names,
                    target_name,
                    DomainTasks::BlockDude { sources, target },
                )
            }
            DomainKind::KeyCorridor => {
                let set = parse_keycorridor_file(&content, path).map_err(TaskSetError::File)?;
                let names = set
                    .sources
                    .iter()
                    .map(|source| source.name.clone())
                    .collect();
                let target_name = set.target_name.clone();
                (names, target_name, DomainTasks::KeyCorridor(set))
            }
            DomainKind::Synthetic => {
                let set = parse_synthetic_file(&content, path).map_err(TaskSetError::File)?;
                (
                    set.sources.clone(),
                    "synthetic-target".to_string(),
                    DomainTasks::Synthetic(set),
                )
            }
        };
        let digest = content_digest(kind, &content);
        Ok(TaskSet {
            kind,
            origin: origin.to_string(),
            content,
            digest,
            source_names,
            target_name,
            tasks,
            selection: None,
        })
    }

    /// The task set with only the sources `names`, in that order (their indices become 0..). The
    /// digest covers the selection. Fails on the first name that is unknown or listed twice.
    pub fn restricted_to(&self, names: &[String]) -> Result<TaskSet, SourceSelectionError> {
        let mut indices = Vec::with_capacity(names.len());
        for name in names {
            match self.source_index(name) {
                Some(index) if !indices.contains(&(index as usize)) => indices.push(index as usize),
                Some(_) => return Err(SourceSelectionError::ListedTwice(name.clone())),
                None => {
                    return Err(SourceSelectionError::Unknown {
                        name: name.clone(),
                        known: self.source_names.join(", "),
                    })
                }
            }
        }
        let tasks = match &self.tasks {
            DomainTasks::BlockDude { sources, target } => DomainTasks::BlockDude {
                sources: indices.iter().map(|&i| sources[i].clone()).collect(),
                target: target.clone(),
            },
            DomainTasks::KeyCorridor(set) => {
                let mut set = set.clone();
                set.sources = indices.iter().map(|&i| set.sources[i].clone()).collect();
                DomainTasks::KeyCorridor(set)
            }
            DomainTasks::Synthetic(set) => DomainTasks::Synthetic(set.restricted_to(&indices)),
        };
        let mut digest_input = self.content.clone();
        digest_input.push_str("\0sources:");
        digest_input.push_str(&names.join(","));
        Ok(TaskSet {
            kind: self.kind,
            origin: self.origin.clone(),
            content: self.content.clone(),
            digest: content_digest(self.kind, &digest_input),
            source_names: names.to_vec(),
            target_name: self.target_name.clone(),
            tasks,
            selection: Some(names.to_vec()),
        })
    }

    /// Parses content received from a coordinator and checks it against the announced digest.
    pub fn parse_verified(
        kind: DomainKind,
        origin: &str,
        content: String,
        digest: &str,
    ) -> Result<Self, TaskSetError> {
        let found = content_digest(kind, &content);
        if found != digest {
            return Err(TaskSetError::DigestMismatch {
                expected: digest.to_string(),
                found,
            });
        }
        Self::parse(kind, origin, content)
    }

    /// Number of source tasks.
    pub fn source_count(&self) -> usize {
        self.source_names.len()
    }

    /// The index of the source named `name`.
    pub fn source_index(&self, name: &str) -> Option<TaskIndex> {
        self.source_names
            .iter()
            .position(|n| n == name)
            .map(|i| i as TaskIndex)
    }

    /// How logs name `curriculum`: its task names as a JSON list, `["4","pit_min"]`
    /// ([`crate::curriculum::label`], which the worker uses on the names it receives).
    pub fn label(&self, curriculum: &Curriculum) -> String {
        crate::curriculum::label(&self.names_of(curriculum))
    }

    /// The task names of a curriculum, in training order.
    pub fn names_of(&self, curriculum: &Curriculum) -> Vec<String> {
        curriculum
            .tasks()
            .iter()
            .map(|&task| self.source_names[task as usize].clone())
            .collect()
    }
}

/// Hex SHA-256 over the domain name, a NUL, and the content.
pub fn content_digest(kind: DomainKind, content: &str) -> String {
    let mut hasher = Sha256::new();
    hasher.update(kind.name().as_bytes());
    hasher.update([0u8]);
    hasher.update(content.as_bytes());
    hex(&hasher.finalize())
}

/// Lower-case hex of bytes.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_sets_parse_with_the_designed_sizes() {
        let blockdude = TaskSet::shipped(DomainKind::BlockDude);
        assert_eq!(
            blockdude.source_names,
            [
                "1_L",
                "2_L2",
                "3_min",
                "4",
                "pit_min",
                "reverse_min",
                "step_min",
                "step",
                "useless_bc"
            ]
        );
        assert_eq!(blockdude.target_name, "pit");
        let keycorridor = TaskSet::shipped(DomainKind::KeyCorridor);
        assert_eq!(
            keycorridor.source_names,
            ["S3R1", "S3R2", "S3R3", "S4R1", "S4R2"]
        );
        let DomainTasks::KeyCorridor(set) = &keycorridor.tasks else {
            unreachable!()
        };
        assert!(set
            .sources
            .iter()
            .all(|source| source.layout_seeds.len() == 3));
        assert_eq!(
            (set.target_training_seeds.len(), set.target_test_seeds.len()),
            (5, 15)
        );
        let synthetic = TaskSet::shipped(DomainKind::Synthetic);
        assert!(synthetic.source_count() >= 3);
    }

    #[test]
    fn digest_detects_other_content() {
        let set = TaskSet::shipped(DomainKind::Synthetic);
        let same =
            TaskSet::parse_verified(DomainKind::Synthetic, "x", set.content.clone(), &set.digest)
                .unwrap();
        assert_eq!(same.digest, set.digest);
        let other = format!("{}\n# changed\n", set.content);
        assert!(matches!(
            TaskSet::parse_verified(DomainKind::Synthetic, "x", other, &set.digest),
            Err(TaskSetError::DigestMismatch { .. })
        ));
    }

    #[test]
    fn a_selection_names_an_unknown_or_repeated_source() {
        let set = TaskSet::shipped(DomainKind::Synthetic);
        let first = set.source_names[0].clone();
        assert_eq!(
            set.restricted_to(&[first.clone(), first.clone()])
                .unwrap_err()
                .to_string(),
            format!("source task `{first}` is listed twice")
        );
        let error = set.restricted_to(&["nope".into()]).unwrap_err().to_string();
        assert_eq!(
            error,
            format!(
                "unknown source task `nope` (the task set has: {})",
                set.source_names.join(", ")
            )
        );
    }

    #[test]
    fn block_dude_file_without_roles_is_rejected() {
        let text = "[only]  width=3 height=2\n<.E\n###\n";
        let error =
            TaskSet::parse(DomainKind::BlockDude, "mine.txt", text.to_string()).unwrap_err();
        assert!(
            error.to_string().contains("no map has role=source"),
            "{error}"
        );
    }
}
