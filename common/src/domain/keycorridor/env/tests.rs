//! Tests of the KeyCorridor dynamics, rewards, observation cache and shipped layouts.

use super::grid::{OBJECT_DOOR, OBJECT_KEY};
use super::layout::generate_layout;
use super::*;
use crate::domain::keycorridor::task_file::{parse_keycorridor_file, SHIPPED_KEYCORRIDOR_TASKS};
use crate::env::conformance;
use crate::rng::Rng;
use std::collections::{HashSet, VecDeque};

/// A layout from a picture: `#` wall, `.` empty, `G` exit, `k` red key, `b` blue key,
/// `L` locked red door, `D` closed green door, `O` open green door.
fn drawn(picture: &[&str], agent: Position, direction: u8) -> Layout {
    let height = picture.len();
    let width = picture[0].len();
    let mut layout = Layout {
        width,
        height,
        cells: vec![Cell::Empty; width * height],
        doors: Vec::new(),
        key: None,
        agent_start: agent,
        agent_start_direction: direction,
    };
    for (y, row) in picture.iter().enumerate() {
        for (x, symbol) in row.bytes().enumerate() {
            let door = |colour, initial_state| layout::Door {
                position: (x, y),
                colour,
                initial_state,
            };
            let cell = match symbol {
                b'#' => Cell::Wall,
                b'G' => Cell::Exit,
                b'.' => Cell::Empty,
                b'k' | b'b' => {
                    let colour = if symbol == b'k' {
                        Colour::Red
                    } else {
                        Colour::Blue
                    };
                    layout.key = Some(layout::Key {
                        colour,
                        position: Some((x, y)),
                    });
                    Cell::Empty
                }
                b'L' | b'D' | b'O' => {
                    let new = match symbol {
                        b'L' => door(Colour::Red, DoorState::Locked),
                        b'D' => door(Colour::Green, DoorState::Closed),
                        _ => door(Colour::Green, DoorState::Open),
                    };
                    layout.doors.push(new);
                    Cell::Door(layout.doors.len() as u8 - 1)
                }
                other => panic!("unknown symbol {}", other as char),
            };
            layout.cells[y * width + x] = cell;
        }
    }
    layout
}

fn config(max_steps: usize) -> KeyCorridorConfig {
    KeyCorridorConfig {
        max_steps,
        ..KeyCorridorConfig::default()
    }
}

const CORRIDOR: [&str; 7] = [
    "#######", "#..k..#", "#.....#", "###D###", "#.....#", "###L###", "#..G..#",
];

#[test]
fn turning_walls_and_doors_follow_minigrid_step_semantics() {
    // Agent at (3, 2) facing up (3): the key is one ahead.
    let mut env = KeyCorridor::from_layout(config(400), drawn(&CORRIDOR, (3, 2), 3));
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 2), "the key blocks forward");
    env.step(LEFT);
    assert_eq!(env.current().direction, 2);
    env.step(RIGHT);
    env.step(RIGHT);
    assert_eq!(env.current().direction, 0);
    env.step(LEFT);
    env.step(PICKUP);
    assert!(env.current().carrying_key);
    assert_eq!(env.carried_key(), Some(Colour::Red));
    assert_eq!(
        env.view()[2][4],
        key_triple(Colour::Red),
        "carried key in the agent's cell"
    );
    env.step(PICKUP);
    assert!(
        env.current().carrying_key,
        "pickup with the key in hand does nothing"
    );
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 1), "the picked cell is free");
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 1), "walls block forward");
    // Turn around (down) and walk to the closed door.
    env.step(RIGHT);
    env.step(RIGHT);
    env.step(FORWARD);
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 2), "a closed door blocks forward");
    assert_eq!(env.door_state(0), DoorState::Closed);
    env.step(TOGGLE);
    assert_eq!(env.door_state(0), DoorState::Open);
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 3), "an open door can be stood on");
    env.step(TOGGLE);
    assert_eq!(
        env.door_state(0),
        DoorState::Open,
        "toggle acts on the cell in front only"
    );
    env.step(FORWARD);
    env.step(TOGGLE);
    assert_eq!(
        env.door_state(1),
        DoorState::Open,
        "the red key opens the red locked door"
    );
    env.step(TOGGLE);
    assert_eq!(
        env.door_state(1),
        DoorState::Closed,
        "an unlocked door closes, not relocks"
    );
    env.step(TOGGLE);
    let before = env.episode_steps();
    env.step(FORWARD);
    let last = env.step(FORWARD);
    assert!(last.terminated && !last.truncated);
    assert_eq!(last.reward, EXIT_REWARD);
    assert_eq!(env.episode_steps(), before + 2);
    assert!(env.is_terminal());
}

#[test]
fn a_locked_door_needs_a_key_of_its_colour() {
    let mut picture = CORRIDOR;
    picture[1] = "#..b..#";
    let mut env = KeyCorridor::from_layout(config(400), drawn(&picture, (3, 2), 3));
    env.step(PICKUP);
    assert_eq!(env.carried_key(), Some(Colour::Blue));
    env.step(RIGHT);
    env.step(RIGHT);
    env.step(TOGGLE);
    env.step(FORWARD);
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 4));
    env.step(TOGGLE);
    assert_eq!(
        env.door_state(1),
        DoorState::Locked,
        "a blue key does not open a red door"
    );
    env.step(FORWARD);
    assert_eq!(env.current().agent, (3, 4), "a locked door blocks forward");
}

#[test]
fn rewards_are_minus_one_per_step_and_the_cap_truncates() {
    let mut env = KeyCorridor::new(config(400));
    env.reset(3);
    let mut rng = Rng::new(1);
    for step_number in 1..=400 {
        // Only turns: never reaches the exit.
        let step = env.step(LEFT + rng.below(2));
        assert_eq!(step.reward, STEP_REWARD);
        assert!(!step.terminated);
        assert_eq!(
            step.truncated,
            step_number == 400,
            "truncated exactly at the cap"
        );
    }
    let mut env = KeyCorridor::from_layout(config(2), drawn(&CORRIDOR, (3, 4), 1));
    env.set_state(&KeyCorridorState {
        open_doors: 0b10,
        locked_doors: 0,
        ..env.state()
    });
    env.step(FORWARD);
    let last = env.step(FORWARD);
    assert!(
        last.terminated && !last.truncated,
        "reaching the exit at the cap is terminal"
    );
    assert_eq!(last.reward, EXIT_REWARD);
}

#[test]
fn same_seed_gives_same_layout_and_trajectory_and_reset_restores_the_start() {
    let mut first = KeyCorridor::new(config(400));
    let mut second = KeyCorridor::new(config(400));
    assert_eq!(first.reset(9), second.reset(9));
    let mut rng = Rng::new(5);
    for _ in 0..300 {
        let action = rng.below(5);
        assert_eq!(first.step(action), second.step(action));
    }
    let start = second.reset(9);
    assert_eq!(first.reset(9), start);
    assert_eq!(first.state(), second.state());
    assert_eq!(first.layout(), &generate_layout(4, 3, 9));
    first.reset(10);
    assert_ne!(first.layout(), second.layout());
    assert_eq!(
        first.reset(9),
        start,
        "back to seed 9 regenerates the same layout"
    );
}

#[test]
fn cached_observations_equal_freshly_computed_ones() {
    let mut env = KeyCorridor::new(config(400));
    let mut rng = Rng::new(77);
    for seed in 0..10 {
        env.reset(seed);
        for _ in 0..2000 {
            // Bias towards forward and toggle so doors and the key change often.
            let action = [FORWARD, FORWARD, LEFT, RIGHT, PICKUP, TOGGLE, TOGGLE][rng.below(7)];
            let step = env.step(action);
            assert_eq!(step.observation, env.compute_observation());
            if step.terminated || step.truncated {
                env.reset(seed);
            }
        }
    }
}

/// A state at (1, 1) facing east, without the key, with the doors of the bit set `open` open.
fn state(open: u32) -> KeyCorridorState {
    KeyCorridorState {
        agent: (1, 1),
        direction: 0,
        carrying_key: false,
        open_doors: open,
        locked_doors: 0,
    }
}

#[test]
fn the_cache_is_bounded_and_stays_consistent_when_emptied() {
    let mut cache = ObservationCache::new(8, 2);
    for open in 0..(MAX_CACHED_VARIANTS as u32 + 10) {
        let index = cache.variant_index(&state(open));
        assert!(index < MAX_CACHED_VARIANTS);
        assert_eq!(cache.variant_index(&state(open)), index);
        assert_eq!(cache.variants.len(), cache.index_of.len());
    }
}

#[test]
fn the_remembered_start_and_successors_are_forgotten_when_the_cache_is_emptied() {
    let mut cache = ObservationCache::new(8, 2);
    // The start has no door open; toggling door 1 opens it (bit 1).
    let start = cache.start_variant(&state(0));
    let opened = cache.variant_after(start, GridEvent::Toggle(1), &state(2));
    assert_eq!(cache.start_variant(&state(0)), start);
    assert_eq!(
        cache.variant_after(start, GridEvent::Toggle(1), &state(2)),
        opened
    );
    assert_eq!(cache.variant_index(&state(2)), opened);
    // Other variants until the cache is emptied: both memos then name variants of the new cache.
    for open in 4..(MAX_CACHED_VARIANTS as u32 + 10) {
        cache.variant_index(&state(open));
    }
    assert_eq!(cache.emptied, 1);
    let start = cache.start_variant(&state(0));
    assert_eq!(cache.variant_index(&state(0)), start);
    let opened = cache.variant_after(start, GridEvent::Toggle(1), &state(2));
    assert_eq!(cache.variant_index(&state(2)), opened);
    assert_eq!(cache.successors.len(), cache.variants.len());
    assert_eq!(cache.rows.len(), cache.variants.len() * 8);
}

fn shipped_tasks() -> Vec<(KeyCorridorConfig, u64)> {
    let tasks = parse_keycorridor_file(
        SHIPPED_KEYCORRIDOR_TASKS,
        std::path::Path::new("keycorridor.txt"),
    )
    .expect("the shipped task set parses");
    let mut all = Vec::new();
    for source in &tasks.sources {
        for &seed in &source.layout_seeds {
            all.push((
                KeyCorridorConfig {
                    room_size: source.room_size,
                    num_rows: source.num_rows,
                    max_steps: 400,
                },
                seed,
            ));
        }
    }
    for &seed in tasks
        .target_training_seeds
        .iter()
        .chain(&tasks.target_test_seeds)
    {
        all.push((
            KeyCorridorConfig {
                room_size: tasks.target_room_size,
                num_rows: tasks.target_num_rows,
                max_steps: 400,
            },
            seed,
        ));
    }
    all
}

#[test]
fn every_shipped_layout_passes_the_conformance_suite() {
    for (config, seed) in shipped_tasks() {
        let mut env = KeyCorridor::new(config);
        conformance::check(&mut env, seed, 3, 400);
    }
}

/// Fewest steps from the start to the exit by breadth-first search over the full state.
fn shortest_solution(env: &mut KeyCorridor) -> Option<usize> {
    let start = env.state();
    let mut seen = HashSet::from([start]);
    let mut queue = VecDeque::from([(start, 0)]);
    while let Some((state, depth)) = queue.pop_front() {
        for action in 0..ACTION_NAMES.len() {
            env.set_state(&state);
            let step = env.step(action);
            if step.terminated {
                return Some(depth + 1);
            }
            if seen.insert(env.state()) {
                queue.push_back((env.state(), depth + 1));
            }
        }
    }
    None
}

#[test]
fn every_shipped_layout_is_solvable_and_all_its_rooms_are_reachable() {
    for (config, seed) in shipped_tasks() {
        let mut env = KeyCorridor::new(config);
        env.reset(seed);
        let length = shortest_solution(&mut env).unwrap_or_else(|| {
            panic!(
                "S{}R{} seed {seed} is unsolvable",
                config.room_size, config.num_rows
            )
        });
        assert!(length > 3 && length < 400, "solution of {length} steps");
        // Every room's interior is reachable through doors (any state).
        let layout = env.layout().clone();
        let mut reached = HashSet::from([layout.agent_start]);
        let mut queue = VecDeque::from([layout.agent_start]);
        while let Some((x, y)) = queue.pop_front() {
            for (dx, dy) in DIRECTION_VECTORS {
                let next = ((x as isize + dx) as usize, (y as isize + dy) as usize);
                if layout.cell(next.0 as isize, next.1 as isize) != Cell::Wall
                    && reached.insert(next)
                {
                    queue.push_back(next);
                }
            }
        }
        let step = config.room_size - 1;
        for row in 0..config.num_rows {
            for column in 0..3 {
                let centre_of_room = (column * step + 1, row * step + 1);
                assert!(
                    reached.contains(&centre_of_room),
                    "room ({column}, {row}) unreachable"
                );
            }
        }
    }
}

#[test]
fn the_start_view_shows_the_agent_facing_no_object_in_generated_layouts() {
    for seed in 0..100 {
        let env = {
            let mut env = KeyCorridor::new(config(400));
            env.reset(seed);
            env
        };
        let ahead = env.view()[2][3];
        assert_ne!(ahead[0], OBJECT_KEY);
        if ahead[0] == OBJECT_DOOR {
            assert_eq!(
                ahead[2],
                grid::DOOR_CLOSED,
                "only a connect_all door may face the agent"
            );
        }
    }
}

#[test]
fn alternating_seeds_reuse_kept_layouts_and_the_kept_set_is_bounded() {
    let mut env = KeyCorridor::new(config(400));
    let first = env.reset(1);
    env.step(FORWARD);
    env.reset(2);
    assert_eq!(env.kept.len(), 2, "seeds 0 (from new) and 1 are kept");
    assert_eq!(env.reset(1), first);
    assert_eq!(
        env.kept.len(),
        2,
        "seeds 0 and 2 are kept, 1 is current again"
    );
    assert_eq!(env.layout(), &generate_layout(4, 3, 1));
    for seed in 100..200 {
        env.reset(seed);
        assert!(env.kept.len() <= MAX_KEPT_LAYOUTS);
    }
    assert_eq!(
        env.reset(1),
        first,
        "an evicted layout is regenerated identically"
    );
    let mut fixed = KeyCorridor::from_layout(config(400), generate_layout(3, 2, 4));
    let start = fixed.observe();
    fixed.step(LEFT);
    assert_eq!(fixed.reset(99), start, "a fixed layout ignores the seed");
    assert!(fixed.kept.is_empty());
}
