//! Why a task set cannot be used: the error of reading, parsing (each domain's parser returns it,
//! `Domain::parse_tasks`) and checking a task file against the digest a coordinator announced.

use std::path::PathBuf;

use crate::tasks::error::TaskFileErrors;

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
    File(#[from] TaskFileErrors),
    /// The domain's parser rejected a file that opens as another domain's task file.
    #[error(
        "{origin} is a task file of the {found} domain, not of {expected}: name its domain \
         (--domain {found}, or `domain = \"{found}\"` in the configuration file)"
    )]
    OtherDomain {
        /// The file.
        origin: String,
        /// The domain the file was parsed for.
        expected: &'static str,
        /// The domain whose format the file opens with.
        found: &'static str,
    },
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
