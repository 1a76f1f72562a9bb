"""The class a user writes: a domain's hooks, which the SDK calls to evaluate nodes.

    class FrozenLake(cursus.Domain):
        name = "frozenlake"          # the task file's `domain`
        version = 1                  # the task file's `domain-version`
        def initial_policy(self): ...
        def train(self, policy, task, seed): ... return cursus.Trained(policy, steps, episodes, capped)
        def score(self, policy, task, seed): ... return cursus.Scored(total_return, steps, episodes)
        def test(self, policy, task, seed): ... return cursus.Tested(returns, steps)  # experiments only

Before each evaluation the SDK sets `self.settings` (the task file's `[settings]` table) and
`self.protocol` (the coordinator's `Protocol`: target episodes, step cap, convergence rule).
docs/python-sdk.md is the contract.
"""

from __future__ import annotations

import pickle
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from . import protocol
from .protocol import Evaluation, Job, Protocol, Scored, Tested, Trained


class Domain:
    """Base class of a Python domain; override the hooks (the first three are required)."""

    #: The domain's name, as the task file's `domain` and the worker's registration say it.
    name: str = ""
    #: The version of its behaviour (environment, learner); a coordinator expecting another
    #: version refuses the worker.
    version: int = 1
    #: The task file's `[settings]` table, set before each evaluation (until then an empty,
    #: read-only mapping shared by every instance).
    settings: Mapping[str, Any] = MappingProxyType({})
    #: The coordinator's evaluation settings, set before each evaluation.
    protocol: Protocol | None = None

    def initial_policy(self) -> Any:
        """A fresh, untrained policy (the root's)."""
        raise NotImplementedError(f"{type(self).__name__}.initial_policy")

    def train(self, policy: Any, task: str, seed: int) -> Trained:
        """Trains `policy` (a copy: change it freely) on source task `task` until converged."""
        raise NotImplementedError(f"{type(self).__name__}.train")

    def score(self, policy: Any, task: str, seed: int) -> Scored:
        """Runs `protocol.target_episodes` learning episodes of `policy` (a fresh copy) on target
        task `task`; returns the sum of their returns (higher is better) and their cost."""
        raise NotImplementedError(f"{type(self).__name__}.score")

    def test(self, policy: Any, task: str, seed: int) -> Tested:
        """The test phase (`cursus experiment`, design.md §8): runs `protocol.test_episodes`
        learning episodes of `policy` (a fresh copy) on target test task `task`; returns each
        episode's return, in order, and the steps. Needed only by experiments."""
        raise NotImplementedError(
            f"{type(self).__name__}.test: the test phase of `cursus experiment` needs the `test` hook "
            f"(run protocol.test_episodes learning episodes, return cursus.Tested(returns, steps)); docs/python-sdk.md"
        )

    def policy_change(self, old: Any, new: Any) -> float:
        """How much training changed the policy, in [0, 1] (the PolicyChange heuristic); 0 by default."""
        return 0.0

    def serialize(self, policy: Any) -> bytes:
        """The policy as bytes (pickle by default); must be deterministic and non-empty."""
        return pickle.dumps(policy, protocol=5)

    def deserialize(self, data: bytes) -> Any:
        """The policy of `serialize`'s bytes."""
        return pickle.loads(data)

    def evaluate(self, job: Job) -> Evaluation:
        """One node evaluation; the default is the protocol of `cursus.protocol` over the hooks."""
        return protocol.evaluate(self, job)
