#!/usr/bin/env python3
"""Records real MiniGrid KeyCorridor trajectories as JSON fixtures for the Rust tests.

For each (room_size, num_rows, seed) below, builds MiniGrid's KeyCorridorEnv with
agent_view_size=5, replaces the ball by a Goal (the dissertation's exit), optionally hands the
agent the key, and records the start (Grid.encode(), agent_pos, agent_dir, carrying,
gen_obs()['image']) followed by a trajectory: a random phase (turns in all directions, door
toggles, walls occluding) and then a scripted solve (toggle the locked door without the key,
fetch the key, unlock the door, close and reopen it, walk onto the exit). After every action it
records MiniGrid's image, agent position, direction, carrying and `terminated`; the final
Grid.encode() is stored too.

Output: common/tests/data/keycorridor/<name>.json (see common/src/env/keycorridor/minigrid.rs
for the grid order: numpy C order of the (width, height, 3) array).

    python bench/make_minigrid_fixtures.py [--out DIR]
"""

from __future__ import annotations

import argparse
import collections
import json
import pathlib
import random

from minigrid.core.world_object import Goal, Key
from minigrid.envs.keycorridor import KeyCorridorEnv

# Our action names -> MiniGrid's Actions ids (left 0, right 1, forward 2, pickup 3, toggle 5).
MINIGRID_ACTION = {"forward": 2, "left": 0, "right": 1, "pickup": 3, "toggle": 5}
DIRECTIONS = [(1, 0), (0, 1), (-1, 0), (0, -1)]

# name, room_size, num_rows, minigrid seed, random steps, agent starts carrying the key
CASES = [
    ("s3r1_seed1", 3, 1, 1, 60, False),
    ("s3r3_seed2", 3, 3, 2, 120, False),
    ("s4r2_seed3", 4, 2, 3, 150, False),
    ("s4r3_seed4", 4, 3, 4, 200, False),
    ("s4r3_seed5_carrying", 4, 3, 5, 150, True),
    ("s5r3_seed6", 5, 3, 6, 250, False),
    ("s6r3_seed7", 6, 3, 7, 250, False),
]


def snapshot(env) -> dict:
    carrying = env.carrying.color if env.carrying is not None else None
    return {
        "agent_pos": [int(v) for v in env.agent_pos],
        "agent_dir": int(env.agent_dir),
        "carrying": carrying,
        "image": env.gen_obs()["image"].flatten().tolist(),
    }


def grid_encoding(env) -> list[int]:
    return env.grid.encode().flatten().tolist()


def passable(cell) -> bool:
    if cell is None or cell.type == "goal":
        return True
    return cell.type == "door" and not cell.is_locked


def path_to_face(env, target) -> list[tuple[int, int]] | None:
    """Cells to walk through (closed doors allowed) to stand next to `target`."""
    start = tuple(int(v) for v in env.agent_pos)
    previous = {start: None}
    queue = collections.deque([start])
    while queue:
        cell = queue.popleft()
        if abs(cell[0] - target[0]) + abs(cell[1] - target[1]) == 1:
            path = []
            while cell != start:
                path.append(cell)
                cell = previous[cell]
            return list(reversed(path))
        for dx, dy in DIRECTIONS:
            nxt = (cell[0] + dx, cell[1] + dy)
            if nxt in previous or not (0 <= nxt[0] < env.width and 0 <= nxt[1] < env.height):
                continue
            if nxt != tuple(target) and not passable(env.grid.get(*nxt)):
                continue
            if env.grid.get(*nxt) is not None and env.grid.get(*nxt).type == "goal" and nxt != tuple(target):
                continue
            previous[nxt] = cell
            queue.append(nxt)
    return None


def turn_towards(env, cell, act) -> None:
    dx, dy = cell[0] - env.agent_pos[0], cell[1] - env.agent_pos[1]
    wanted = DIRECTIONS.index((int(dx), int(dy)))
    while env.agent_dir != wanted:
        act("right" if (wanted - env.agent_dir) % 4 == 1 else "left")


def walk_to_face(env, target, act) -> bool:
    path = path_to_face(env, target)
    if path is None:
        return False
    for cell in path:
        turn_towards(env, cell, act)
        front = env.grid.get(*cell)
        if front is not None and front.type == "door" and not front.is_open:
            act("toggle")
        if act("forward"):
            return True
    turn_towards(env, target, act)
    return False


def find(env, kind: str, locked: bool | None = None):
    for x in range(env.width):
        for y in range(env.height):
            cell = env.grid.get(x, y)
            if cell is None or cell.type != kind:
                continue
            if locked is None or getattr(cell, "is_locked", False) == locked:
                return (x, y)
    return None


def record_case(name, room_size, num_rows, seed, random_steps, carrying) -> dict:
    env = KeyCorridorEnv(room_size=room_size, num_rows=num_rows, agent_view_size=5, max_steps=100_000)
    env.reset(seed=seed)
    ball_pos = tuple(int(v) for v in env.obj.cur_pos)
    env.grid.set(*ball_pos, Goal())
    locked_door_pos = find(env, "door", locked=True)
    locked_door = env.grid.get(*locked_door_pos)
    if carrying:
        key_pos = find(env, "key")
        env.grid.set(*key_pos, None)
        env.carrying = Key(locked_door.color)
    fixture = {
        "name": name,
        "room_size": room_size,
        "num_rows": num_rows,
        "minigrid_seed": seed,
        "width": env.width,
        "height": env.height,
        "grid": grid_encoding(env),
        "start": snapshot(env),
        "steps": [],
    }
    done = False

    def act(action: str) -> bool:
        nonlocal done
        if done:
            return True
        _, _, terminated, _, _ = env.step(MINIGRID_ACTION[action])
        record = snapshot(env)
        record["action"] = action
        record["terminated"] = bool(terminated) or (
            env.grid.get(*env.agent_pos) is not None and env.grid.get(*env.agent_pos).type == "goal"
        )
        fixture["steps"].append(record)
        done = record["terminated"]
        return done

    rng = random.Random(seed)
    names = ["forward", "left", "right", "pickup", "toggle"]
    weights = [0.45, 0.15, 0.15, 0.1, 0.15]
    for _ in range(random_steps):
        if act(rng.choices(names, weights)[0]):
            break
    if not done:
        walk_to_face(env, locked_door_pos, act)
        act("toggle")  # without the key (unless it was picked up at random): nothing happens
        key_pos = find(env, "key")
        if env.carrying is None and key_pos is not None:
            walk_to_face(env, key_pos, act)
            act("pickup")
        walk_to_face(env, locked_door_pos, act)
        act("toggle")  # unlocks and opens
        act("toggle")  # closes (now unlocked)
        act("toggle")  # opens again
        walk_to_face(env, ball_pos, act)
        turn_towards(env, ball_pos, act)
        act("forward")
    assert done, f"{name}: the scripted solve did not reach the exit"
    fixture["final_grid"] = grid_encoding(env)
    return fixture


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_out = pathlib.Path(__file__).resolve().parent.parent / "common/tests/data/keycorridor"
    parser.add_argument("--out", type=pathlib.Path, default=default_out)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        fixture = record_case(*case)
        path = args.out / f"{fixture['name']}.json"
        path.write_text(json.dumps(fixture, separators=(",", ":")) + "\n")
        print(f"{path}: {len(fixture['steps'])} steps")


if __name__ == "__main__":
    main()
