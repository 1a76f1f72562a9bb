//! Why an experiment failed.

use std::path::PathBuf;

use cursus_common::curriculum::Curriculum;

use super::test_store::TestStoreError;
use cursus_cache::CacheError;
use cursus_coordinator::driver::DriverError;
use cursus_coordinator::evaluator::EvaluatorError;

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
    /// The test phase of a node failed (the evaluator's error names the node).
    #[error("seed {seed}: the test phase failed: {source}")]
    TestPhase {
        /// The run seed.
        seed: u64,
        /// Why.
        source: EvaluatorError,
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
    /// A re-test or re-scoring of the verified test scores failed (the evaluator's error names
    /// the node).
    #[error("seed {seed}: verifying the candidates failed: {source}")]
    Verification {
        /// The run seed.
        seed: u64,
        /// Why.
        source: EvaluatorError,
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
