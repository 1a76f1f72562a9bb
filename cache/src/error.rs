//! [`CacheError`]: how a policy store fails (opening, reading, writing or flushing it).

use std::path::PathBuf;

/// A cache failure.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// Another process (or a handle not yet released) holds the cache.
    #[error("the policy cache at {path} is in use by another process (waited {waited_seconds} s): stop it, wait longer (--cache-wait), or use another --cache-dir")]
    InUse {
        /// The directory.
        path: PathBuf,
        /// How long it was retried.
        waited_seconds: f64,
    },
    /// The directory (or a parent of it) could not be created: a file stands in its way, or a
    /// parent is not writable. Not a damaged cache: nothing is moved aside.
    #[error("cannot create the policy cache directory {path}: {source}; give a --cache-dir that can be created")]
    Create {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// sled could not open the directory.
    #[error("cannot open the policy cache at {path}: {source}")]
    Open {
        /// The directory.
        path: PathBuf,
        /// sled's error.
        source: sled::Error,
    },
    /// A read, write or flush failed.
    #[error("policy cache {operation} failed: {source}")]
    Store {
        /// What was being done.
        operation: &'static str,
        /// sled's error.
        source: sled::Error,
    },
    /// sled panicked during a write, flush or scan.
    #[error("policy cache {operation} failed: the store panicked: {message}")]
    Panicked {
        /// What was being done.
        operation: &'static str,
        /// The panic's message.
        message: String,
    },
    /// A damaged cache could not be moved out of the way.
    #[error("the policy cache at {path} is damaged ({found}), and moving it to {aside} failed: {source}; delete or move it by hand")]
    SetAside {
        /// The directory.
        path: PathBuf,
        /// What was wrong with it.
        found: String,
        /// Where it was to go.
        aside: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A fresh cache, opened where a damaged one was set aside, failed too.
    #[error("the policy cache at {path} was damaged and set aside, but a fresh cache there fails too: {found}")]
    FreshCacheFailed {
        /// The directory.
        path: PathBuf,
        /// What the fresh cache reported.
        found: String,
    },
}
