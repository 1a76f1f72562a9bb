//! What one run seed of the experiment produced ([`super::seed_runner`] makes it): every node of
//! the tree with its train-phase result, cost and test phase, each replayed generator's anytime
//! trace, the test-phase learning curves the figures need, the phases' wall times and, with
//! `--verify-seeds K`, the seed's verified test scores.

use cursus_common::curriculum::Curriculum;
use cursus_common::node_result::NodeResult;
use cursus_search::{AnytimeTrace, Generator};
use rustc_hash::FxHashMap;

use super::seed_verification::SeedVerification;

/// One node of the tree with its train and test results.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeNode {
    /// The curriculum.
    pub node: Curriculum,
    /// The training-phase result (score, costs).
    pub result: NodeResult,
    /// The cost in the experiment's budget unit.
    pub cost: u64,
    /// The test-phase score; `None` when the domain has no test phase.
    pub test_score: Option<f64>,
    /// Steps of the test phase (0 without one).
    pub test_steps: u64,
    /// The test phase's jumpstart (mean return of its first N episodes, Eq. 3.2).
    pub test_jumpstart: Option<f64>,
}

/// Wall time of each phase of one seed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PhaseSeconds {
    /// Evaluating the tree (≈ 0 when it was cached).
    pub tree: f64,
    /// Replaying every generator.
    pub replay: f64,
    /// The test phase.
    pub test: f64,
}

/// Everything one seed produced.
#[derive(Debug, Clone)]
pub struct SeedRun {
    /// The run seed.
    pub seed: u64,
    /// The cache namespace of the seed's tree.
    pub namespace: String,
    /// Every node, depth by depth, each depth in lexicographic order.
    pub nodes: Vec<TreeNode>,
    /// Nodes trained by this run (0 when the tree was cached).
    pub trained: usize,
    /// Nodes taken from the cache by the full-tree pass.
    pub cache_hits: usize,
    /// Nodes whose test phase was computed by this run (0 on a warm test-phase store, except
    /// learning curves not stored before).
    pub tested: usize,
    /// Nodes whose test phase was read from the test-phase store.
    pub test_hits: usize,
    /// Each replayed generator's anytime trace (unlimited budget).
    pub traces: Vec<(Generator, AnytimeTrace)>,
    /// Test-phase learning curves of the nodes the figures need.
    pub curves: FxHashMap<Curriculum, Vec<f64>>,
    /// Wall times.
    pub seconds: PhaseSeconds,
    /// The verified test scores, with `--verify-seeds K ≥ 1`.
    pub verification: Option<SeedVerification>,
}

impl SeedRun {
    /// The sum of every node's cost: what each generator has spent when its trace ends (checked
    /// not to overflow when the run was made).
    pub fn total_cost(&self) -> u64 {
        self.nodes.iter().map(|node| node.cost).sum()
    }

    /// The node of the given curriculum.
    pub fn node(&self, node: &Curriculum) -> Option<&TreeNode> {
        self.nodes.iter().find(|tree_node| &tree_node.node == node)
    }

    /// The first node (tree order) with the lowest test score, if there is a test phase.
    pub fn worst_test_node(&self) -> Option<&TreeNode> {
        self.nodes
            .iter()
            .filter(|node| node.test_score.is_some())
            .fold(None, |worst: Option<&TreeNode>, node| match worst {
                Some(worst) if worst.test_score <= node.test_score => Some(worst),
                _ => Some(node),
            })
    }
}
