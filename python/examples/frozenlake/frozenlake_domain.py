"""FrozenLake for Cursus: tabular Q-learning on Gymnasium's FrozenLake-v1 with custom maps.

The task file (tasks.toml beside this module) names the maps in `[settings.maps]`. The policy is
a Q-table keyed by what the agent sees, not where it is: the direction to the goal (rows and
columns to go, clipped to 3) and what lies one step away in each of the four directions (frozen,
hole, edge, goal). So "head for the goal, step around holes" learned on small maps carries over to
the large one. Serve it with

    cursus-worker --coordinator http://127.0.0.1:50051 --token-file token frozenlake_domain:FrozenLake
"""

from __future__ import annotations

import random

import gymnasium as gym

import cursus

GOAL_REWARD, HOLE_REWARD, STEP_REWARD = 50.0, -20.0, -1.0
ACTIONS = 4  # left, down, right, up


class FrozenLake(cursus.Domain):
    name = "frozenlake"
    version = 1

    def initial_policy(self) -> dict:
        return {}

    def train(self, policy: dict, task: str, seed: int) -> cursus.Trained:
        env, learner = self.environment(task), QLearner(policy, self.settings, seed, self.views(task))
        rule = cursus.Convergence.of(self.protocol)
        steps = 0
        while not rule.done:
            episode_return, episode_steps, reached_goal = learner.episode(env, seed)
            steps += episode_steps
            rule.record(episode_return, reached_goal)
        return cursus.Trained(policy, steps=steps, episodes=rule.episodes, capped=rule.capped)

    def score(self, policy: dict, task: str, seed: int) -> cursus.Scored:
        env, learner = self.environment(task), QLearner(policy, self.settings, seed, self.views(task))
        total, steps = 0.0, 0
        for _ in range(self.protocol.target_episodes):
            episode_return, episode_steps, _ = learner.episode(env, seed)
            total += episode_return
            steps += episode_steps
        return cursus.Scored(total_return=total, steps=steps, episodes=self.protocol.target_episodes)

    def test(self, policy: dict, task: str, seed: int) -> cursus.Tested:
        """The test phase of `cursus experiment`: `protocol.test_episodes` learning episodes, each
        one's return."""
        env, learner = self.environment(task), QLearner(policy, self.settings, seed, self.views(task))
        returns, steps = [], 0
        for _ in range(self.protocol.test_episodes):
            episode_return, episode_steps, _ = learner.episode(env, seed)
            returns.append(episode_return)
            steps += episode_steps
        return cursus.Tested(returns=returns, steps=steps)

    def policy_change(self, old: dict, new: dict) -> float:
        """The fraction of the states in the trained table whose greedy action changed."""
        if not new:
            return 0.0
        untrained = [0.0] * ACTIONS
        changed = sum(greedy(old.get(state, untrained)) != greedy(values) for state, values in new.items())
        return changed / len(new)

    def views(self, task: str) -> list[tuple]:
        """What the agent sees in each cell of `task`'s map, by FrozenLake's state index."""
        desc = self.settings["maps"][task]
        rows, columns = len(desc), len(desc[0])
        goal = next((r, c) for r in range(rows) for c in range(columns) if desc[r][c] == "G")

        def cell(r: int, c: int) -> int:
            if not (0 <= r < rows and 0 <= c < columns):
                return 2  # the edge
            return {"H": 1, "G": 3}.get(desc[r][c], 0)

        def clip(value: int) -> int:
            return max(-3, min(3, value))

        return [
            (clip(goal[0] - r), clip(goal[1] - c), cell(r, c - 1), cell(r + 1, c), cell(r, c + 1), cell(r - 1, c))
            for r in range(rows)
            for c in range(columns)
        ]

    def environment(self, task: str):
        desc = self.settings["maps"][task]
        return gym.make(
            "FrozenLake-v1",
            desc=desc,
            is_slippery=bool(self.settings.get("slippery", False)),
            reward_schedule=(GOAL_REWARD, HOLE_REWARD, STEP_REWARD),
            max_episode_steps=self.protocol.episode_step_cap,
        )


def greedy(values: list[float]) -> int:
    """The first action of highest value (ties go to the lowest index: deterministic)."""
    return values.index(max(values))


class QLearner:
    """ε-greedy one-step Q-learning on a dict Q-table keyed by the agent's view of its cell."""

    def __init__(self, table: dict, settings: dict, seed: int, views: list[tuple]):
        self.table = table
        self.views = views
        self.alpha = float(settings.get("alpha", 0.5))
        self.gamma = float(settings.get("gamma", 0.95))
        self.epsilon = float(settings.get("epsilon", 0.1))
        self.rng = random.Random(seed)
        self.reset_seed: int | None = seed % (2**32)

    def values(self, state: tuple) -> list[float]:
        values = self.table.get(state)
        if values is None:
            values = self.table[state] = [0.0] * ACTIONS
        return values

    def episode(self, env, seed: int) -> tuple[float, int, bool]:
        """One learning episode: (return, steps, reached the goal)."""
        # Seeded at the first reset only; later resets continue the environment's generator.
        observation, _ = env.reset(seed=self.reset_seed)
        self.reset_seed = None
        state = self.views[int(observation)]
        total, steps = 0.0, 0
        while True:
            values = self.values(state)
            if self.rng.random() < self.epsilon:
                action = self.rng.randrange(ACTIONS)
            else:
                action = greedy(values)
            observation, reward, terminated, truncated, _ = env.step(action)
            steps += 1
            total += reward
            next_state = self.views[int(observation)]
            target = reward if terminated else reward + self.gamma * max(self.values(next_state))
            values[action] += self.alpha * (target - values[action])
            state = next_state
            if terminated or truncated:
                return total, steps, terminated and reward == GOAL_REWARD
