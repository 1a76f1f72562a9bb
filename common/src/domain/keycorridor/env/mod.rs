//! KeyCorridor (design.md §9.2): the dissertation's variant of MiniGrid's `KeyCorridor`.
//!
//! - **Layout**: 3 columns × `num_rows` rows of rooms of side `room_size`, generated from the
//!   seed given to `reset` by MiniGrid's rules ([`layout`]): a corridor in the middle column, a
//!   locked door into one right-hand room, a key of its colour in a left-hand room, the exit
//!   in the locked room, closed doors until every room is reachable.
//! - **Observation**: MiniGrid's egocentric 5×5×3 image (`agent_view_size = 5`, occlusion by
//!   walls and closed doors, the carried key in the agent's cell), packed losslessly into a
//!   `u128` ([`observation`] documents the indexing and the packing; [`KeyCorridor::view`]
//!   gives the unpacked image).
//! - **Actions** ([`ACTION_NAMES`]): 0 forward, 1 left, 2 right, 3 pickup, 4 toggle, with
//!   MiniGrid's `step` semantics — forward moves onto an empty cell, an open door or the exit
//!   (not onto a wall, a closed door or the key); left/right turn; pickup takes the key in
//!   front if nothing is carried; toggle opens or closes the door in front, and opens a locked
//!   door only when the carried key has its colour (it then stays unlocked).
//! - **Reward**: −1 per step; the step onto the exit gives +50 instead (the dissertation:
//!   "a reward of 50 for reaching the exit state and a reward of −1 for every other action").
//! - **Termination**: `terminated` on reaching the exit; `truncated` when the episode's step
//!   count reaches `max_steps` (400) without reaching it.
//!
//! Speed: observations are cached per (grid variant, cell, direction). The grid changes only
//! on pickup and door toggles; a variant is the set of open doors, locked doors and whether the
//! key is carried. A step is a few array reads unless the view was never computed. Beside each
//! cached observation the cache keeps the row one Q-table gave it ([`RowMemo`]), so the learner
//! does not hash the observation either; and each variant keeps the variant each pickup or
//! toggle led to from it, and the cache the start's variant, so neither a reset nor a change of
//! the grid hashes the variant's key once it has been seen (a learned episode of S4R3 takes
//! about 28 steps, a reset and a few such changes among them).

pub mod grid;
pub mod layout;
pub mod minigrid;
pub mod observation;

use crate::agent::row_memo::{RowMemo, TableTag};
use crate::env::{Environment, Step};
use grid::{door_triple, key_triple, Colour, DoorState, Triple, EMPTY, EXIT, WALL};
use layout::{Cell, Layout, Position, DIRECTION_VECTORS};
use observation::{compute_view, pack, unpack, View, WorldCells};
use rustc_hash::FxHashMap;

pub use minigrid::{from_minigrid_encoding, to_minigrid_encoding, KeyCorridorExchangeError};

/// The actions, by index.
pub const ACTION_NAMES: [&str; 5] = ["forward", "left", "right", "pickup", "toggle"];
/// Number of actions: the length of every row of the learner's table.
pub const ACTION_COUNT: usize = ACTION_NAMES.len();
/// Index of "forward".
pub const FORWARD: usize = 0;
/// Index of "left".
pub const LEFT: usize = 1;
/// Index of "right".
pub const RIGHT: usize = 2;
/// Index of "pickup".
pub const PICKUP: usize = 3;
/// Index of "toggle".
pub const TOGGLE: usize = 4;

/// Reward of every step that does not reach the exit.
pub const STEP_REWARD: f64 = -1.0;
/// Reward of the step that reaches the exit.
pub const EXIT_REWARD: f64 = 50.0;

/// Most grid variants whose observations are cached before the cache is emptied.
const MAX_CACHED_VARIANTS: usize = 4096;

/// The task class: room size, rows of rooms and step cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct KeyCorridorConfig {
    /// Side of a room in cells, walls included (MiniGrid's `room_size`, the S in S4R3); ≥ 3.
    pub room_size: usize,
    /// Rows of rooms (MiniGrid's `num_rows`, the R in S4R3); 1..=8.
    pub num_rows: usize,
    /// Episode step cap (the dissertation's 400).
    pub max_steps: usize,
}

impl Default for KeyCorridorConfig {
    /// The dissertation's target class S4R3 with the 400-step cap.
    fn default() -> Self {
        Self {
            room_size: 4,
            num_rows: 3,
            max_steps: 400,
        }
    }
}

/// The full MDP state (the layout itself is fixed between resets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct KeyCorridorState {
    /// Agent cell `(x, y)`, MiniGrid's coordinates.
    pub agent: Position,
    /// MiniGrid's direction: 0 right, 1 down, 2 left, 3 up.
    pub direction: u8,
    /// The agent holds the key.
    pub carrying_key: bool,
    /// Bit `d` set: door `d` of [`Layout::doors`] is open.
    pub open_doors: u32,
    /// Bit `d` set: door `d` is locked.
    pub locked_doors: u32,
}

/// A cell as the dynamics read it.
const KIND_EMPTY: u8 = 0;
const KIND_WALL: u8 = 1;
const KIND_EXIT: u8 = 2;
const KIND_KEY: u8 = 3;
/// `KIND_DOOR + d` is door `d`.
const KIND_DOOR: u8 = 4;

/// Most generated layouts kept (with their observation caches) besides the current one, so
/// that alternating between the layouts of a task set does not regenerate them.
const MAX_KEPT_LAYOUTS: usize = 40;

/// A layout with everything derived from it: the start state, the dynamics table, the cache.
#[derive(Debug, Clone)]
struct LoadedLayout {
    /// The seed it was generated from; `None` for a fixed (imported) layout, which `reset`
    /// restores whatever the seed.
    seed: Option<u64>,
    layout: Layout,
    start: KeyCorridorState,
    /// `kinds[y * width + x]`: the cell for the dynamics (`KIND_*`).
    kinds: Vec<u8>,
    /// Per-direction offset of the cell in front, in `kinds` indices.
    front_offsets: [isize; 4],
    cache: ObservationCache,
}

impl LoadedLayout {
    fn new(seed: Option<u64>, layout: Layout) -> Self {
        let mut kinds: Vec<u8> = layout
            .cells
            .iter()
            .map(|cell| match cell {
                Cell::Empty => KIND_EMPTY,
                Cell::Wall => KIND_WALL,
                Cell::Exit => KIND_EXIT,
                Cell::Door(index) => KIND_DOOR + index,
            })
            .collect();
        if let Some(position) = layout.key.and_then(|key| key.position) {
            kinds[position.1 * layout.width + position.0] = KIND_KEY;
        }
        let width = layout.width as isize;
        Self {
            seed,
            start: start_state(&layout),
            front_offsets: [1, width, -1, -width],
            cache: ObservationCache::new(layout.width * layout.height * 4, layout.doors.len()),
            kinds,
            layout,
        }
    }
}

/// The KeyCorridor environment.
#[derive(Debug, Clone)]
pub struct KeyCorridor {
    config: KeyCorridorConfig,
    loaded: LoadedLayout,
    /// Recently used generated layouts, oldest first.
    kept: Vec<LoadedLayout>,
    state: KeyCorridorState,
    steps: usize,
    observation: u128,
    /// Index of the current grid variant in `loaded.cache`.
    variant: usize,
    /// The current observation's slot in its variant (`cell * 4 + direction`).
    slot: usize,
}

impl KeyCorridor {
    /// An environment of the given class, holding the layout of seed 0 until the first `reset`.
    pub fn new(config: KeyCorridorConfig) -> Self {
        let layout = layout::generate_layout(config.room_size, config.num_rows, 0);
        Self::with_layout(config, LoadedLayout::new(Some(0), layout))
    }

    /// An environment over one fixed layout: `reset` restores its start whatever the seed.
    /// `config.max_steps` is the cap; room size and rows are not used.
    pub fn from_layout(config: KeyCorridorConfig, layout: Layout) -> Self {
        Self::with_layout(config, LoadedLayout::new(None, layout))
    }

    fn with_layout(config: KeyCorridorConfig, loaded: LoadedLayout) -> Self {
        let mut env = Self {
            config,
            state: loaded.start,
            loaded,
            kept: Vec::new(),
            steps: 0,
            observation: 0,
            variant: 0,
            slot: 0,
        };
        env.restart();
        env
    }

    /// Makes the layout of `seed` current: the kept one if there is one, else a new one.
    fn load_generated(&mut self, seed: u64) {
        let loaded = match self.kept.iter().position(|kept| kept.seed == Some(seed)) {
            Some(index) => self.kept.remove(index),
            None => {
                let layout =
                    layout::generate_layout(self.config.room_size, self.config.num_rows, seed);
                LoadedLayout::new(Some(seed), layout)
            }
        };
        let previous = std::mem::replace(&mut self.loaded, loaded);
        if self.kept.len() >= MAX_KEPT_LAYOUTS {
            self.kept.remove(0);
        }
        self.kept.push(previous);
    }

    /// Back to the start of the current layout.
    fn restart(&mut self) {
        self.steps = 0;
        self.state = self.loaded.start;
        self.variant = self.loaded.cache.start_variant(&self.state);
        self.observation = self.cached_observation();
    }

    /// The task class.
    pub fn config(&self) -> KeyCorridorConfig {
        self.config
    }

    /// The current layout.
    pub fn layout(&self) -> &Layout {
        &self.loaded.layout
    }

    /// The current state (same as [`Environment::state`]).
    pub fn current(&self) -> &KeyCorridorState {
        &self.state
    }

    /// The colour of the carried key, if the agent carries it.
    pub fn carried_key(&self) -> Option<Colour> {
        self.loaded
            .layout
            .key
            .filter(|_| self.state.carrying_key)
            .map(|key| key.colour)
    }

    /// Steps taken in the current episode.
    pub fn episode_steps(&self) -> usize {
        self.steps
    }

    /// MiniGrid's `obs['image']` for `agent_view_size = 5`: `view()[i][j]` is view column `i`
    /// (left to right as the agent sees it) and view row `j` (0 farthest ahead, 4 the agent's
    /// row); the agent is at `[2][4]`. See [`observation`].
    pub fn view(&self) -> View {
        unpack(self.observation)
    }

    /// The state of door `index` in the current state.
    pub fn door_state(&self, index: usize) -> DoorState {
        door_state_of(&self.state, index)
    }

    fn agent_index(&self) -> usize {
        self.state.agent.1 * self.loaded.layout.width + self.state.agent.0
    }

    fn cached_observation(&mut self) -> u128 {
        let slot = self.agent_index() * 4 + self.state.direction as usize;
        self.slot = slot;
        let cached = self.loaded.cache.variants[self.variant][slot];
        if cached != 0 {
            return cached;
        }
        let computed = self.compute_observation();
        self.loaded.cache.variants[self.variant][slot] = computed;
        computed
    }

    fn compute_observation(&self) -> u128 {
        let carried = self.carried_key().map(key_triple);
        let world = CurrentWorld {
            layout: &self.loaded.layout,
            state: &self.state,
        };
        pack(&compute_view(
            &world,
            self.state.agent,
            self.state.direction,
            carried,
        ))
    }

    /// Called after `event` (a pickup, or a toggle of a door: [`GridEvent`]) changed the grid.
    fn grid_changed(&mut self, event: GridEvent) {
        self.variant = self
            .loaded
            .cache
            .variant_after(self.variant, event, &self.state);
    }

    fn toggle(&mut self, door: usize) {
        let bit = 1u32 << door;
        if self.state.locked_doors & bit != 0 {
            let colour = self.loaded.layout.doors[door].colour;
            if self.carried_key() == Some(colour) {
                self.state.locked_doors &= !bit;
                self.state.open_doors |= bit;
                self.grid_changed(GridEvent::Toggle(door));
            }
            return;
        }
        self.state.open_doors ^= bit;
        self.grid_changed(GridEvent::Toggle(door));
    }
}

/// The state at the start of `layout`.
fn start_state(layout: &Layout) -> KeyCorridorState {
    let mut open_doors = 0;
    let mut locked_doors = 0;
    for (index, door) in layout.doors.iter().enumerate() {
        match door.initial_state {
            DoorState::Open => open_doors |= 1 << index,
            DoorState::Locked => locked_doors |= 1 << index,
            DoorState::Closed => {}
        }
    }
    KeyCorridorState {
        agent: layout.agent_start,
        direction: layout.agent_start_direction,
        carrying_key: layout.key.is_some_and(|key| key.position.is_none()),
        open_doors,
        locked_doors,
    }
}

fn door_state_of(state: &KeyCorridorState, index: usize) -> DoorState {
    if state.locked_doors & (1 << index) != 0 {
        DoorState::Locked
    } else if state.open_doors & (1 << index) != 0 {
        DoorState::Open
    } else {
        DoorState::Closed
    }
}

/// The world as the observation sees it: the layout under a state.
struct CurrentWorld<'a> {
    layout: &'a Layout,
    state: &'a KeyCorridorState,
}

impl CurrentWorld<'_> {
    fn triple_at_cell(&self, x: isize, y: isize) -> Triple {
        match self.layout.cell(x, y) {
            Cell::Wall => WALL,
            Cell::Exit => EXIT,
            Cell::Door(index) => door_triple(
                self.layout.doors[index as usize].colour,
                door_state_of(self.state, index as usize),
            ),
            Cell::Empty => match self.layout.key {
                Some(key)
                    if !self.state.carrying_key
                        && key.position == Some((x as usize, y as usize)) =>
                {
                    key_triple(key.colour)
                }
                _ => EMPTY,
            },
        }
    }
}

impl WorldCells for CurrentWorld<'_> {
    fn triple_at(&self, x: isize, y: isize) -> Triple {
        self.triple_at_cell(x, y)
    }
}

/// Marks a slot whose row is not remembered in [`ObservationCache::rows`].
const NO_ROW: u32 = u32::MAX;

/// Marks an event whose successor variant is not remembered in [`ObservationCache::successors`].
const NO_VARIANT: u32 = u32::MAX;

/// What changes the grid: picking up the key, or toggling door `d` (opening, closing, or
/// unlocking and opening it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GridEvent {
    Pickup,
    Toggle(usize),
}

impl GridEvent {
    /// The event's index into a variant's successors: 0 the pickup, `1 + d` door `d`'s toggle.
    fn index(self) -> usize {
        match self {
            GridEvent::Pickup => 0,
            GridEvent::Toggle(door) => 1 + door,
        }
    }
}

/// Packed observations per grid variant, indexed `cell * 4 + direction`; 0 = not computed.
/// Beside them, the rows one table (`rows_of`) gave them, [`NO_ROW`] where not remembered.
///
/// A variant's key is the state's open doors, locked doors and whether the key is carried, so
/// the variant after a [`GridEvent`] is a function of the variant before and the event (within
/// one layout, which a cache belongs to): each variant remembers its successor per event
/// (`successors`, [`NO_VARIANT`] until the event first happened there), and the cache remembers
/// the start state's variant (`start`), so neither a reset nor a pickup or toggle hashes the key
/// again. Both memos are emptied with the cache.
#[derive(Debug, Clone, Default)]
struct ObservationCache {
    slots_per_variant: usize,
    /// Events per variant: the pickup and one toggle per door.
    events_per_variant: usize,
    index_of: FxHashMap<(u32, u32, bool), usize>,
    variants: Vec<Box<[u128]>>,
    /// `rows[variant * slots_per_variant + slot]`: one array for every variant, so that reading
    /// a remembered row is one load.
    rows: Vec<u32>,
    rows_of: Option<TableTag>,
    successors: Vec<Box<[u32]>>,
    start: Option<usize>,
    /// How many times the cache was emptied.
    emptied: u64,
}

impl ObservationCache {
    fn new(slots_per_variant: usize, doors: usize) -> Self {
        Self {
            slots_per_variant,
            events_per_variant: 1 + doors,
            ..Self::default()
        }
    }

    /// The index of the variant of `state`'s grid, adding it if new.
    fn variant_index(&mut self, state: &KeyCorridorState) -> usize {
        let key = (state.open_doors, state.locked_doors, state.carrying_key);
        if let Some(&index) = self.index_of.get(&key) {
            return index;
        }
        if self.variants.len() >= MAX_CACHED_VARIANTS {
            self.index_of.clear();
            self.variants.clear();
            self.rows.clear();
            self.successors.clear();
            self.start = None;
            self.emptied += 1;
        }
        let index = self.variants.len();
        self.variants
            .push(vec![0u128; self.slots_per_variant].into_boxed_slice());
        self.rows
            .resize(self.rows.len() + self.slots_per_variant, NO_ROW);
        self.successors
            .push(vec![NO_VARIANT; self.events_per_variant].into_boxed_slice());
        self.index_of.insert(key, index);
        index
    }

    /// The index of the variant of `start`, the layout's start state (the same at every call).
    #[inline]
    fn start_variant(&mut self, start: &KeyCorridorState) -> usize {
        if let Some(index) = self.start {
            return index;
        }
        let emptied = self.emptied;
        let index = self.variant_index(start);
        if self.emptied == emptied {
            self.start = Some(index);
        }
        index
    }

    /// The index of the variant of `state`'s grid, which `event` just changed from variant `from`.
    #[inline]
    fn variant_after(&mut self, from: usize, event: GridEvent, state: &KeyCorridorState) -> usize {
        let known = self.successors[from][event.index()];
        if known != NO_VARIANT {
            return known as usize;
        }
        let emptied = self.emptied;
        let index = self.variant_index(state);
        if self.emptied == emptied {
            self.successors[from][event.index()] =
                u32::try_from(index).expect("fewer than 2^32 variants");
        }
        index
    }

    /// The row remembered at `slot` of `variant` for `table`.
    fn row(&self, table: TableTag, variant: usize, slot: usize) -> Option<u32> {
        if self.rows_of != Some(table) {
            return None;
        }
        let row = self.rows[variant * self.slots_per_variant + slot];
        (row != NO_ROW).then_some(row)
    }

    /// Remembers `row` at `slot` of `variant` for `table`, forgetting another table's rows.
    fn remember_row(&mut self, table: TableTag, variant: usize, slot: usize, row: u32) {
        if self.rows_of != Some(table) {
            self.rows.fill(NO_ROW);
            self.rows_of = Some(table);
        }
        self.rows[variant * self.slots_per_variant + slot] = row;
    }
}

/// The rows of one Q-table at a time, beside the cached observations of the current layout.
impl RowMemo for KeyCorridor {
    #[inline]
    fn remembered_row(&self, table: TableTag) -> Option<u32> {
        self.loaded.cache.row(table, self.variant, self.slot)
    }

    fn remember_row(&mut self, table: TableTag, row: u32) {
        self.loaded
            .cache
            .remember_row(table, self.variant, self.slot, row);
    }
}

impl Environment for KeyCorridor {
    type Observation = u128;
    type State = KeyCorridorState;

    /// Generates the layout of `seed` (or takes it from the recently used ones, cheaply) and
    /// starts an episode. A fixed (imported) layout ignores `seed`.
    fn reset(&mut self, seed: u64) -> u128 {
        if self.loaded.seed.is_some_and(|current| current != seed) {
            self.load_generated(seed);
        }
        self.restart();
        self.observation
    }

    fn step(&mut self, action: usize) -> Step<u128> {
        self.steps += 1;
        let mut terminated = false;
        let direction = self.state.direction as usize;
        let front = (self.agent_index() as isize + self.loaded.front_offsets[direction]) as usize;
        let front_kind = self.loaded.kinds.get(front).copied().unwrap_or(KIND_WALL);
        match action {
            FORWARD => {
                let passable = match front_kind {
                    KIND_EMPTY => true,
                    KIND_WALL => false,
                    KIND_EXIT => {
                        terminated = true;
                        true
                    }
                    KIND_KEY => self.state.carrying_key,
                    door => self.state.open_doors & (1 << (door - KIND_DOOR)) != 0,
                };
                if passable {
                    let (dx, dy) = DIRECTION_VECTORS[direction];
                    self.state.agent = (
                        (self.state.agent.0 as isize + dx) as usize,
                        (self.state.agent.1 as isize + dy) as usize,
                    );
                }
            }
            LEFT => self.state.direction = (self.state.direction + 3) % 4,
            RIGHT => self.state.direction = (self.state.direction + 1) % 4,
            PICKUP => {
                if front_kind == KIND_KEY && !self.state.carrying_key {
                    self.state.carrying_key = true;
                    self.grid_changed(GridEvent::Pickup);
                }
            }
            TOGGLE => {
                if front_kind >= KIND_DOOR {
                    self.toggle((front_kind - KIND_DOOR) as usize);
                }
            }
            _ => panic!("action {action} is not below {}", ACTION_NAMES.len()),
        }
        self.observation = self.cached_observation();
        Step {
            observation: self.observation,
            reward: if terminated { EXIT_REWARD } else { STEP_REWARD },
            terminated,
            truncated: !terminated && self.steps >= self.config.max_steps,
        }
    }

    fn action_count(&self) -> usize {
        ACTION_COUNT
    }

    fn state(&self) -> KeyCorridorState {
        self.state
    }

    fn set_state(&mut self, state: &KeyCorridorState) {
        self.state = *state;
        self.steps = 0;
        self.variant = self.loaded.cache.variant_index(&self.state);
        self.observation = self.cached_observation();
    }

    fn observe(&self) -> u128 {
        self.observation
    }

    fn is_terminal(&self) -> bool {
        self.loaded.kinds[self.agent_index()] == KIND_EXIT
    }
}

#[cfg(test)]
mod tests;
