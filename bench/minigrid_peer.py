#!/usr/bin/env python3
"""Python peer of the KeyCorridor benchmark: tabular Q-learning on real MiniGrid.

Runs gymnasium's MiniGrid-KeyCorridorS4R3-v0 with agent_view_size=5 and the 400-step cap,
wrapped so the observation is the 5x5x3 image (ImgObsWrapper), in the dissertation's variant:
MiniGrid's ball is replaced by a Goal (the exit), the actions are forward, left, right, pickup,
toggle, and the reward is -1 per step, +50 on the step reaching the exit. The learner is a
dict-based tabular Q-learner keyed by the image bytes (alpha 0.1, gamma 0.99, epsilon 0.1,
Q initialised to 0). Episodes cycle over fixed layout seeds, as the Rust evaluation does.

Prints one JSON line: {"steps": N, "seconds": S, "steps_per_second": R, ...}.

    python bench/minigrid_peer.py --steps 200000
    python bench/minigrid_peer.py --seconds 30
"""

from __future__ import annotations

import argparse
import json
import random
import time

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid environments)
from minigrid.core.world_object import Goal
from minigrid.wrappers import ImgObsWrapper

# forward, left, right, pickup, toggle -> MiniGrid's Actions ids.
ACTIONS = [2, 0, 1, 3, 5]
STEP_REWARD = -1.0
EXIT_REWARD = 50.0


def reset_with_exit(env, seed: int):
    """Resets to the layout of `seed` and puts a Goal where MiniGrid put the ball."""
    env.reset(seed=seed)
    core = env.unwrapped
    ball = tuple(int(v) for v in core.obj.cur_pos)
    core.grid.set(*ball, Goal())
    return core.gen_obs()["image"]


def main() -> None:
    parser = argparse.ArgumentParser(description="Tabular Q-learning on MiniGrid KeyCorridor S4R3")
    parser.add_argument("--steps", type=int, default=200_000, help="stop after this many steps")
    parser.add_argument("--seconds", type=float, default=None, help="stop after this many seconds")
    parser.add_argument("--seed", type=int, default=0, help="seed of the learner's exploration")
    parser.add_argument("--env-id", default="MiniGrid-KeyCorridorS4R3-v0")
    parser.add_argument("--layout-seeds", type=int, nargs="+", default=[2001, 2002, 2003, 2004, 2005])
    args = parser.parse_args()
    steps_limit = args.steps if args.seconds is None else None

    env = ImgObsWrapper(gym.make(args.env_id, agent_view_size=5, max_steps=400))
    rng = random.Random(args.seed)
    alpha, gamma, epsilon = 0.1, 0.99, 0.1
    q: dict[bytes, list[float]] = {}
    action_count = len(ACTIONS)

    episodes = 0
    steps = 0
    returns: list[float] = []
    started = time.perf_counter()
    state = reset_with_exit(env, args.layout_seeds[0]).tobytes()
    episode_return = 0.0
    while True:
        if steps_limit is not None and steps >= steps_limit:
            break
        if args.seconds is not None and steps % 1000 == 0 and time.perf_counter() - started >= args.seconds:
            break
        values = q.get(state)
        if values is None:
            values = q[state] = [0.0] * action_count
        if rng.random() < epsilon:
            action = rng.randrange(action_count)
        else:
            best = max(values)
            action = values.index(best)
        image, _, terminated, truncated, _ = env.step(ACTIONS[action])
        steps += 1
        reward = EXIT_REWARD if terminated else STEP_REWARD
        episode_return += reward
        next_state = image.tobytes()
        if terminated:
            target = reward
        else:
            next_values = q.get(next_state)
            target = reward + gamma * (max(next_values) if next_values else 0.0)
        values[action] += alpha * (target - values[action])
        state = next_state
        if terminated or truncated:
            episodes += 1
            returns.append(episode_return)
            episode_return = 0.0
            seed = args.layout_seeds[episodes % len(args.layout_seeds)]
            state = reset_with_exit(env, seed).tobytes()
    seconds = time.perf_counter() - started
    recent = returns[-100:]
    print(
        json.dumps(
            {
                "steps": steps,
                "seconds": round(seconds, 3),
                "steps_per_second": round(steps / seconds, 1),
                "episodes": episodes,
                "table_entries": len(q),
                "mean_return_last_100": round(sum(recent) / len(recent), 2) if recent else None,
            }
        )
    )


if __name__ == "__main__":
    main()
