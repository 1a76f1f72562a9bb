//! The agent's egocentric 5×5 view, computed as MiniGrid's `gen_obs` does, and its packing.
//!
//! **Indexing.** A [`View`] is MiniGrid's `obs['image']` for `agent_view_size = 5`:
//! `view[i][j]` is the `(object, colour, state)` triple at view column `i` (0 = leftmost from
//! the agent's point of view, 4 = rightmost) and view row `j` (0 = farthest ahead, 4 = the
//! agent's own row). The agent is at `view[2][4]`, facing towards `view[2][0]`. This is the
//! axis order of MiniGrid's numpy image (`image[i, j, :]`, i the view's x).
//!
//! **Geometry.** MiniGrid slices the grid around the agent and rotates the slice left
//! `agent_dir + 1` times; the result is the same as mapping view cell `(i, j)` to the world
//! cell `agent + (4 − j)·forward + (i − 2)·right`, with `forward = DIR_TO_VEC[dir]` and
//! `right = (−forward.y, forward.x)`. Cells outside the grid read as walls.
//!
//! **Occlusion** is MiniGrid's `Grid.process_vis` from the agent's cell: rows are swept from
//! the agent's row outwards; a visible cell that is not a wall or a closed/locked door makes
//! its side neighbour and the cells above visible. Cells left invisible encode as unseen
//! `(0, 0, 0)`. Then the agent's cell shows the carried key, or empty.
//!
//! **Packing.** [`pack`] maps each triple through [`triple_code`] (5 bits, 28 codes) and
//! stores cell `(i, j)` at bits `5·(5i + j) .. 5·(5i + j) + 5` of a `u128` (125 bits used).
//! The packing is lossless; [`unpack`] inverts it. A packed view is never 0 (the agent's own
//! cell is always seen, and is empty or a key, never code 0), which the observation cache uses
//! as its "not computed" mark.

use super::grid::{code_triple, triple_code, Triple, CODE_COUNT, EMPTY, OBJECT_KEY, UNSEEN};

/// MiniGrid's `agent_view_size` for the dissertation's agent.
pub const VIEW_SIZE: usize = 5;

/// A view as MiniGrid's image: `view[i][j]`, see the module documentation.
pub type View = [[Triple; VIEW_SIZE]; VIEW_SIZE];

/// The view column and row of the agent.
const AGENT_IN_VIEW: (usize, usize) = (VIEW_SIZE / 2, VIEW_SIZE - 1);

/// What the view needs to know about one world cell: its triple and whether it hides what is behind.
pub trait WorldCells {
    /// The triple at `(x, y)` (walls outside the grid).
    fn triple_at(&self, x: isize, y: isize) -> Triple;
}

/// True if a cell with this triple blocks the view (a wall, or a door that is not open).
fn hides_what_is_behind(triple: Triple) -> bool {
    use super::grid::{DOOR_OPEN, OBJECT_DOOR, OBJECT_WALL};
    triple[0] == OBJECT_WALL || (triple[0] == OBJECT_DOOR && triple[2] != DOOR_OPEN)
}

/// The view of an agent at `agent` facing `direction` (MiniGrid's 0 right, 1 down, 2 left,
/// 3 up) holding `carried` (the triple of the carried object).
pub fn compute_view(
    world: &impl WorldCells,
    agent: (usize, usize),
    direction: u8,
    carried: Option<Triple>,
) -> View {
    let (forward_x, forward_y) = super::layout::DIRECTION_VECTORS[direction as usize];
    let (right_x, right_y) = (-forward_y, forward_x);
    let mut grid = [[UNSEEN; VIEW_SIZE]; VIEW_SIZE];
    for (i, column) in grid.iter_mut().enumerate() {
        for (j, cell) in column.iter_mut().enumerate() {
            let ahead = (VIEW_SIZE - 1 - j) as isize;
            let side = i as isize - (VIEW_SIZE / 2) as isize;
            let x = agent.0 as isize + ahead * forward_x + side * right_x;
            let y = agent.1 as isize + ahead * forward_y + side * right_y;
            *cell = world.triple_at(x, y);
        }
    }
    let visible = process_vis(&grid);
    grid[AGENT_IN_VIEW.0][AGENT_IN_VIEW.1] = carried.unwrap_or(EMPTY);
    for i in 0..VIEW_SIZE {
        for j in 0..VIEW_SIZE {
            if !visible[i][j] {
                grid[i][j] = UNSEEN;
            }
        }
    }
    grid
}

/// MiniGrid's `Grid.process_vis(agent_pos=(2, 4))`: which view cells the agent sees.
fn process_vis(grid: &View) -> [[bool; VIEW_SIZE]; VIEW_SIZE] {
    let mut mask = [[false; VIEW_SIZE]; VIEW_SIZE];
    mask[AGENT_IN_VIEW.0][AGENT_IN_VIEW.1] = true;
    for j in (0..VIEW_SIZE).rev() {
        for i in 0..VIEW_SIZE - 1 {
            if !mask[i][j] || hides_what_is_behind(grid[i][j]) {
                continue;
            }
            mask[i + 1][j] = true;
            if j > 0 {
                mask[i + 1][j - 1] = true;
                mask[i][j - 1] = true;
            }
        }
        for i in (1..VIEW_SIZE).rev() {
            if !mask[i][j] || hides_what_is_behind(grid[i][j]) {
                continue;
            }
            mask[i - 1][j] = true;
            if j > 0 {
                mask[i - 1][j - 1] = true;
                mask[i][j - 1] = true;
            }
        }
    }
    mask
}

/// Packs a view into a `u128` (see the module documentation). Panics on a triple that cannot
/// occur in KeyCorridor.
pub fn pack(view: &View) -> u128 {
    let mut packed = 0u128;
    for (i, column) in view.iter().enumerate() {
        for (j, &triple) in column.iter().enumerate() {
            let code = triple_code(triple)
                .unwrap_or_else(|| panic!("triple {triple:?} cannot occur in a KeyCorridor view"));
            packed |= (code as u128) << (5 * (VIEW_SIZE * i + j));
        }
    }
    packed
}

/// The view packed by [`pack`].
pub fn unpack(packed: u128) -> View {
    let mut view = [[UNSEEN; VIEW_SIZE]; VIEW_SIZE];
    for (i, column) in view.iter_mut().enumerate() {
        for (j, triple) in column.iter_mut().enumerate() {
            *triple = code_triple(((packed >> (5 * (VIEW_SIZE * i + j))) & 0x1F) as u8);
        }
    }
    view
}

/// True if `packed` is a value [`pack`] can give: nothing above bit 125, every cell's code
/// below [`CODE_COUNT`], and the agent's own cell empty or a key (so never 0).
pub fn is_packed_view(packed: u128) -> bool {
    let cells = VIEW_SIZE * VIEW_SIZE;
    if packed >> (5 * cells) != 0 {
        return false;
    }
    let code_at = |cell: usize| ((packed >> (5 * cell)) & 0x1F) as u8;
    if !(0..cells).all(|cell| code_at(cell) < CODE_COUNT) {
        return false;
    }
    let agent = code_triple(code_at(VIEW_SIZE * AGENT_IN_VIEW.0 + AGENT_IN_VIEW.1));
    agent == EMPTY || agent[0] == OBJECT_KEY
}

#[cfg(test)]
mod tests {
    use super::super::grid::{door_triple, key_triple, Colour, DoorState, EXIT, WALL};
    use super::*;

    /// A hand-drawn world: `#` wall, `.` empty, `D` closed door, `O` open door, `L` locked
    /// door (all red), `k` blue key, `G` exit.
    struct Drawn(Vec<&'static [u8]>);

    impl WorldCells for Drawn {
        fn triple_at(&self, x: isize, y: isize) -> Triple {
            let row = match usize::try_from(y).ok().and_then(|y| self.0.get(y)) {
                Some(row) => row,
                None => return WALL,
            };
            match usize::try_from(x).ok().and_then(|x| row.get(x)) {
                Some(b'.') => EMPTY,
                Some(b'D') => door_triple(Colour::Red, DoorState::Closed),
                Some(b'O') => door_triple(Colour::Red, DoorState::Open),
                Some(b'L') => door_triple(Colour::Red, DoorState::Locked),
                Some(b'k') => key_triple(Colour::Blue),
                Some(b'G') => EXIT,
                _ => WALL,
            }
        }
    }

    fn open_room() -> Drawn {
        Drawn(vec![
            b"###########",
            b"#.........#",
            b"#....k....#",
            b"#.........#",
            b"#...G.....#",
            b"#.........#",
            b"#.........#",
            b"###########",
        ])
    }

    #[test]
    fn each_direction_puts_the_cell_ahead_above_the_agent() {
        let world = open_room();
        // Agent at (5, 4); the key is at (5, 2), the exit at (4, 4).
        let up = compute_view(&world, (5, 4), 3, None);
        assert_eq!(
            up[2][2],
            key_triple(Colour::Blue),
            "two ahead when facing up"
        );
        assert_eq!(up[1][4], EXIT, "one to the left when facing up");
        let down = compute_view(&world, (5, 4), 1, None);
        assert_eq!(down[3][4], EXIT, "to the right when facing down");
        let right = compute_view(&world, (5, 4), 0, None);
        assert_eq!(
            right[0][4],
            key_triple(Colour::Blue),
            "two to the left when facing right"
        );
        let left = compute_view(&world, (5, 4), 2, None);
        assert_eq!(left[2][3], EXIT, "straight ahead when facing left");
        assert_eq!(
            left[4][4],
            key_triple(Colour::Blue),
            "two to the right when facing left"
        );
        for view in [up, down, right, left] {
            assert_eq!(
                view[2][4], EMPTY,
                "the agent's own cell shows nothing carried"
            );
        }
    }

    #[test]
    fn walls_hide_what_lies_behind_them_and_outside_the_grid_is_wall() {
        let world = Drawn(vec![
            b"#######", b"#..k..#", b"#######", b"#.....#", b"#.....#", b"#######",
        ]);
        // Agent at (3, 4) facing up: the wall row y = 2 is two ahead, the key behind it.
        let view = compute_view(&world, (3, 4), 3, None);
        assert_eq!(view[2][2], WALL);
        assert_eq!(view[2][1], UNSEEN, "the key behind the wall is not seen");
        assert_eq!(view[2][0], UNSEEN);
        // Facing down from (3, 4): the bottom wall, then outside the grid (unseen behind it).
        let view = compute_view(&world, (3, 4), 1, None);
        assert_eq!(view[2][3], WALL);
        assert_eq!(view[2][2], UNSEEN);
    }

    #[test]
    fn closed_and_locked_doors_occlude_and_open_doors_do_not() {
        for (door, seen_behind) in [(b'D', false), (b'L', false), (b'O', true)] {
            let mut middle = *b"###.###";
            middle[3] = door;
            let rows: Vec<&'static [u8]> = vec![
                b"#######",
                b"#k....#",
                Box::leak(Box::new(middle)),
                b"#.....#",
                b"#.....#",
                b"#######",
            ];
            let view = compute_view(&Drawn(rows), (3, 4), 3, None);
            assert_eq!(view[2][2][0], super::super::grid::OBJECT_DOOR);
            let behind = view[2][1];
            if seen_behind {
                assert_eq!(behind, EMPTY, "an open door is seen through");
                assert_eq!(view[2][0], WALL);
            } else {
                assert_eq!(behind, UNSEEN, "door {} hides what is behind", door as char);
            }
        }
    }

    #[test]
    fn the_carried_key_shows_in_the_agents_cell() {
        let view = compute_view(&open_room(), (2, 5), 0, Some(key_triple(Colour::Yellow)));
        assert_eq!(view[2][4], key_triple(Colour::Yellow));
    }

    #[test]
    fn packing_round_trips_and_is_never_zero() {
        let world = open_room();
        for x in 1..10 {
            for y in 1..7 {
                for direction in 0..4 {
                    for carried in [None, Some(key_triple(Colour::Green))] {
                        let view = compute_view(&world, (x, y), direction, carried);
                        let packed = pack(&view);
                        assert_ne!(packed, 0);
                        assert!(packed < 1u128 << 125);
                        assert_eq!(unpack(packed), view);
                        assert!(is_packed_view(packed));
                    }
                }
            }
        }
    }

    #[test]
    fn values_pack_cannot_give_are_not_packed_views() {
        let agent_cell = 5 * (VIEW_SIZE * AGENT_IN_VIEW.0 + AGENT_IN_VIEW.1);
        let empty_agent = 1u128 << agent_cell;
        assert!(is_packed_view(empty_agent));
        // Nothing at all (the agent's cell unseen), a bit above the 25 cells, a code ≥ 28, and
        // a wall where the agent stands.
        assert!(!is_packed_view(0));
        assert!(!is_packed_view(empty_agent | 1 << 125));
        assert!(!is_packed_view(empty_agent | 30));
        assert!(!is_packed_view(2u128 << agent_cell));
    }
}
