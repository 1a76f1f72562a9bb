//! Exchange of layouts with Python MiniGrid, in the encoding of MiniGrid's `Grid.encode()`.
//!
//! **Grid encoding.** `Grid.encode()` returns a numpy array of shape `(width, height, 3)`;
//! flattened in numpy's (C) order, cell `(x, y)`'s triple is at `grid[(x * height + y) * 3 ..]`.
//! This is the order of `env.grid.encode().flatten().tolist()` (or `.tobytes()`). The agent is
//! not part of it: its position, direction (0 right, 1 down, 2 left, 3 up) and carried object
//! come apart, as in MiniGrid's `agent_pos`, `agent_dir` and `carrying`.
//!
//! Accepted cells are the ones of the dissertation's KeyCorridor: empty `(1,0,0)`, grey wall
//! `(2,5,0)`, doors `(4,c,s)`, keys `(5,c,0)` and the exit as MiniGrid's green goal `(8,1,0)`.
//! MiniGrid's own KeyCorridor places a ball instead of an exit; replace it by a `Goal` (as
//! `bench/make_minigrid_fixtures.py` does) before exporting. A layout must have exactly one
//! exit, at most one key (counting a carried one) and at most [`MAX_DOORS`] doors; the agent
//! must stand on an empty cell or an open door.

use super::grid::{
    Colour, DoorState, Triple, DOOR_CLOSED, DOOR_LOCKED, DOOR_OPEN, EMPTY, EXIT, OBJECT_BALL,
    OBJECT_DOOR, OBJECT_KEY, WALL,
};
use super::layout::{Cell, Door, Key, Layout, MAX_DOORS};
use super::{KeyCorridor, KeyCorridorConfig};

/// Why a MiniGrid encoding cannot be imported.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyCorridorExchangeError {
    #[error("grid has {actual} values, expected width {width} × height {height} × 3 = {expected}")]
    GridLength {
        width: usize,
        height: usize,
        expected: usize,
        actual: usize,
    },
    #[error("cell ({x}, {y}) holds MiniGrid's ball {triple:?}: replace it by a Goal, the dissertation's exit")]
    Ball { x: usize, y: usize, triple: Triple },
    #[error("cell ({x}, {y}) holds {triple:?}, which is not an empty cell, grey wall, door, key or green goal")]
    UnsupportedCell { x: usize, y: usize, triple: Triple },
    #[error("the layout has {count} exits (goal cells), expected exactly 1")]
    ExitCount { count: usize },
    #[error("the layout has {count} keys counting a carried one, at most 1 is supported")]
    KeyCount { count: usize },
    #[error("the layout has {count} doors, at most {MAX_DOORS} are supported")]
    TooManyDoors { count: usize },
    #[error("agent position ({x}, {y}) is outside the {width} × {height} grid")]
    AgentOutsideGrid {
        x: usize,
        y: usize,
        width: usize,
        height: usize,
    },
    #[error(
        "agent stands on ({x}, {y}) holding {triple:?}; it must be an empty cell or an open door"
    )]
    AgentOnOccupiedCell { x: usize, y: usize, triple: Triple },
    #[error("agent direction {0} is not one of MiniGrid's 0 (right), 1 (down), 2 (left), 3 (up)")]
    Direction(u8),
}

/// Builds an environment over the MiniGrid layout `grid` (see the module documentation for
/// the order). `carrying` is the colour of a key the agent holds. The environment's `reset`
/// restores this layout whatever the seed; `config.max_steps` is its step cap.
pub fn from_minigrid_encoding(
    width: usize,
    height: usize,
    grid: &[u8],
    agent_pos: (usize, usize),
    agent_dir: u8,
    carrying: Option<Colour>,
    config: KeyCorridorConfig,
) -> Result<KeyCorridor, KeyCorridorExchangeError> {
    let expected = width * height * 3;
    if grid.len() != expected {
        return Err(KeyCorridorExchangeError::GridLength {
            width,
            height,
            expected,
            actual: grid.len(),
        });
    }
    if agent_dir > 3 {
        return Err(KeyCorridorExchangeError::Direction(agent_dir));
    }
    let (agent_x, agent_y) = agent_pos;
    if agent_x >= width || agent_y >= height {
        return Err(KeyCorridorExchangeError::AgentOutsideGrid {
            x: agent_x,
            y: agent_y,
            width,
            height,
        });
    }
    let door_count = grid.chunks(3).filter(|cell| cell[0] == OBJECT_DOOR).count();
    if door_count > MAX_DOORS {
        return Err(KeyCorridorExchangeError::TooManyDoors { count: door_count });
    }
    let mut cells = vec![Cell::Empty; width * height];
    let mut doors = Vec::new();
    let mut keys: Vec<Key> = carrying
        .map(|colour| Key {
            colour,
            position: None,
        })
        .into_iter()
        .collect();
    let mut exits = 0;
    for x in 0..width {
        for y in 0..height {
            let offset = (x * height + y) * 3;
            let triple: Triple = [grid[offset], grid[offset + 1], grid[offset + 2]];
            let cell = &mut cells[y * width + x];
            match triple {
                EMPTY => {}
                WALL => *cell = Cell::Wall,
                EXIT => {
                    *cell = Cell::Exit;
                    exits += 1;
                }
                [OBJECT_KEY, colour, 0] if Colour::from_id(colour).is_some() => keys.push(Key {
                    colour: Colour::from_id(colour).expect("checked"),
                    position: Some((x, y)),
                }),
                [OBJECT_DOOR, colour, state] if Colour::from_id(colour).is_some() && state <= 2 => {
                    *cell = Cell::Door(doors.len() as u8);
                    doors.push(Door {
                        position: (x, y),
                        colour: Colour::from_id(colour).expect("checked"),
                        initial_state: match state {
                            DOOR_OPEN => DoorState::Open,
                            DOOR_CLOSED => DoorState::Closed,
                            DOOR_LOCKED => DoorState::Locked,
                            _ => unreachable!("state checked above"),
                        },
                    });
                }
                [OBJECT_BALL, _, _] => return Err(KeyCorridorExchangeError::Ball { x, y, triple }),
                _ => return Err(KeyCorridorExchangeError::UnsupportedCell { x, y, triple }),
            }
        }
    }
    if exits != 1 {
        return Err(KeyCorridorExchangeError::ExitCount { count: exits });
    }
    if keys.len() > 1 {
        return Err(KeyCorridorExchangeError::KeyCount { count: keys.len() });
    }
    let agent_offset = (agent_x * height + agent_y) * 3;
    let under_agent: Triple = [
        grid[agent_offset],
        grid[agent_offset + 1],
        grid[agent_offset + 2],
    ];
    let on_open_door = under_agent[0] == OBJECT_DOOR && under_agent[2] == DOOR_OPEN;
    if under_agent != EMPTY && !on_open_door {
        return Err(KeyCorridorExchangeError::AgentOnOccupiedCell {
            x: agent_x,
            y: agent_y,
            triple: under_agent,
        });
    }
    let layout = Layout {
        width,
        height,
        cells,
        doors,
        key: keys.pop(),
        agent_start: agent_pos,
        agent_start_direction: agent_dir,
    };
    Ok(KeyCorridor::from_layout(config, layout))
}

/// The current grid of `env` as MiniGrid's `Grid.encode()` (flattened, see the module
/// documentation), the agent's position and its direction. The carried key is
/// [`KeyCorridor::carried_key`].
pub fn to_minigrid_encoding(env: &KeyCorridor) -> (Vec<u8>, (usize, usize), u8) {
    let layout = env.layout();
    let state = env.current();
    let world = super::CurrentWorld { layout, state };
    let mut grid = Vec::with_capacity(layout.width * layout.height * 3);
    for x in 0..layout.width {
        for y in 0..layout.height {
            grid.extend_from_slice(&world.triple_at_cell(x as isize, y as isize));
        }
    }
    (grid, state.agent, state.direction)
}

#[cfg(test)]
mod tests {
    use super::super::ACTION_NAMES;
    use super::*;
    use crate::env::Environment;
    use serde::Deserialize;
    use std::path::PathBuf;

    /// One state as `bench/make_minigrid_fixtures.py` records it from MiniGrid.
    #[derive(Debug, Deserialize)]
    struct Snapshot {
        agent_pos: [usize; 2],
        agent_dir: u8,
        carrying: Option<String>,
        /// `gen_obs()['image'].flatten()`: index `(i * 5 + j) * 3 + channel`.
        image: Vec<u8>,
    }

    #[derive(Debug, Deserialize)]
    struct RecordedStep {
        action: String,
        terminated: bool,
        #[serde(flatten)]
        after: Snapshot,
    }

    #[derive(Debug, Deserialize)]
    struct Fixture {
        name: String,
        width: usize,
        height: usize,
        grid: Vec<u8>,
        start: Snapshot,
        steps: Vec<RecordedStep>,
        final_grid: Vec<u8>,
    }

    fn fixture_directory() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/keycorridor")
    }

    fn load_fixtures() -> Vec<Fixture> {
        let mut paths: Vec<PathBuf> = std::fs::read_dir(fixture_directory())
            .expect("fixture directory exists")
            .map(|entry| entry.expect("readable entry").path())
            .filter(|path| path.extension().is_some_and(|ext| ext == "json"))
            .collect();
        paths.sort();
        assert!(
            paths.len() >= 5,
            "expected the recorded MiniGrid fixtures, found {paths:?}"
        );
        paths
            .iter()
            .map(|path| {
                let text = std::fs::read_to_string(path).expect("readable fixture");
                serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            })
            .collect()
    }

    fn colour_named(name: &str) -> Colour {
        *Colour::ALL
            .iter()
            .find(|colour| colour.name() == name)
            .unwrap_or_else(|| panic!("unknown colour {name}"))
    }

    fn flat_view(env: &KeyCorridor) -> Vec<u8> {
        env.view().iter().flatten().flatten().copied().collect()
    }

    fn assert_matches(env: &KeyCorridor, expected: &Snapshot, context: &str) {
        assert_eq!(
            flat_view(env),
            expected.image,
            "{context}: view differs from MiniGrid's image"
        );
        let (_, position, direction) = to_minigrid_encoding(env);
        assert_eq!(
            [position.0, position.1],
            expected.agent_pos,
            "{context}: agent position"
        );
        assert_eq!(direction, expected.agent_dir, "{context}: agent direction");
        assert_eq!(
            env.carried_key(),
            expected.carrying.as_deref().map(colour_named),
            "{context}: carried key"
        );
    }

    fn import(fixture: &Fixture) -> KeyCorridor {
        let config = KeyCorridorConfig {
            max_steps: 100_000,
            ..KeyCorridorConfig::default()
        };
        from_minigrid_encoding(
            fixture.width,
            fixture.height,
            &fixture.grid,
            (fixture.start.agent_pos[0], fixture.start.agent_pos[1]),
            fixture.start.agent_dir,
            fixture.start.carrying.as_deref().map(colour_named),
            config,
        )
        .unwrap_or_else(|e| panic!("{}: {e}", fixture.name))
    }

    #[test]
    fn views_and_steps_reproduce_recorded_minigrid_trajectories() {
        for fixture in load_fixtures() {
            let mut env = import(&fixture);
            assert_eq!(
                to_minigrid_encoding(&env).0,
                fixture.grid,
                "{}: grid round trip",
                fixture.name
            );
            assert_matches(&env, &fixture.start, &format!("{} start", fixture.name));
            for (index, recorded) in fixture.steps.iter().enumerate() {
                let action = ACTION_NAMES
                    .iter()
                    .position(|&name| name == recorded.action)
                    .expect("a known action");
                let step = env.step(action);
                let context = format!("{} step {index} ({})", fixture.name, recorded.action);
                assert_matches(&env, &recorded.after, &context);
                assert_eq!(
                    step.terminated, recorded.terminated,
                    "{context}: terminated"
                );
                assert_eq!(step.reward, if recorded.terminated { 50.0 } else { -1.0 });
            }
            assert!(
                env.is_terminal(),
                "{}: the recorded solve ends at the exit",
                fixture.name
            );
            assert_eq!(
                to_minigrid_encoding(&env).0,
                fixture.final_grid,
                "{}: final grid",
                fixture.name
            );
            env.reset(12345);
            assert_matches(
                &env,
                &fixture.start,
                &format!("{} after reset", fixture.name),
            );
        }
    }

    #[test]
    fn fixtures_cover_directions_door_states_and_carrying() {
        let mut directions = [false; 4];
        let mut door_states_seen = [false; 3];
        let mut carried_in_view = false;
        let mut occluded = false;
        for fixture in load_fixtures() {
            for snapshot in
                std::iter::once(&fixture.start).chain(fixture.steps.iter().map(|s| &s.after))
            {
                directions[snapshot.agent_dir as usize] = true;
                for cell in snapshot.image.chunks(3) {
                    if cell[0] == OBJECT_DOOR {
                        door_states_seen[cell[2] as usize] = true;
                    }
                    occluded |= cell[0] == 0;
                }
                carried_in_view |= snapshot.image[(2 * 5 + 4) * 3] == OBJECT_KEY;
            }
        }
        assert_eq!(directions, [true; 4]);
        assert_eq!(
            door_states_seen, [true; 3],
            "open, closed and locked doors in view"
        );
        assert!(carried_in_view && occluded);
    }

    #[test]
    fn a_generated_layout_round_trips_through_the_encoding() {
        let mut env = KeyCorridor::new(KeyCorridorConfig::default());
        env.reset(77);
        for action in [0, 0, 2, 0, 4, 0, 1, 4, 0] {
            env.step(action);
        }
        let (grid, position, direction) = to_minigrid_encoding(&env);
        let layout = env.layout();
        let imported = from_minigrid_encoding(
            layout.width,
            layout.height,
            &grid,
            position,
            direction,
            env.carried_key(),
            env.config(),
        )
        .expect("our own encoding imports");
        assert_eq!(imported.view(), env.view());
        assert_eq!(to_minigrid_encoding(&imported), (grid, position, direction));
    }

    #[test]
    fn bad_encodings_are_rejected_with_the_reason() {
        let fixture = &load_fixtures()[0];
        let (width, height) = (fixture.width, fixture.height);
        let position = (fixture.start.agent_pos[0], fixture.start.agent_pos[1]);
        let config = KeyCorridorConfig::default();
        let import = |grid: &[u8], position, direction, carrying| {
            from_minigrid_encoding(width, height, grid, position, direction, carrying, config)
                .map(|_| ())
        };
        assert!(matches!(
            import(&fixture.grid[1..], position, 0, None),
            Err(KeyCorridorExchangeError::GridLength { .. })
        ));
        assert_eq!(
            import(&fixture.grid, position, 4, None),
            Err(KeyCorridorExchangeError::Direction(4))
        );
        assert!(matches!(
            import(&fixture.grid, (width, 0), 0, None),
            Err(KeyCorridorExchangeError::AgentOutsideGrid { .. })
        ));
        assert!(matches!(
            import(&fixture.grid, (0, 0), 0, None),
            Err(KeyCorridorExchangeError::AgentOnOccupiedCell { x: 0, y: 0, .. })
        ));
        assert_eq!(
            import(&fixture.grid, position, 0, Some(Colour::Red)),
            Err(KeyCorridorExchangeError::KeyCount { count: 2 })
        );
        let exit = fixture
            .grid
            .chunks(3)
            .position(|cell| cell == EXIT)
            .expect("an exit");
        let mut with_ball = fixture.grid.clone();
        with_ball[exit * 3..exit * 3 + 3].copy_from_slice(&[OBJECT_BALL, 2, 0]);
        assert_eq!(
            import(&with_ball, position, 0, None),
            Err(KeyCorridorExchangeError::Ball {
                x: exit / height,
                y: exit % height,
                triple: [OBJECT_BALL, 2, 0]
            })
        );
        let mut no_exit = fixture.grid.clone();
        no_exit[exit * 3..exit * 3 + 3].copy_from_slice(&EMPTY);
        assert_eq!(
            import(&no_exit, position, 0, None),
            Err(KeyCorridorExchangeError::ExitCount { count: 0 })
        );
        let mut red_wall = fixture.grid.clone();
        red_wall[1] = Colour::Red.id();
        assert!(matches!(
            import(&red_wall, position, 0, None),
            Err(KeyCorridorExchangeError::UnsupportedCell { x: 0, y: 0, .. })
        ));
    }
}
