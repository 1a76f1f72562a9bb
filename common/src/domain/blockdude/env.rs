//! Block Dude with BURLAP 3 dynamics (design.md §9.1).
//!
//! The world is a grid `map[x][y]` with y pointing up: bricks (fixed), movable blocks, one exit and
//! the agent, which faces west or east and may hold one block (carried on the cell above it).
//!
//! - **Actions** ([`ACTION_NAMES`], index = position): west, east, up, pickup, putdown. BURLAP 3
//!   swaps the code behind the names pickup and putdown; we wire them as named (a relabelling).
//! - **Dynamics**, with `height(x, maxY)` = the highest occupied (brick or block) cell of column x at
//!   or below maxY, 0 if none:
//!   - west/east: set the facing (always, even when blocked); nx = x ± 1, outside the map → no-op;
//!     h = height(nx, y); h ≥ y → blocked; else the agent goes to (nx, h + 1), falling any distance,
//!     and a held block to (nx, h + 2) *without a room check* (BURLAP quirk, kept: the held block
//!     may end up inside a brick or on another block; cells count their blocks for that reason).
//!   - up: nx = x + facing, ny = y + 1; needs height(nx, holding ? ny + 1 : ny) == y exactly; then
//!     the agent goes to (nx, ny) and a held block to (nx, ny + 1).
//!   - pickup: not holding, a block at (nx, y) with nothing on (nx, y + 1) → the block goes to
//!     (x, y + 1) (again without a room check) and the agent holds it.
//!   - putdown: holding; h = height(nx, y + 1); h > y → blocked; else the block drops to (nx, h + 1).
//!   - Wherever BURLAP would index outside the map (and throw), the action is a no-op.
//! - **Observation** ([`Features`]): 8 values in [0, 1], see [`FEATURE_NAMES`] and
//!   [`BlockDude::features`].
//! - **Reward**: −1 per step; the step that reaches the exit gets +50 instead (not −1 + 50 = 49).
//!   The dissertation (§6.1): "a reward of 50 for reaching the exit state and a reward of −1 for
//!   every other action taken", which is also what BURLAP's goal-based reward function returns.
//! - **Termination**: `terminated` when the agent stands on the exit; `truncated` when the episode
//!   reaches `max_steps` steps without that (default [`DEFAULT_MAX_STEPS`] = 100, Foglino et al.).
//!   Block Dude is deterministic: the seed of `reset` is not used.

use crate::env::{Environment, Step};
use std::sync::Arc;

/// The action names; an action's index is its position.
pub const ACTION_NAMES: [&str; 5] = ["west", "east", "up", "pickup", "putdown"];
/// Number of actions: the length of every row of the learner's table.
pub const ACTION_COUNT: usize = ACTION_NAMES.len();
/// Action index of `west`.
pub const WEST: usize = 0;
/// Action index of `east`.
pub const EAST: usize = 1;
/// Action index of `up`.
pub const UP: usize = 2;
/// Action index of `pickup`.
pub const PICKUP: usize = 3;
/// Action index of `putdown`.
pub const PUTDOWN: usize = 4;

/// Number of features in an observation.
pub const FEATURE_COUNT: usize = 8;
/// The observation: the features of design.md §9.1, each in [0, 1], in [`FEATURE_NAMES`] order.
pub type Features = [f32; FEATURE_COUNT];
/// What each feature measures, in observation order.
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] = [
    "facing east",
    "holding a block",
    "next to and facing a wall",
    "next to and facing a block",
    "can climb a block",
    "can climb a wall",
    "agent to exit distance",
    "mean block to exit distance",
];

/// The step cap of an episode unless configured otherwise (Foglino et al.'s code).
pub const DEFAULT_MAX_STEPS: usize = 100;
/// Reward of a step that does not reach the exit.
pub const STEP_REWARD: f64 = -1.0;
/// Reward of the step that reaches the exit (replacing [`STEP_REWARD`]).
pub const EXIT_REWARD: f64 = 50.0;
/// The largest width or height of a map (coordinates are stored in a byte).
pub const MAX_MAP_SIDE: usize = 255;

/// Marks a brick in an occupancy cell; the low bits count the blocks in the cell.
const BRICK: u32 = 1 << 31;
const BLOCK_COUNT_MASK: u32 = BRICK - 1;

/// A full Block Dude state: the agent and the blocks (the bricks and the exit belong to the map).
/// Blocks are kept sorted by (x, y), so equal worlds are equal states.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct BlockDudeState {
    agent_x: u8,
    agent_y: u8,
    facing_east: bool,
    holding: bool,
    blocks: Vec<(u8, u8)>,
}

impl crate::tasks::solver::HeapSize for BlockDudeState {
    /// The block list: two bytes per block.
    fn heap_bytes(&self) -> usize {
        2 * self.blocks().len()
    }
}

impl BlockDudeState {
    /// A state; `blocks` may be in any order (it is sorted). A held block is the one at
    /// (agent x, agent y + 1). Panics if a coordinate exceeds [`MAX_MAP_SIDE`].
    pub fn new(
        agent: (usize, usize),
        facing_east: bool,
        holding: bool,
        blocks: Vec<(usize, usize)>,
    ) -> Self {
        let byte = |value: usize| u8::try_from(value).expect("coordinate above MAX_MAP_SIDE");
        let mut blocks: Vec<(u8, u8)> = blocks
            .into_iter()
            .map(|(x, y)| (byte(x), byte(y)))
            .collect();
        blocks.sort_unstable();
        Self {
            agent_x: byte(agent.0),
            agent_y: byte(agent.1),
            facing_east,
            holding,
            blocks,
        }
    }

    /// The agent's (x, y).
    pub fn agent(&self) -> (usize, usize) {
        (usize::from(self.agent_x), usize::from(self.agent_y))
    }

    /// True if the agent faces east (x + 1), false if west.
    pub fn facing_east(&self) -> bool {
        self.facing_east
    }

    /// True if the agent holds a block (the one on the cell above it).
    pub fn holding(&self) -> bool {
        self.holding
    }

    /// The blocks' (x, y), sorted; a position appears twice if two blocks share it (BURLAP quirk).
    pub fn blocks(&self) -> impl ExactSizeIterator<Item = (usize, usize)> + '_ {
        self.blocks
            .iter()
            .map(|&(x, y)| (usize::from(x), usize::from(y)))
    }
}

/// Why a map or a state does not fit together.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BlockDudeMapError {
    /// Width or height is 0 or above [`MAX_MAP_SIDE`].
    #[error("a map is 1 to {MAX_MAP_SIDE} cells wide and high, not {width} x {height}")]
    Size { width: usize, height: usize },
    /// The brick layout does not have width × height cells.
    #[error("the brick layout has {actual} cells instead of width x height = {expected}")]
    BrickLayout { expected: usize, actual: usize },
    /// Something lies outside the map.
    #[error("the {what} at ({x}, {y}) is outside the {width} x {height} map")]
    Outside {
        what: &'static str,
        x: usize,
        y: usize,
        width: usize,
        height: usize,
    },
    /// The agent or the exit is inside a brick or the agent shares a cell with a block.
    #[error("the {what} at ({x}, {y}) is inside a {other}")]
    Overlap {
        what: &'static str,
        other: &'static str,
        x: usize,
        y: usize,
    },
    /// The state says the agent holds a block but no block is above it.
    #[error("the agent holds a block but no block is at ({x}, {y}) above it")]
    NoHeldBlock { x: usize, y: usize },
}

/// A Block Dude map: its name, size, bricks, exit and initial state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockDudeMap {
    name: String,
    width: usize,
    height: usize,
    /// Column-major (`x * height + y`): [`BRICK`] where a brick is, 0 elsewhere.
    brick_cells: Vec<u32>,
    exit: (usize, usize),
    initial_state: BlockDudeState,
}

impl BlockDudeMap {
    /// A map from its parts; `bricks` is column-major (`bricks[x * height + y]`).
    pub fn new(
        name: String,
        width: usize,
        height: usize,
        bricks: Vec<bool>,
        exit: (usize, usize),
        initial_state: BlockDudeState,
    ) -> Result<Self, BlockDudeMapError> {
        if width == 0 || height == 0 || width > MAX_MAP_SIDE || height > MAX_MAP_SIDE {
            return Err(BlockDudeMapError::Size { width, height });
        }
        if bricks.len() != width * height {
            return Err(BlockDudeMapError::BrickLayout {
                expected: width * height,
                actual: bricks.len(),
            });
        }
        let brick_cells = bricks.iter().map(|&b| if b { BRICK } else { 0 }).collect();
        let map = Self {
            name,
            width,
            height,
            brick_cells,
            exit,
            initial_state,
        };
        map.check_inside("exit", exit)?;
        if map.is_brick(exit.0, exit.1) {
            return Err(BlockDudeMapError::Overlap {
                what: "exit",
                other: "brick",
                x: exit.0,
                y: exit.1,
            });
        }
        map.check_state(&map.initial_state)?;
        Ok(map)
    }

    /// The map's name (the task name in the file).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of columns (BURLAP `maxx`).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows (BURLAP `maxy`).
    pub fn height(&self) -> usize {
        self.height
    }

    /// True if a brick is at (x, y); false outside the map.
    pub fn is_brick(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.brick_cells[x * self.height + y] != 0
    }

    /// The exit's (x, y).
    pub fn exit(&self) -> (usize, usize) {
        self.exit
    }

    /// The state every episode starts in.
    pub fn initial_state(&self) -> &BlockDudeState {
        &self.initial_state
    }

    /// Checks that `state` fits this map: everything inside, the agent in a free cell, a held block
    /// above the agent. (A block inside a brick or on another block is allowed: BURLAP can make it.)
    pub fn check_state(&self, state: &BlockDudeState) -> Result<(), BlockDudeMapError> {
        let (x, y) = state.agent();
        self.check_inside("agent", (x, y))?;
        let overlap = |other| BlockDudeMapError::Overlap {
            what: "agent",
            other,
            x,
            y,
        };
        if self.is_brick(x, y) {
            return Err(overlap("brick"));
        }
        for block in state.blocks() {
            self.check_inside("block", block)?;
            if block == (x, y) {
                return Err(overlap("block"));
            }
        }
        if state.holding() && !state.blocks().any(|block| block == (x, y + 1)) {
            return Err(BlockDudeMapError::NoHeldBlock { x, y: y + 1 });
        }
        Ok(())
    }

    /// The map drawn in the file's symbols, top row first, with `state`'s agent and blocks
    /// (a held block shows as `B` above the agent; the agent hides the exit it stands on).
    pub fn render(&self, state: &BlockDudeState) -> String {
        let mut text = String::with_capacity((self.width + 1) * self.height);
        for y in (0..self.height).rev() {
            for x in 0..self.width {
                let symbol = if state.agent() == (x, y) {
                    if state.facing_east() {
                        '>'
                    } else {
                        '<'
                    }
                } else if state.blocks().any(|block| block == (x, y)) {
                    'B'
                } else if self.is_brick(x, y) {
                    '#'
                } else if self.exit == (x, y) {
                    'E'
                } else {
                    '.'
                };
                text.push(symbol);
            }
            text.push('\n');
        }
        text
    }

    fn check_inside(
        &self,
        what: &'static str,
        (x, y): (usize, usize),
    ) -> Result<(), BlockDudeMapError> {
        if x < self.width && y < self.height {
            return Ok(());
        }
        Err(BlockDudeMapError::Outside {
            what,
            x,
            y,
            width: self.width,
            height: self.height,
        })
    }
}

/// A Block Dude episode on one map: the Gymnasium-style environment.
#[derive(Debug, Clone)]
pub struct BlockDude {
    map: Arc<BlockDudeMap>,
    max_steps: usize,
    steps: usize,
    // Copies of the map's geometry, so the hot path does not go through the Arc.
    width: usize,
    height: usize,
    exit: (usize, usize),
    agent_x: usize,
    agent_y: usize,
    facing_east: bool,
    holding: bool,
    /// Occupancy, column-major (`x * height + y`): [`BRICK`] bit plus the number of blocks.
    cells: Vec<u32>,
    /// Sum over blocks of the Manhattan distance to the exit (kept up to date on every move).
    block_distance_sum: usize,
    /// 1 / (width + height − 2): normalises a Manhattan distance into [0, 1].
    distance_scale: f32,
    /// `distance_scale` / number of blocks (0 without blocks): turns the sum into the mean.
    mean_block_distance_scale: f32,
}

impl BlockDude {
    /// An environment on `map` whose episodes are cut off after `max_steps` steps
    /// ([`DEFAULT_MAX_STEPS`] in the experiments). It starts in the map's initial state.
    pub fn new(map: Arc<BlockDudeMap>, max_steps: usize) -> Self {
        let width = map.width();
        let height = map.height();
        let diameter = (width + height).saturating_sub(2).max(1) as f32;
        let mut environment = Self {
            cells: map.brick_cells.clone(),
            exit: map.exit(),
            map,
            max_steps,
            steps: 0,
            width,
            height,
            agent_x: 0,
            agent_y: 0,
            facing_east: false,
            holding: false,
            block_distance_sum: 0,
            distance_scale: 1.0 / diameter,
            mean_block_distance_scale: 0.0,
        };
        environment.reset(0);
        environment
    }

    /// The map this environment plays.
    pub fn map(&self) -> &Arc<BlockDudeMap> {
        &self.map
    }

    /// Steps taken in the current episode.
    pub fn steps_taken(&self) -> usize {
        self.steps
    }

    /// The step cap of an episode.
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }

    /// The 8 features of design.md §9.1, each in [0, 1]:
    /// 0. facing east (1) or west (0);
    /// 1. holding a block;
    /// 2. next to and facing a wall: a brick at (x + facing, y) (the map's edge is not a brick);
    /// 3. next to and facing a block: a block at (x + facing, y);
    /// 4. can climb a block: `up` would succeed (the column in front is exactly one higher and clear
    ///    above, two cells when holding) and what it climbs onto, at (x + facing, y), is a block;
    /// 5. can climb a wall: the same with a brick;
    /// 6. Manhattan distance agent → exit / (width + height − 2);
    /// 7. mean Manhattan distance block → exit / (width + height − 2), held block included
    ///    (0 on maps without blocks).
    pub fn features(&self) -> Features {
        let flag = |value: bool| if value { 1.0 } else { 0.0 };
        let (mut wall, mut block, mut climb_block, mut climb_wall) = (false, false, false, false);
        if let Some(front_x) = self.front_x() {
            let cell = self.cells[self.index(front_x, self.agent_y)];
            wall = cell & BRICK != 0;
            block = cell & BLOCK_COUNT_MASK != 0;
            let can_climb = self.can_climb(front_x);
            climb_block = can_climb && block;
            climb_wall = can_climb && wall;
        }
        let agent_distance =
            self.agent_x.abs_diff(self.exit.0) + self.agent_y.abs_diff(self.exit.1);
        [
            flag(self.facing_east),
            flag(self.holding),
            flag(wall),
            flag(block),
            flag(climb_block),
            flag(climb_wall),
            agent_distance as f32 * self.distance_scale,
            self.block_distance_sum as f32 * self.mean_block_distance_scale,
        ]
    }

    fn index(&self, x: usize, y: usize) -> usize {
        x * self.height + y
    }

    /// The column in front of the agent, or `None` at the map's edge.
    fn front_x(&self) -> Option<usize> {
        if self.facing_east {
            (self.agent_x + 1 < self.width).then_some(self.agent_x + 1)
        } else {
            self.agent_x.checked_sub(1)
        }
    }

    /// BURLAP's `greatestHeightBelow`: the highest occupied y ≤ `max_y` in column x, 0 if none.
    /// `max_y` must be inside the map.
    fn surface_height(&self, x: usize, max_y: usize) -> usize {
        let bottom = self.index(x, 0);
        self.cells[bottom..=bottom + max_y]
            .iter()
            .rposition(|&cell| cell != 0)
            .unwrap_or(0)
    }

    fn occupied(&self, x: usize, y: usize) -> bool {
        self.cells[self.index(x, y)] != 0
    }

    fn has_block(&self, x: usize, y: usize) -> bool {
        self.cells[self.index(x, y)] & BLOCK_COUNT_MASK != 0
    }

    fn exit_distance(&self, (x, y): (usize, usize)) -> usize {
        x.abs_diff(self.exit.0) + y.abs_diff(self.exit.1)
    }

    fn add_block(&mut self, at: (usize, usize)) {
        let index = self.index(at.0, at.1);
        self.cells[index] += 1;
        self.block_distance_sum += self.exit_distance(at);
    }

    fn remove_block(&mut self, at: (usize, usize)) {
        let index = self.index(at.0, at.1);
        debug_assert!(
            self.cells[index] & BLOCK_COUNT_MASK != 0,
            "no block at {at:?}"
        );
        self.cells[index] -= 1;
        self.block_distance_sum -= self.exit_distance(at);
    }

    fn move_block(&mut self, from: (usize, usize), to: (usize, usize)) {
        self.remove_block(from);
        self.add_block(to);
    }

    /// Moves the agent to (x, y), carrying a held block along to (x, y + 1).
    fn move_agent(&mut self, x: usize, y: usize) {
        if self.holding {
            self.move_block((self.agent_x, self.agent_y + 1), (x, y + 1));
        }
        self.agent_x = x;
        self.agent_y = y;
    }

    fn move_horizontally(&mut self, east: bool) {
        self.facing_east = east;
        let Some(next_x) = self.front_x() else {
            return;
        };
        let height = self.surface_height(next_x, self.agent_y);
        if height >= self.agent_y {
            return;
        }
        self.move_agent(next_x, height + 1);
    }

    /// True if `up` would move the agent onto the column `front_x`.
    fn can_climb(&self, front_x: usize) -> bool {
        let clearing = self.agent_y + 1 + usize::from(self.holding);
        clearing < self.height && self.surface_height(front_x, clearing) == self.agent_y
    }

    fn climb(&mut self) {
        let Some(front_x) = self.front_x() else {
            return;
        };
        if self.can_climb(front_x) {
            self.move_agent(front_x, self.agent_y + 1);
        }
    }

    fn pick_up(&mut self) {
        if self.holding {
            return;
        }
        let Some(front_x) = self.front_x() else {
            return;
        };
        let (x, y) = (self.agent_x, self.agent_y);
        if !self.has_block(front_x, y) || y + 1 >= self.height || self.occupied(front_x, y + 1) {
            return;
        }
        self.move_block((front_x, y), (x, y + 1));
        self.holding = true;
    }

    fn put_down(&mut self) {
        if !self.holding {
            return;
        }
        let Some(front_x) = self.front_x() else {
            return;
        };
        let (x, y) = (self.agent_x, self.agent_y);
        let height = self.surface_height(front_x, y + 1);
        if height > y {
            return;
        }
        self.move_block((x, y + 1), (front_x, height + 1));
        self.holding = false;
    }
}

impl Environment for BlockDude {
    type Observation = Features;
    type State = BlockDudeState;

    fn reset(&mut self, _seed: u64) -> Features {
        let map = Arc::clone(&self.map);
        self.set_state(map.initial_state());
        self.features()
    }

    /// Panics if `action` is not below 5.
    fn step(&mut self, action: usize) -> Step<Features> {
        match action {
            WEST => self.move_horizontally(false),
            EAST => self.move_horizontally(true),
            UP => self.climb(),
            PICKUP => self.pick_up(),
            PUTDOWN => self.put_down(),
            _ => panic!("Block Dude has 5 actions, not action {action}"),
        }
        self.steps += 1;
        let terminated = self.is_terminal();
        Step {
            observation: self.features(),
            reward: if terminated { EXIT_REWARD } else { STEP_REWARD },
            terminated,
            truncated: !terminated && self.steps >= self.max_steps,
        }
    }

    fn action_count(&self) -> usize {
        ACTION_COUNT
    }

    fn state(&self) -> BlockDudeState {
        let mut blocks = Vec::new();
        for x in 0..self.width {
            for y in 0..self.height {
                let count = self.cells[self.index(x, y)] & BLOCK_COUNT_MASK;
                blocks.extend((0..count).map(|_| (x, y)));
            }
        }
        BlockDudeState::new(
            (self.agent_x, self.agent_y),
            self.facing_east,
            self.holding,
            blocks,
        )
    }

    /// Panics if `state` does not fit the map (see [`BlockDudeMap::check_state`]).
    fn set_state(&mut self, state: &BlockDudeState) {
        if let Err(error) = self.map.check_state(state) {
            panic!("state does not fit map '{}': {error}", self.map.name());
        }
        self.cells.copy_from_slice(&self.map.brick_cells);
        self.block_distance_sum = 0;
        for block in state.blocks() {
            self.add_block(block);
        }
        let block_count = state.blocks().len();
        self.mean_block_distance_scale = if block_count == 0 {
            0.0
        } else {
            self.distance_scale / block_count as f32
        };
        (self.agent_x, self.agent_y) = state.agent();
        self.facing_east = state.facing_east();
        self.holding = state.holding();
        self.steps = 0;
    }

    fn observe(&self) -> Features {
        self.features()
    }

    fn is_terminal(&self) -> bool {
        (self.agent_x, self.agent_y) == self.exit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::blockdude::task_file::{parse_blockdude_file, SHIPPED_BLOCKDUDE_MAPS};
    use crate::env::conformance;
    use crate::rng::Rng;
    use std::path::Path;

    /// An environment on a map drawn top row first (the file's symbols).
    fn world(rows: &[&str]) -> BlockDude {
        let text = format!(
            "[test] width={} height={}\n{}\n",
            rows[0].len(),
            rows.len(),
            rows.join("\n")
        );
        let tasks = parse_blockdude_file(&text, Path::new("<memory>")).expect("test map parses");
        BlockDude::new(Arc::new(tasks[0].map.clone()), DEFAULT_MAX_STEPS)
    }

    /// (x, y, facing east, holding) of the agent.
    fn agent(env: &BlockDude) -> (usize, usize, bool, bool) {
        let state = env.state();
        let (x, y) = state.agent();
        (x, y, state.facing_east(), state.holding())
    }

    fn blocks(env: &BlockDude) -> Vec<(usize, usize)> {
        env.state().blocks().collect()
    }

    fn run(env: &mut BlockDude, actions: &[usize]) {
        for &action in actions {
            env.step(action);
        }
    }

    #[test]
    fn facing_is_set_even_when_the_move_is_blocked() {
        let mut env = world(&["......", "..#>.E", "######"]);
        env.step(WEST);
        assert_eq!(
            agent(&env),
            (3, 1, false, false),
            "turned west, did not move into the brick"
        );
        env.step(EAST);
        assert_eq!(agent(&env), (4, 1, true, false));
    }

    #[test]
    fn moving_out_of_the_map_is_a_no_op_that_still_turns() {
        let mut env = world(&[">....E", "######"]);
        env.step(WEST);
        assert_eq!(agent(&env), (0, 1, false, false));
        let mut env = world(&["E....<", "######"]);
        env.step(EAST);
        assert_eq!(agent(&env), (5, 1, true, false));
    }

    #[test]
    fn a_column_as_high_as_the_agent_blocks_sideways_moves() {
        // A brick or a block at the agent's level: height(nx, y) = y >= y.
        let mut env = world(&["......", "B<#..E", "######"]);
        env.step(EAST);
        assert_eq!(agent(&env), (1, 1, true, false));
        env.step(WEST);
        assert_eq!(agent(&env), (1, 1, false, false));
    }

    #[test]
    fn stepping_across_falls_any_distance() {
        let mut env = world(&["......", "......", ".>....", ".#....", ".#...E", "######"]);
        env.step(EAST);
        assert_eq!(
            agent(&env),
            (2, 1, true, false),
            "fell from y = 3 onto the floor"
        );
        // Over a column without any brick the agent stands at y = 1 (height is 0).
        let mut env = world(&[">..E", "#..#"]);
        env.step(EAST);
        assert_eq!(agent(&env), (1, 1, true, false));
    }

    #[test]
    fn a_held_block_falls_along_to_two_above_the_landing() {
        let mut env = world(&["......", "......", "B<....", "##....", "##...E", "######"]);
        env.step(PICKUP);
        assert_eq!(blocks(&env), vec![(1, 4)]);
        env.step(EAST);
        assert_eq!(agent(&env), (2, 1, true, true));
        assert_eq!(blocks(&env), vec![(2, 2)], "held block at (nx, h + 2)");
    }

    #[test]
    fn a_held_block_is_not_checked_for_room_when_moving_sideways() {
        // BURLAP quirk: walking under an overhang pushes the held block into the brick.
        let mut env = world(&["......", "...#..", ".>B..E", "######"]);
        env.step(PICKUP);
        env.step(EAST);
        assert_eq!(agent(&env), (2, 1, true, true));
        env.step(EAST);
        assert_eq!(agent(&env), (3, 1, true, true));
        assert_eq!(blocks(&env), vec![(3, 2)]);
        assert!(
            env.map().is_brick(3, 2),
            "the held block shares the brick's cell"
        );
        env.step(EAST);
        assert_eq!(
            blocks(&env),
            vec![(4, 2)],
            "and comes out again; the brick stays"
        );
        assert!(env.map().is_brick(3, 2));
        env.step(PUTDOWN);
        assert_eq!(blocks(&env), vec![(5, 1)]);
    }

    #[test]
    fn up_needs_a_column_exactly_one_higher() {
        let mut env = world(&["......", "......", ".>#..E", "######"]);
        env.step(UP);
        assert_eq!(agent(&env), (2, 2, true, false), "climbed onto the brick");
        // Two high: no.
        let mut env = world(&["......", "..#...", ".>#..E", "######"]);
        env.step(UP);
        assert_eq!(agent(&env), (1, 1, true, false));
        // Level ground in front (height 0 < y): no, that is what east is for.
        let mut env = world(&["......", "......", ".>...E", "######"]);
        env.step(UP);
        assert_eq!(agent(&env), (1, 1, true, false));
    }

    #[test]
    fn up_onto_a_block_works_like_onto_a_brick() {
        let mut env = world(&["......", ".>B..E", "######"]);
        env.step(UP);
        assert_eq!(agent(&env), (2, 2, true, false));
    }

    #[test]
    fn up_while_holding_needs_two_clear_cells_and_carries_the_block() {
        let mut env = world(&["......", "......", "......", "B<#..E", "######"]);
        run(&mut env, &[PICKUP, EAST]);
        assert_eq!(
            agent(&env),
            (1, 1, true, true),
            "east turned without moving"
        );
        env.step(UP);
        assert_eq!(agent(&env), (2, 2, true, true));
        assert_eq!(blocks(&env), vec![(2, 3)]);

        let mut env = world(&["......", "..#...", "......", "B<#..E", "######"]);
        run(&mut env, &[PICKUP, EAST, UP]);
        assert_eq!(
            agent(&env),
            (1, 1, true, true),
            "no room for the held block"
        );
        // Without a block the one free cell is enough.
        let mut env = world(&["......", "..#...", "......", ".>#..E", "######"]);
        env.step(UP);
        assert_eq!(agent(&env), (2, 2, true, false));
    }

    #[test]
    fn pickup_takes_a_clear_block_in_front_at_the_agents_level() {
        let mut env = world(&["......", "......", ".>B..E", "######"]);
        env.step(PICKUP);
        assert_eq!(agent(&env), (1, 1, true, true));
        assert_eq!(blocks(&env), vec![(1, 2)]);
    }

    #[test]
    fn pickup_refuses_covered_lower_missing_or_second_blocks() {
        let refused = |rows: &[&str], actions: &[usize]| {
            let mut env = world(rows);
            run(&mut env, actions);
            let before = env.state();
            env.step(PICKUP);
            assert_eq!(env.state(), before, "pickup changed {rows:?}");
        };
        refused(&["......", "..B...", ".>B..E", "######"], &[]); // block on top
        refused(&["......", "..#...", ".>B..E", "######"], &[]); // brick on top
        refused(&["......", ".>....", ".#B..E", "######"], &[]); // block below the agent's level
        refused(&["......", "......", ".>#..E", "######"], &[]); // a brick is not a block
        refused(&["......", "......", "B>B..E", "######"], &[PICKUP, WEST]); // already holding
    }

    #[test]
    fn pickup_does_not_check_room_above_the_agent() {
        // BURLAP quirk: the block goes to (x, y + 1) even into a brick.
        let mut env = world(&[".#....", ".>B..E", "######"]);
        env.step(PICKUP);
        assert_eq!(agent(&env), (1, 1, true, true));
        assert_eq!(blocks(&env), vec![(1, 2)]);
    }

    #[test]
    fn putdown_is_blocked_by_a_column_higher_than_the_agent() {
        let mut env = world(&["......", "......", "..#...", "B<#..E", "######"]);
        run(&mut env, &[PICKUP, EAST, PUTDOWN]);
        assert_eq!(agent(&env), (1, 1, true, true), "still holding");
        assert_eq!(blocks(&env), vec![(1, 2)]);
    }

    #[test]
    fn putdown_drops_the_block_onto_the_column_in_front() {
        // Onto a one-high wall: h = y is allowed, the block lands at y + 1.
        let mut env = world(&["......", "......", "B<#..E", "######"]);
        run(&mut env, &[PICKUP, EAST, PUTDOWN]);
        assert_eq!(agent(&env), (1, 1, true, false));
        assert_eq!(blocks(&env), vec![(2, 2)]);
        // Into a pit: it falls to the bottom (a floating block may be picked up, too).
        let mut env = world(&["......", ".>B...", "##....", "##...E", "######"]);
        run(&mut env, &[PICKUP, PUTDOWN]);
        assert_eq!(blocks(&env), vec![(2, 1)]);
    }

    #[test]
    fn actions_reaching_outside_the_map_are_no_ops() {
        // Up from the top row would need row 3 of a 3-row map.
        let mut env = world(&[".>#..E", ".#....", "######"]);
        let before = env.state();
        env.step(UP);
        assert_eq!(env.state(), before);
        // Up facing the map's edge.
        let mut env = world(&["......", "E....>", "######"]);
        let before = env.state();
        env.step(UP);
        assert_eq!(env.state(), before);
        // Pickup from the top row would put the block on row 2 of a 2-row map.
        let mut env = world(&[".>B..E", "######"]);
        let before = env.state();
        env.step(PICKUP);
        assert_eq!(env.state(), before);
        // Putdown facing the map's edge.
        let mut env = world(&["......", ">B...E", "######"]);
        run(&mut env, &[PICKUP, WEST]);
        let before = env.state();
        env.step(PUTDOWN);
        assert_eq!(env.state(), before);
        assert!(before.holding());
    }

    #[test]
    fn reward_is_minus_one_per_step_and_fifty_on_reaching_the_exit() {
        let mut env = world(&[">.E", "###"]);
        let first = env.step(EAST);
        assert_eq!(
            (first.reward, first.terminated, first.truncated),
            (-1.0, false, false)
        );
        assert!(!env.is_terminal());
        let second = env.step(EAST);
        assert_eq!(
            (second.reward, second.terminated, second.truncated),
            (50.0, true, false)
        );
        assert!(env.is_terminal());
        assert_eq!(second.observation, env.features());
    }

    #[test]
    fn episodes_are_truncated_at_the_step_cap() {
        let map = world(&["....", ">..E", "####"]).map().clone();
        let mut env = BlockDude::new(map.clone(), 3);
        let truncated: Vec<bool> = (0..3).map(|_| env.step(WEST).truncated).collect();
        assert_eq!(truncated, vec![false, false, true]);
        env.reset(0);
        assert_eq!(env.steps_taken(), 0);
        // Reaching the exit on the capped step is termination, not truncation.
        let last = (0..3).map(|_| env.step(EAST)).last().unwrap();
        assert!(last.terminated && !last.truncated);
    }

    #[test]
    fn out_of_range_action_panics() {
        let mut env = world(&[">.E", "###"]);
        let result = std::panic::catch_unwind(move || env.step(5));
        assert!(result.is_err());
    }

    #[test]
    fn features_of_hand_made_states() {
        // 7 x 5, so distances are divided by 7 + 5 - 2 = 10; the exit is at (6, 1).
        let mut env = world(&[".......", ".......", "...#...", ".B>#B.E", "#######"]);
        // Facing a two-high wall; blocks at distance 5 and 2 from the exit.
        assert_eq!(env.features(), [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.4, 0.35]);
        let blocks = vec![(1, 1), (4, 1)];
        let mut set = |agent, east, holding, blocks: Vec<(usize, usize)>| {
            env.set_state(&BlockDudeState::new(agent, east, holding, blocks));
            env.features()
        };
        // Facing a climbable block.
        assert_eq!(
            set((2, 1), false, false, blocks.clone()),
            [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.4, 0.35]
        );
        // On the block at (4, 1), facing the one-high wall top at (3, 2).
        assert_eq!(
            set((4, 2), false, false, blocks.clone()),
            [0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.3, 0.35]
        );
        // Holding: the block at (4, 3) counts in the mean ((5 + 2 + 4) / 3 / 10); room for both.
        let holding = vec![(1, 1), (4, 1), (4, 3)];
        let features = set((4, 2), false, true, holding);
        assert_eq!(features[..7], [0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.3]);
        assert!((features[7] - 11.0 / 30.0).abs() < 1e-6);
        // Holding under a floating block at (3, 4): no room for the held block, cannot climb.
        let features = set((4, 2), false, true, vec![(1, 1), (3, 4), (4, 1), (4, 3)]);
        assert_eq!(features[..6], [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        // At the map's edge facing out: the edge is not a wall.
        assert_eq!(set((0, 1), false, false, blocks)[..6], [0.0; 6]);
    }

    #[test]
    fn mean_block_distance_is_zero_without_blocks() {
        let env = world(&["<..E", "####"]);
        assert_eq!(env.features(), [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.75, 0.0]);
    }

    #[test]
    fn states_are_canonical_and_checked_against_the_map() {
        let a = BlockDudeState::new((1, 1), true, false, vec![(4, 1), (1, 3), (2, 2)]);
        let b = BlockDudeState::new((1, 1), true, false, vec![(2, 2), (4, 1), (1, 3)]);
        assert_eq!(a, b);
        let env = world(&["......", ".>B..E", "######"]);
        let map = env.map();
        let on_brick = BlockDudeState::new((1, 0), true, false, vec![]);
        assert!(matches!(
            map.check_state(&on_brick),
            Err(BlockDudeMapError::Overlap { .. })
        ));
        let outside = BlockDudeState::new((1, 1), true, false, vec![(9, 1)]);
        assert!(matches!(
            map.check_state(&outside),
            Err(BlockDudeMapError::Outside { .. })
        ));
        let empty_handed = BlockDudeState::new((1, 1), true, true, vec![(2, 1)]);
        assert_eq!(
            map.check_state(&empty_handed),
            Err(BlockDudeMapError::NoHeldBlock { x: 1, y: 2 })
        );
    }

    #[test]
    fn every_shipped_map_passes_the_conformance_suite_with_features_in_range() {
        let tasks = parse_blockdude_file(SHIPPED_BLOCKDUDE_MAPS, Path::new("shipped")).unwrap();
        assert_eq!(tasks.len(), 36);
        for task in tasks {
            let mut env = BlockDude::new(Arc::new(task.map), DEFAULT_MAX_STEPS);
            conformance::check(&mut env, 7, 5, DEFAULT_MAX_STEPS);
            let mut rng = Rng::new(11);
            env.reset(0);
            for _ in 0..2_000 {
                let step = env.step(rng.below(ACTION_NAMES.len()));
                assert!(
                    step.observation.iter().all(|f| (0.0..=1.0).contains(f)),
                    "{}: {:?}",
                    task.name,
                    step.observation
                );
                if step.terminated || step.truncated {
                    env.reset(0);
                }
            }
        }
    }
}
