"""KeyCorridor for Cursus on the real `minigrid` package: the dissertation's variant, tabular Q-learning.

MiniGrid's KeyCorridor (gymnasium, `minigrid.envs.KeyCorridorEnv`) with the ball replaced by the
exit (a Goal where MiniGrid put the ball), agent view size 5, the actions forward, left, right,
pickup, toggle, and the reward -1 per step, +50 on the step reaching the exit (as
common/src/domain/keycorridor/ and bench/minigrid_peer.py). A task is a room size, a row count and
fixed layout seeds (`[settings.tasks]` of the task file); training runs on each layout in turn
until the coordinator's convergence rule fires. The policy is a dict Q-table keyed by the bytes of
the 5x5x3 egocentric view. Serve it with

    cursus-worker --coordinator http://127.0.0.1:50051 --token-file token keycorridor_domain:KeyCorridor
"""

from __future__ import annotations

import random

import minigrid  # noqa: F401  (registers the MiniGrid environments)
from minigrid.core.world_object import Goal
from minigrid.envs import KeyCorridorEnv
from minigrid.wrappers import ImgObsWrapper

import cursus

ACTIONS = [2, 0, 1, 3, 5]  # forward, left, right, pickup, toggle as MiniGrid's action ids
STEP_REWARD, EXIT_REWARD = -1.0, 50.0


class KeyCorridor(cursus.Domain):
    name = "minigrid-keycorridor"
    version = 1

    def initial_policy(self) -> dict:
        return {}

    def train(self, policy: dict, task: str, seed: int) -> cursus.Trained:
        learner = QLearner(policy, self.settings, seed)
        steps = episodes = 0
        capped = False
        for layout in self.settings["tasks"][task]["layouts"]:
            env = self.environment(task)
            rule = cursus.Convergence.of(self.protocol)
            while not rule.done:
                episode_return, episode_steps, reached_exit = learner.episode(env, layout)
                steps += episode_steps
                rule.record(episode_return, reached_exit)
            episodes += rule.episodes
            capped |= rule.capped
        return cursus.Trained(policy, steps=steps, episodes=episodes, capped=capped)

    def score(self, policy: dict, task: str, seed: int) -> cursus.Scored:
        learner, env = QLearner(policy, self.settings, seed), self.environment(task)
        layouts = self.settings["tasks"][task]["layouts"]
        total, steps = 0.0, 0
        for episode in range(self.protocol.target_episodes):
            episode_return, episode_steps, _ = learner.episode(env, layouts[episode % len(layouts)])
            total += episode_return
            steps += episode_steps
        return cursus.Scored(total_return=total, steps=steps, episodes=self.protocol.target_episodes)

    def policy_change(self, old: dict, new: dict) -> float:
        """The fraction of the views in the trained table whose greedy action changed."""
        if not new:
            return 0.0
        untrained = [0.0] * len(ACTIONS)
        changed = sum(greedy(old.get(view, untrained)) != greedy(values) for view, values in new.items())
        return changed / len(new)

    def environment(self, task: str):
        spec = self.settings["tasks"][task]
        return ImgObsWrapper(
            KeyCorridorEnv(
                room_size=spec["room_size"],
                num_rows=spec["num_rows"],
                agent_view_size=5,
                max_steps=self.protocol.episode_step_cap,
            )
        )


def greedy(values: list[float]) -> int:
    """The first action of highest value (ties go to the lowest index: deterministic)."""
    return values.index(max(values))


class QLearner:
    """ε-greedy one-step Q-learning on a dict Q-table keyed by the view's bytes."""

    def __init__(self, table: dict, settings: dict, seed: int):
        self.table = table
        self.alpha = float(settings.get("alpha", 0.1))
        self.gamma = float(settings.get("gamma", 0.99))
        self.epsilon = float(settings.get("epsilon", 0.1))
        self.rng = random.Random(seed)

    def values(self, view: bytes) -> list[float]:
        values = self.table.get(view)
        if values is None:
            values = self.table[view] = [0.0] * len(ACTIONS)
        return values

    def episode(self, env, layout: int) -> tuple[float, int, bool]:
        """One learning episode on the layout of seed `layout`: (return, steps, reached the exit)."""
        env.reset(seed=layout)
        core = env.unwrapped
        core.grid.set(*(int(v) for v in core.obj.cur_pos), Goal())  # the exit replaces the ball
        view = core.gen_obs()["image"].tobytes()
        total, steps = 0.0, 0
        while True:
            values = self.values(view)
            if self.rng.random() < self.epsilon:
                action = self.rng.randrange(len(ACTIONS))
            else:
                action = greedy(values)
            image, _, terminated, truncated, _ = env.step(ACTIONS[action])
            steps += 1
            reward = EXIT_REWARD if terminated else STEP_REWARD
            total += reward
            next_view = image.tobytes()
            target = reward if terminated else reward + self.gamma * max(self.values(next_view))
            values[action] += self.alpha * (target - values[action])
            view = next_view
            if terminated or truncated:
                return total, steps, terminated
