//! The task set of a run: its source tasks (each with one or more configurations), its target
//! training set and its target test set (design.md §1), for any registered domain, with a digest of
//! its content so that coordinator and workers can check they agree on it (design.md §10).

use std::path::Path;
use std::sync::Arc;

use sha2::{Digest, Sha256};

use crate::curriculum::{Curriculum, TaskIndex};
use crate::domain::{ServedDomain, TaskFile, Tasks};
use crate::registry::DomainKind;
use crate::task_set_error::TaskSetError;
use crate::tasks::check::detect;
use crate::tasks::error::without_bom;

/// A parsed, validated task set.
#[derive(Debug, Clone)]
pub struct TaskSet {
    /// Which domain.
    pub kind: DomainKind,
    /// Where it came from: a path, or `shipped:<domain>`.
    pub origin: String,
    /// The file's text, verbatim (a worker that lacks the set is sent this).
    pub content: String,
    /// Hex SHA-256 of the served domain's name ([`TaskSet::served_domain`]) and the content.
    pub digest: String,
    /// Source task names in index order.
    pub source_names: Vec<String>,
    /// The target class's name.
    pub target_name: String,
    /// The domain's own tasks (what evaluation runs on).
    pub tasks: Arc<dyn Tasks>,
    /// The sources chosen from the file (`None`: all, in file order).
    pub selection: Option<Vec<String>>,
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
        let content = kind.domain().shipped_tasks();
        let origin = format!("shipped:{}", kind.name());
        Self::parse(kind, &origin, content.to_string())
            .expect("the shipped task sets are valid (tested)")
    }

    /// Reads and parses a task file of domain `kind` (a leading byte-order mark dropped).
    pub fn load(kind: DomainKind, path: &Path) -> Result<Self, TaskSetError> {
        let content = std::fs::read_to_string(path)
            .map(without_bom)
            .map_err(|source| TaskSetError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        Self::parse(kind, &path.display().to_string(), content)
    }

    /// Parses task-file text of domain `kind`; `origin` names it in errors. If the domain's parser
    /// rejects it and the file opens as another domain's format, the error says so
    /// ([`TaskSetError::OtherDomain`]) instead of listing what that parser made of it.
    pub fn parse(kind: DomainKind, origin: &str, content: String) -> Result<Self, TaskSetError> {
        let parsed = kind
            .domain()
            .parse_tasks(TaskFile {
                text: &content,
                path: Path::new(origin),
            })
            .map_err(|error| match detect(&content) {
                Some(found) if found != kind => TaskSetError::OtherDomain {
                    origin: origin.to_string(),
                    expected: kind.name(),
                    found: found.name(),
                },
                _ => error,
            })?;
        let digest = content_digest(&served_domain(kind, parsed.tasks.as_ref()).name, &content);
        Ok(TaskSet {
            kind,
            origin: origin.to_string(),
            content,
            digest,
            source_names: parsed.source_names,
            target_name: parsed.target_name,
            tasks: parsed.tasks,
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
        let tasks = self.tasks.restricted_to(&indices);
        let mut digest_input = self.content.clone();
        digest_input.push_str("\0sources:");
        digest_input.push_str(&names.join(","));
        Ok(TaskSet {
            kind: self.kind,
            origin: self.origin.clone(),
            content: self.content.clone(),
            digest: content_digest(&self.served_domain().name, &digest_input),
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
        let task_set = Self::parse(kind, origin, content)?;
        let found = task_set.wire_digest();
        if found != digest {
            return Err(TaskSetError::DigestMismatch {
                expected: digest.to_string(),
                found,
            });
        }
        Ok(task_set)
    }

    /// The domain workers must declare to be given this set's jobs: the registered domain at its
    /// version, or the one an external task file names.
    pub fn served_domain(&self) -> ServedDomain {
        served_domain(self.kind, self.tasks.as_ref())
    }

    /// The digest of the file content alone, without the selection: what the wire's task-set
    /// reference carries (design.md §10; the selection travels beside it).
    pub fn wire_digest(&self) -> String {
        content_digest(&self.served_domain().name, &self.content)
    }

    /// The domain's own tasks as their concrete type `T`, for a domain's own code (the lab's
    /// domain-specific measurements); `None` if they are another domain's.
    pub fn tasks_as<T: 'static>(&self) -> Option<&T> {
        // Through the `dyn Tasks` (not the `Arc`, which is `Any` itself).
        self.tasks.as_ref().as_any().downcast_ref::<T>()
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

/// What `tasks` of domain `kind` are served as.
fn served_domain(kind: DomainKind, tasks: &dyn Tasks) -> ServedDomain {
    tasks.served_domain().unwrap_or_else(|| ServedDomain {
        name: kind.name().to_string(),
        version: kind.domain().version(),
    })
}

/// Hex SHA-256 over the served domain's name, a NUL, and the content.
pub fn content_digest(domain: &str, content: &str) -> String {
    let mut hasher = Sha256::new();
    hasher.update(domain.as_bytes());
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
    use crate::domain::blockdude::task_file::DESIGN_SOURCE_NAMES;
    use crate::domain::keycorridor::task_file::KeyCorridorTaskSet;

    #[test]
    fn a_file_saved_with_a_byte_order_mark_reads_as_without_it_in_run_and_check() {
        use crate::tasks::check::check_file;
        use crate::tasks::file_budget::FileBudget;
        use crate::tasks::solver::SolverLimits;
        let dir = tempfile::tempdir().unwrap();
        // One state per solver search: the check is about reading the file, not solving it.
        let limits = SolverLimits {
            max_states: 1,
            max_memory: usize::MAX,
        };
        for &kind in DomainKind::ALL {
            let budget = FileBudget::new(limits, FileBudget::DEFAULT_MAX_FILE_STATES);
            let plain = TaskSet::shipped(kind);
            let path = dir.path().join(format!("{}.txt", kind.name()));
            std::fs::write(&path, format!("\u{feff}{}", plain.content)).unwrap();
            // `cursus run` and the coordinator: the same set, digest included.
            let loaded = TaskSet::load(kind, &path).unwrap();
            assert_eq!(
                (&loaded.content, &loaded.digest, &loaded.source_names),
                (&plain.content, &plain.digest, &plain.source_names),
                "{}",
                kind.name()
            );
            // `cursus tasks check`: the same format detected, no error.
            let (checked, _) = check_file(&path, &budget).unwrap();
            assert_eq!(checked, kind, "{}", kind.name());
        }
    }

    #[test]
    fn shipped_sets_parse_with_the_designed_sizes() {
        let blockdude = TaskSet::shipped(DomainKind::BlockDude);
        assert_eq!(blockdude.source_names, DESIGN_SOURCE_NAMES);
        assert_eq!(blockdude.target_name, "pit");
        let keycorridor = TaskSet::shipped(DomainKind::KeyCorridor);
        assert_eq!(
            keycorridor.source_names,
            ["S3R1", "S3R2", "S3R3", "S4R1", "S4R2"]
        );
        let set: &KeyCorridorTaskSet = keycorridor.tasks_as().expect("a KeyCorridor task set");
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
    fn another_domains_task_file_is_named_as_such_for_every_pair_of_domains() {
        for &kind in DomainKind::ALL {
            for &other in DomainKind::ALL.iter().filter(|&&other| other != kind) {
                let text = other.domain().shipped_tasks().to_string();
                let error = TaskSet::parse(kind, "x.txt", text).unwrap_err();
                assert!(
                    matches!(
                        &error,
                        TaskSetError::OtherDomain { origin, expected, found }
                            if origin == "x.txt" && *expected == kind.name() && *found == other.name()
                    ),
                    "{} file parsed as {}: {error}",
                    other.name(),
                    kind.name()
                );
            }
        }
        let error = TaskSet::parse(DomainKind::BlockDude, "x.txt", "chain-target t 5\n".into());
        assert_eq!(
            error.unwrap_err().to_string(),
            "x.txt is a task file of the chain domain, not of blockdude: name its domain \
             (--domain chain, or `domain = \"chain\"` in the configuration file)"
        );
    }

    #[test]
    fn a_broken_file_of_no_known_format_keeps_the_domains_own_errors() {
        let error = TaskSet::parse(DomainKind::Chain, "x.txt", "chain-sorce c 3\n".into());
        assert!(matches!(error, Err(TaskSetError::File(_))), "{error:?}");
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
