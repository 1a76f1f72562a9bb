//! A KeyCorridor layout and its generation by MiniGrid's `RoomGrid`/`KeyCorridor` rules.
//!
//! Coordinates are MiniGrid's: `(x, y)` with x to the right and y downwards, `(0, 0)` the
//! top-left corner. A [`Layout`] is the static part of an episode's start: walls, doors with
//! their initial states, the exit, the key and the agent's start. What changes during an
//! episode (agent, door states, whether the key is carried) lives in the environment's state.
//!
//! [`generate_layout`] follows `minigrid/core/roomgrid.py` and `minigrid/envs/keycorridor.py`
//! step by step, drawing from our own [`Rng`] (so it does not match Python seed for seed):
//! 1. a 3 × `num_rows` grid of rooms of side `room_size`, neighbours sharing walls; for each
//!    room (row by row) a random door position on its right wall and on its bottom wall;
//! 2. the walls between the middle-column rooms are removed (the corridor);
//! 3. a locked door of a random colour on the left wall of a random right-hand room;
//! 4. the exit (MiniGrid's ball) at a random free cell of that room, and a key of the door's
//!    colour in a random left-hand room, both at Manhattan distance ≥ 2 from the middle room's
//!    centre (MiniGrid's `reject_next_to` against the provisional agent position);
//! 5. the agent at a random free cell of the middle room with a random direction, redrawn
//!    until the cell in front is empty or a wall;
//! 6. closed, unlocked doors of random colours at random door positions (never into the
//!    locked room) until every room is reachable from the agent's room (`connect_all`).

use super::grid::{Colour, DoorState};
use crate::rng::Rng;

/// A grid position `(x, y)`, MiniGrid's convention.
pub type Position = (usize, usize);

/// The static content of a cell (the key is kept apart: it moves when picked up).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cell {
    Empty,
    Wall,
    /// The dissertation's exit (MiniGrid's `Goal`).
    Exit,
    /// The door with this index into [`Layout::doors`].
    Door(u8),
}

/// A door: where it is, its colour and its state at the start of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Door {
    pub position: Position,
    pub colour: Colour,
    pub initial_state: DoorState,
}

/// The one key of a layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Key {
    pub colour: Colour,
    /// Where it lies at the start; `None` if the agent carries it from the start.
    pub position: Option<Position>,
}

/// Most doors a layout may have (door states are kept in a `u32` bit set).
pub const MAX_DOORS: usize = 32;

/// The static description of a KeyCorridor episode start.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Layout {
    pub width: usize,
    pub height: usize,
    /// Row-major by y: the cell at `(x, y)` is `cells[y * width + x]`.
    pub cells: Vec<Cell>,
    pub doors: Vec<Door>,
    pub key: Option<Key>,
    pub agent_start: Position,
    /// MiniGrid's direction: 0 right (+x), 1 down (+y), 2 left, 3 up.
    pub agent_start_direction: u8,
}

/// MiniGrid's `DIR_TO_VEC`: the step of moving forward in each direction.
pub const DIRECTION_VECTORS: [(isize, isize); 4] = [(1, 0), (0, 1), (-1, 0), (0, -1)];

impl Layout {
    /// The cell at `position`; outside the grid reads as a wall (as MiniGrid's `slice` does).
    pub fn cell(&self, x: isize, y: isize) -> Cell {
        if x < 0 || y < 0 || x as usize >= self.width || y as usize >= self.height {
            return Cell::Wall;
        }
        self.cells[y as usize * self.width + x as usize]
    }

    /// The position of the exit cell, if the layout has one.
    pub fn exit_position(&self) -> Option<Position> {
        let index = self.cells.iter().position(|&cell| cell == Cell::Exit)?;
        Some((index % self.width, index / self.width))
    }

    fn set(&mut self, position: Position, cell: Cell) {
        self.cells[position.1 * self.width + position.0] = cell;
    }
}

/// Which rooms a room is joined to, and where its doors would go (order right, down, left, up).
#[derive(Debug, Clone, Default)]
struct Room {
    top: Position,
    door_positions: [Option<Position>; 4],
    neighbours: [Option<(usize, usize)>; 4],
    /// A door or an opening joins the room to its neighbour on that side.
    connected: [bool; 4],
    locked: bool,
}

/// The room column of the right-hand rooms, MiniGrid's `i = 2`.
const RIGHT_COLUMN: usize = 2;
/// The room column of the corridor.
const MIDDLE_COLUMN: usize = 1;
/// The room column of the left-hand rooms.
const LEFT_COLUMN: usize = 0;
/// KeyCorridor always has three room columns.
const COLUMNS: usize = 3;

struct Generator {
    rng: Rng,
    room_size: usize,
    rows: usize,
    rooms: Vec<Vec<Room>>,
    layout: Layout,
}

/// Generates a layout of `num_rows` rows of rooms of side `room_size` from `seed`.
///
/// Panics if `room_size < 3` or `num_rows` is 0 or above 8 (more than [`MAX_DOORS`] doors).
pub fn generate_layout(room_size: usize, num_rows: usize, seed: u64) -> Layout {
    assert!(
        room_size >= 3,
        "room size {room_size} is below MiniGrid's minimum of 3"
    );
    assert!(
        (1..=8).contains(&num_rows),
        "num_rows {num_rows} is outside 1..=8"
    );
    let width = (room_size - 1) * COLUMNS + 1;
    let height = (room_size - 1) * num_rows + 1;
    let layout = Layout {
        width,
        height,
        cells: vec![Cell::Empty; width * height],
        doors: Vec::new(),
        key: None,
        agent_start: (0, 0),
        agent_start_direction: 0,
    };
    let mut generator = Generator {
        rng: Rng::new(seed),
        room_size,
        rows: num_rows,
        rooms: Vec::new(),
        layout,
    };
    generator.build_rooms();
    for row in 1..num_rows {
        generator.remove_top_wall(MIDDLE_COLUMN, row);
    }
    let locked_row = generator.rand_int(0, num_rows);
    let door_colour = generator.rand_colour();
    generator.add_door(RIGHT_COLUMN, locked_row, 2, door_colour, DoorState::Locked);
    let provisional_agent = (
        MIDDLE_COLUMN * (room_size - 1) + room_size / 2,
        (num_rows / 2) * (room_size - 1) + room_size / 2,
    );
    let exit = generator.place_in_room(RIGHT_COLUMN, locked_row, provisional_agent);
    generator.layout.set(exit, Cell::Exit);
    let key_row = generator.rand_int(0, num_rows);
    let key = generator.place_in_room(LEFT_COLUMN, key_row, provisional_agent);
    generator.layout.key = Some(Key {
        colour: door_colour,
        position: Some(key),
    });
    generator.place_agent(MIDDLE_COLUMN, num_rows / 2);
    generator.connect_all();
    generator.layout
}

impl Generator {
    /// MiniGrid's `_rand_int(low, high)`: uniform in `low..high`.
    fn rand_int(&mut self, low: usize, high: usize) -> usize {
        low + self.rng.below(high - low)
    }

    fn rand_colour(&mut self) -> Colour {
        Colour::ALL[self.rng.below(Colour::ALL.len())]
    }

    /// Walls around every room and the random door positions (`RoomGrid._gen_grid`).
    fn build_rooms(&mut self) {
        let step = self.room_size - 1;
        for row in 0..self.rows {
            let mut room_row = Vec::new();
            for column in 0..COLUMNS {
                let top = (column * step, row * step);
                self.wall_rect(top);
                room_row.push(Room {
                    top,
                    ..Room::default()
                });
            }
            self.rooms.push(room_row);
        }
        for row in 0..self.rows {
            for column in 0..COLUMNS {
                let (left, top) = self.rooms[row][column].top;
                let (x_low, y_low) = (left + 1, top + 1);
                let (x_max, y_max) = (left + step, top + step);
                if column < COLUMNS - 1 {
                    let y = self.rand_int(y_low, y_max);
                    let room = &mut self.rooms[row][column];
                    room.neighbours[0] = Some((column + 1, row));
                    room.door_positions[0] = Some((x_max, y));
                }
                if row < self.rows - 1 {
                    let x = self.rand_int(x_low, x_max);
                    let room = &mut self.rooms[row][column];
                    room.neighbours[1] = Some((column, row + 1));
                    room.door_positions[1] = Some((x, y_max));
                }
                if column > 0 {
                    let shared = self.rooms[row][column - 1].door_positions[0];
                    let room = &mut self.rooms[row][column];
                    room.neighbours[2] = Some((column - 1, row));
                    room.door_positions[2] = shared;
                }
                if row > 0 {
                    let shared = self.rooms[row - 1][column].door_positions[1];
                    let room = &mut self.rooms[row][column];
                    room.neighbours[3] = Some((column, row - 1));
                    room.door_positions[3] = shared;
                }
            }
        }
    }

    fn wall_rect(&mut self, (left, top): Position) {
        let size = self.room_size;
        for offset in 0..size {
            self.layout.set((left + offset, top), Cell::Wall);
            self.layout.set((left + offset, top + size - 1), Cell::Wall);
            self.layout.set((left, top + offset), Cell::Wall);
            self.layout.set((left + size - 1, top + offset), Cell::Wall);
        }
    }

    /// `RoomGrid.remove_wall(i, j, 3)`: opens the wall above room `(column, row)`.
    fn remove_top_wall(&mut self, column: usize, row: usize) {
        let (left, top) = self.rooms[row][column].top;
        for offset in 1..self.room_size - 1 {
            self.layout.set((left + offset, top), Cell::Empty);
        }
        self.rooms[row][column].connected[3] = true;
        self.rooms[row - 1][column].connected[1] = true;
    }

    /// `RoomGrid.add_door`: a door on side `side` of room `(column, row)`.
    fn add_door(
        &mut self,
        column: usize,
        row: usize,
        side: usize,
        colour: Colour,
        state: DoorState,
    ) {
        let room = &self.rooms[row][column];
        let position = room.door_positions[side].expect("a door needs a neighbour on that side");
        let (neighbour_column, neighbour_row) = room.neighbours[side].expect("neighbour exists");
        assert!(!room.connected[side], "door already exists");
        let index = self.layout.doors.len() as u8;
        self.layout.doors.push(Door {
            position,
            colour,
            initial_state: state,
        });
        self.layout.set(position, Cell::Door(index));
        let room = &mut self.rooms[row][column];
        room.locked = state == DoorState::Locked;
        room.connected[side] = true;
        self.rooms[neighbour_row][neighbour_column].connected[(side + 2) % 4] = true;
    }

    /// True if nothing (wall, door, exit, key) occupies `position`.
    fn is_free(&self, position: Position) -> bool {
        let key_here = self.layout.key.and_then(|key| key.position) == Some(position);
        self.layout.cell(position.0 as isize, position.1 as isize) == Cell::Empty && !key_here
    }

    /// A uniform cell of the rectangle of room `(column, row)`, walls included (`place_obj`).
    fn random_cell_of_room(&mut self, column: usize, row: usize) -> Position {
        let (left, top) = self.rooms[row][column].top;
        let right = (left + self.room_size).min(self.layout.width);
        let bottom = (top + self.room_size).min(self.layout.height);
        (self.rand_int(left, right), self.rand_int(top, bottom))
    }

    /// `RoomGrid.place_in_room` with `reject_next_to`: a free cell at distance ≥ 2 from `agent`.
    fn place_in_room(&mut self, column: usize, row: usize, agent: Position) -> Position {
        loop {
            let position = self.random_cell_of_room(column, row);
            let distance = position.0.abs_diff(agent.0) + position.1.abs_diff(agent.1);
            if self.is_free(position) && distance >= 2 {
                return position;
            }
        }
    }

    /// `RoomGrid.place_agent`: a free cell and direction with an empty cell or a wall in front.
    fn place_agent(&mut self, column: usize, row: usize) {
        loop {
            let position = self.random_cell_of_room(column, row);
            if !self.is_free(position) {
                continue;
            }
            let direction = self.rand_int(0, 4);
            let (dx, dy) = DIRECTION_VECTORS[direction];
            let front = (
                (position.0 as isize + dx) as usize,
                (position.1 as isize + dy) as usize,
            );
            let front_cell = self.layout.cell(front.0 as isize, front.1 as isize);
            if self.is_free(front) || front_cell == Cell::Wall {
                self.layout.agent_start = position;
                self.layout.agent_start_direction = direction as u8;
                return;
            }
        }
    }

    /// Rooms reachable from `start` through doors and openings (locked doors count).
    fn reachable_rooms(&self, start: (usize, usize)) -> usize {
        let mut seen = vec![vec![false; COLUMNS]; self.rows];
        let mut stack = vec![start];
        let mut count = 0;
        while let Some((column, row)) = stack.pop() {
            if seen[row][column] {
                continue;
            }
            seen[row][column] = true;
            count += 1;
            let room = &self.rooms[row][column];
            for side in 0..4 {
                if room.connected[side] {
                    stack.push(room.neighbours[side].expect("connected sides have neighbours"));
                }
            }
        }
        count
    }

    /// `RoomGrid.connect_all`: closed doors at random until every room is reachable.
    fn connect_all(&mut self) {
        let step = self.room_size - 1;
        let (x, y) = self.layout.agent_start;
        let start = (x / step, (y / step).min(self.rows - 1));
        while self.reachable_rooms(start) < self.rows * COLUMNS {
            let column = self.rand_int(0, COLUMNS);
            let row = self.rand_int(0, self.rows);
            let side = self.rand_int(0, 4);
            let room = &self.rooms[row][column];
            if room.door_positions[side].is_none() || room.connected[side] {
                continue;
            }
            let (neighbour_column, neighbour_row) =
                room.neighbours[side].expect("neighbour exists");
            if room.locked || self.rooms[neighbour_row][neighbour_column].locked {
                continue;
            }
            let colour = self.rand_colour();
            self.add_door(column, row, side, colour, DoorState::Closed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CLASSES: [(usize, usize); 8] = [
        (3, 1),
        (3, 2),
        (3, 3),
        (4, 1),
        (4, 2),
        (4, 3),
        (5, 3),
        (6, 3),
    ];

    fn room_of(position: Position, room_size: usize) -> (usize, usize) {
        (position.0 / (room_size - 1), position.1 / (room_size - 1))
    }

    fn strictly_inside_room(
        position: Position,
        room_size: usize,
        column: usize,
        row: usize,
    ) -> bool {
        let step = room_size - 1;
        let (left, top) = (column * step, row * step);
        position.0 > left && position.0 < left + step && position.1 > top && position.1 < top + step
    }

    #[test]
    fn grid_has_minigrid_size_and_outer_walls() {
        for (room_size, rows) in CLASSES {
            let layout = generate_layout(room_size, rows, 7);
            assert_eq!(layout.width, (room_size - 1) * 3 + 1);
            assert_eq!(layout.height, (room_size - 1) * rows + 1);
            for x in 0..layout.width {
                assert_eq!(layout.cell(x as isize, 0), Cell::Wall);
                assert_eq!(
                    layout.cell(x as isize, layout.height as isize - 1),
                    Cell::Wall
                );
            }
            for y in 0..layout.height {
                assert_eq!(layout.cell(0, y as isize), Cell::Wall);
                assert_eq!(
                    layout.cell(layout.width as isize - 1, y as isize),
                    Cell::Wall
                );
            }
        }
    }

    #[test]
    fn locked_door_key_exit_and_agent_follow_keycorridor_rules() {
        for (room_size, rows) in CLASSES {
            for seed in 0..50 {
                let layout = generate_layout(room_size, rows, seed);
                let step = room_size - 1;
                let locked: Vec<&Door> = layout
                    .doors
                    .iter()
                    .filter(|door| door.initial_state == DoorState::Locked)
                    .collect();
                assert_eq!(locked.len(), 1, "exactly one locked door");
                let door = locked[0];
                // On the left wall of a right-hand room, i.e. the wall x = 2·(s−1).
                assert_eq!(door.position.0, 2 * step);
                assert!(
                    !door.position.1.is_multiple_of(step),
                    "a door is never in a wall corner"
                );
                let locked_row = door.position.1 / step;

                let exit = layout.exit_position().expect("an exit");
                assert!(
                    strictly_inside_room(exit, room_size, 2, locked_row),
                    "exit in the locked room"
                );

                let key = layout.key.expect("a key");
                assert_eq!(key.colour, door.colour, "key of the locked door's colour");
                let key_position = key.position.expect("the key lies in the grid");
                let (key_column, key_row) = room_of(key_position, room_size);
                assert_eq!(key_column, 0, "key in a left-hand room");
                assert!(strictly_inside_room(key_position, room_size, 0, key_row));

                let (agent_x, agent_y) = layout.agent_start;
                assert!(
                    agent_x > step && agent_x < 2 * step,
                    "agent in the middle column"
                );
                let middle_row = rows / 2;
                assert!(agent_y >= middle_row * step && agent_y <= (middle_row + 1) * step);
                assert_eq!(layout.cell(agent_x as isize, agent_y as isize), Cell::Empty);
                // No other door leads into the locked room.
                let (left, top, bottom) = (2 * step, locked_row * step, (locked_row + 1) * step);
                for other in layout
                    .doors
                    .iter()
                    .filter(|other| other.position != door.position)
                {
                    let (x, y) = other.position;
                    let on_left_wall = x == left && (top..=bottom).contains(&y);
                    let on_top_or_bottom_wall = x > left && (y == top || y == bottom);
                    assert!(
                        !on_left_wall && !on_top_or_bottom_wall,
                        "door {other:?} into the locked room"
                    );
                }
            }
        }
    }

    #[test]
    fn agent_starts_facing_no_object_unless_a_connecting_door_came_later() {
        // MiniGrid checks the front cell before connect_all; only a door added afterwards
        // may stand in front of the agent.
        for seed in 0..200 {
            let layout = generate_layout(4, 3, seed);
            let (dx, dy) = DIRECTION_VECTORS[layout.agent_start_direction as usize];
            let front = (
                layout.agent_start.0 as isize + dx,
                layout.agent_start.1 as isize + dy,
            );
            match layout.cell(front.0, front.1) {
                Cell::Empty | Cell::Wall => {}
                Cell::Door(index) => {
                    assert_eq!(
                        layout.doors[index as usize].initial_state,
                        DoorState::Closed
                    )
                }
                Cell::Exit => panic!("agent faces the exit at start"),
            }
            let key = layout.key.and_then(|key| key.position);
            assert_ne!(key, Some((front.0 as usize, front.1 as usize)));
        }
    }

    #[test]
    fn same_seed_same_layout_and_seeds_differ() {
        assert_eq!(generate_layout(4, 3, 11), generate_layout(4, 3, 11));
        let distinct: std::collections::HashSet<Layout> =
            (0..20).map(|seed| generate_layout(4, 3, seed)).collect();
        assert!(
            distinct.len() > 15,
            "only {} distinct layouts of 20",
            distinct.len()
        );
    }

    #[test]
    fn out_of_grid_reads_as_wall() {
        let layout = generate_layout(3, 1, 0);
        assert_eq!(layout.cell(-1, 0), Cell::Wall);
        assert_eq!(layout.cell(0, 99), Cell::Wall);
    }
}
