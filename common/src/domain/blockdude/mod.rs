//! Block Dude (design.md §9.1): the environment with BURLAP 3 dynamics, its map files, and its
//! learner, gradient-descent SARSA(λ) over tile-coded features.
//!
//! - [`env`](mod@env): the environment and its maps.
//! - [`task_file`]: the map-file format (`tasks/blockdude-maps.txt`) and its parser.
//! - [`tile_coding`], [`tile_weights`](mod@tile_weights), [`sarsa_lambda`]: the learner and its policy.
//! - [`learner`]: the learner as design.md §3's protocol sees it.
//!
//! A task set is nine source maps and one target map, which is both the target training and the
//! target test set ([`SourcesAndTarget`]); each map is one configuration.

pub mod env;
pub mod learner;
pub mod sarsa_lambda;
pub mod task_file;
pub mod tile_coding;
pub mod tile_weights;

use std::sync::Arc;

pub use sarsa_lambda::SarsaLambda;
pub use tile_coding::TileCoding;
pub use tile_weights::TileWeights;

use self::env::{BlockDude, BlockDudeMap, DEFAULT_MAX_STEPS};
use self::learner::{BlockDudeLearner, BlockDudeTask};
use self::task_file::{opens_as_blockdude_file, parse_blockdude_file, BlockDudeRole};
use self::tile_coding::{is_feature_tile, MAX_FEATURE_COORDINATE};
use super::policy_check::ChildPolicyError;
use super::sources_and_target::{OneConfiguration, SourcesAndTarget};
use super::{Domain, DomainFacts, ParsedTasks, TaskFile};
use crate::agent::codec::{Policy, PolicyKind};
use crate::agent::sarsa_lambda_config::SarsaLambdaConfig;
use crate::convergence::ConvergenceRule;
use crate::env::Environment;
use crate::evaluation::Learner;
use crate::settings::{AgentSettings, ConvergenceSettings, EvaluationSettings};
use crate::task_set_error::TaskSetError;
use crate::tasks::checked_task::CheckedTask;
use crate::tasks::error::TaskFileErrors;
use crate::tasks::file_budget::FileBudget;

/// The Block Dude domain.
#[derive(Debug, Clone, Copy)]
pub struct BlockDudeDomain;

/// A Block Dude task set: source maps in index order and the target map.
pub type BlockDudeTasks = SourcesAndTarget<Arc<BlockDudeMap>>;

impl Domain for BlockDudeDomain {
    fn facts(&self) -> DomainFacts {
        DomainFacts {
            name: "blockdude",
            action_count: env::ACTION_COUNT,
            default_budget: 2_000_000,
            default_settings: EvaluationSettings {
                target_episodes: 400,
                test_episodes: 1400,
                episode_step_cap: DEFAULT_MAX_STEPS,
                convergence: ConvergenceSettings::from(ConvergenceRule::block_dude()),
                agent: AgentSettings::SarsaLambda(SarsaLambdaConfig::default()),
                score_seeds: 1,
            },
            shipped_tasks: task_file::SHIPPED_BLOCKDUDE_MAPS,
            task_file_opening: "a map header `[name] width=W height=H` at column 1",
            recognises: opens_as_blockdude_file,
        }
    }

    fn parse_tasks(&self, file: TaskFile<'_>) -> Result<ParsedTasks, TaskSetError> {
        let origin = || file.path.display().to_string();
        let maps = parse_blockdude_file(file.text, file.path)?;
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
            return Err(TaskSetError::NoSources { origin: origin() });
        }
        let target = target.ok_or_else(|| TaskSetError::NoTarget { origin: origin() })?;
        let sources = sources.into_iter().map(|(_, map)| map).collect();
        Ok(BlockDudeTasks { sources, target }.into_parsed())
    }

    fn check_tasks(
        &self,
        file: TaskFile<'_>,
        budget: &FileBudget,
    ) -> Result<Vec<CheckedTask>, TaskFileErrors> {
        Ok(parse_blockdude_file(file.text, file.path)?
            .into_iter()
            .map(|task| {
                let map = Arc::new(task.map);
                let mut env = BlockDude::new(map.clone(), DEFAULT_MAX_STEPS);
                CheckedTask {
                    name: map.name().to_string(),
                    role: match task.role {
                        BlockDudeRole::Source(index) => format!("source {index}"),
                        BlockDudeRole::Target => "target".into(),
                        BlockDudeRole::Unassigned => "spare".into(),
                    },
                    size: format!("{}x{}", map.width(), map.height()),
                    solution: Some(budget.solve(&mut env, 0)),
                }
            })
            .collect())
    }
}

/// A map is one configuration.
impl OneConfiguration for Arc<BlockDudeMap> {
    type Learner = BlockDudeLearner;

    fn name(&self) -> &str {
        BlockDudeMap::name(self)
    }

    fn configuration(&self, settings: &EvaluationSettings) -> BlockDudeTask {
        BlockDudeTask {
            map: self.clone(),
            step_cap: settings.episode_step_cap,
        }
    }

    fn fresh_policy() -> Policy {
        BlockDudeLearner::into_policy(TileWeights::new())
    }

    /// Tile weights whose every key is a tile of features in `[0, 1]` (coordinates ≤ 11).
    fn check_policy(_: &BlockDudeTasks, policy: &Policy) -> Result<(), ChildPolicyError> {
        let payload = policy.payload_for("blockdude", PolicyKind::TILE_WEIGHTS)?;
        let weights = TileWeights::from_payload(payload)?;
        let outside = weights.tile_keys().find(|&key| !is_feature_tile(key));
        match outside {
            None => Ok(()),
            Some(key) => Err(ChildPolicyError::Shape {
                domain: "blockdude",
                detail: format!(
                    "tile key {key:#x} has a coordinate above {MAX_FEATURE_COORDINATE}, which no feature in [0, 1] gives"
                ),
            }),
        }
    }

    fn check_environment(&self) -> usize {
        let mut env = BlockDude::new(self.clone(), DEFAULT_MAX_STEPS);
        crate::env::conformance::check(&mut env, 7, 3, DEFAULT_MAX_STEPS);
        env.action_count()
    }
}
