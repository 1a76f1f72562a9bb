//! Why an experiment failed.

use std::path::PathBuf;

use cursus_common::agent::codec::PolicyCodecError;
use cursus_common::curriculum::Curriculum;
use cursus_common::evaluation::EvaluationError;

use super::test_store::TestStoreError;
use cursus_cache::CacheError;
use cursus_coordinator::driver::DriverError;

/// An experiment failure.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The policy cache failed.
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// Evaluating the tree or replaying a generator failed.
    #[error(transparent)]
    Driver(#[from] DriverError),
    /// A node evaluated by the full-tree pass is not in the cache any more.
    #[error("seed {seed}: node {node} is not in the policy cache after the tree was evaluated")]
    NodeMissing {
        /// The run seed.
        seed: u64,
        /// The node.
        node: Curriculum,
    },
    /// A cached child policy cannot be decoded.
    #[error("seed {seed}: the cached policy of node {node} cannot be decoded: {source}")]
    PolicyDecode {
        /// The run seed.
        seed: u64,
        /// The node.
        node: Curriculum,
        /// The codec's reason.
        source: PolicyCodecError,
    },
    /// The test phase of a node failed.
    #[error("seed {seed}: the test phase of node {node} failed: {source}")]
    TestPhase {
        /// The run seed.
        seed: u64,
        /// The node.
        node: Curriculum,
        /// Why.
        source: EvaluationError,
    },
    /// A selection rule's verification failed (`--rules`).
    #[error("seed {seed}: the verification of rule {rule} failed: {source}")]
    Rule {
        /// The run seed.
        seed: u64,
        /// The rule.
        rule: &'static str,
        /// Why.
        source: cursus_coordinator::verification::VerificationError,
    },
    /// A re-test or re-scoring of the verified test scores failed.
    #[error("seed {seed}: verifying node {node} failed: {source}")]
    Verification {
        /// The run seed.
        seed: u64,
        /// The node.
        node: Curriculum,
        /// Why.
        source: EvaluationError,
    },
    /// The test-phase store failed.
    #[error("seed {seed}: {source}")]
    TestStore {
        /// The run seed.
        seed: u64,
        /// The store's reason.
        source: TestStoreError,
    },
    /// The test-phase store could not be opened.
    #[error(transparent)]
    TestStoreOpen(TestStoreError),
    /// A test-phase thread panicked.
    #[error("seed {seed}: a test-phase thread panicked")]
    TestThreadPanicked {
        /// The run seed.
        seed: u64,
    },
    /// A replayed generator trained a node although the whole tree was in the cache.
    #[error(
        "seed {seed}: {generator} trained {trained} nodes while replaying against a full cache"
    )]
    ReplayTrained {
        /// The run seed.
        seed: u64,
        /// The generator.
        generator: String,
        /// How many nodes it trained.
        trained: usize,
    },
    /// A figure could not be drawn.
    #[error("cannot draw figure {figure}: {source}")]
    Figure {
        /// The dissertation's figure number.
        figure: &'static str,
        /// The plotting library's reason.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Output {
        /// The file or directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}
