//! Block Dude with BURLAP 3 dynamics (DESIGN §9.1).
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

use super::{Environment, Step};
use std::sync::Arc;

/// The action names; an action's index is its position.
pub const ACTION_NAMES: [&str; 5] = ["west", "east", "up", "pickup", "putdown"];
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
/// The observation: the features of DESIGN §9.1, each in [0, 1], in [`FEATURE_NAMES`] order.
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
        let initial_state = map.initial_state().clone();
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
        environment.set_state(&initial_state);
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

    /// The 8 features of DESIGN §9.1, each in [0, 1]:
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
        let initial_state = self.map.initial_state().clone();
        self.set_state(&initial_state);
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
        ACTION_NAMES.len()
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
