"""The node evaluation protocol (design.md §3) on top of a domain's hooks.

Evaluating node n = parent p + appended task m, with node seed s:
1. train a copy of p's child policy on m (`train(policy, m, mix_seed(s, 1))`, which trains until the
   domain's convergence test); that is n's child policy; its steps and episodes are source costs;
2. score: for each target training task j, from a fresh copy of the child,
   `score(copy, task_j, mix_seed(mix_seed(s, 1000), j))`: the sum of the returns of the scoring
   episodes; n's score is the mean over the target training tasks (higher is better);
3. policy change: `policy_change(p, child)`, in [0, 1].
The root (empty curriculum) skips steps 1 and 3: its child is `initial_policy()`, scored as above.

Repeated scoring (design.md §5.1, `protocol.score_seeds` = K, 1 by default): step 2 runs K times in the
same job, scoring k on target j from a fresh copy with seed `mix_seed(mix_seed(s, 1000 + k * 2^32), j)`
(`seeds.scoring_seed`; scoring 0 is the seed above); n's score is the mean of the K scorings' scores,
`score_stderr` their sample standard deviation over sqrt(K) (None for K = 1), and the target steps and
episodes are summed over the K scorings.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import operator
from typing import Any

from . import seeds

MAX_COUNT = 1 << 53


@dataclasses.dataclass(frozen=True)
class ConvergenceSettings:
    """The coordinator's convergence rule (see `cursus.Convergence`)."""

    window: int
    tolerance: float
    patience: int
    max_episodes: int


@dataclasses.dataclass(frozen=True)
class Protocol:
    """The coordinator's evaluation settings for a job (`self.protocol` in the hooks)."""

    target_episodes: int
    test_episodes: int
    episode_step_cap: int
    convergence: ConvergenceSettings
    #: K: the scorings of every node, whose mean is its score (design.md §5.1); 1 unless the run
    #: sets `--score-seeds`.
    score_seeds: int = 1


@dataclasses.dataclass
class Trained:
    """What `train` returns: the trained policy and what training cost."""

    policy: Any
    steps: int
    episodes: int
    capped: bool = False


@dataclasses.dataclass
class Scored:
    """What `score` returns: the sum of the scoring episodes' returns and what they cost."""

    total_return: float
    steps: int
    episodes: int


@dataclasses.dataclass
class Tested:
    """What `test` returns: the return of each of the `protocol.test_episodes` learning episodes,
    in order, and the steps they took."""

    returns: list[float]
    steps: int


#: A node evaluation (design.md §3).
EVALUATE = "evaluate"
#: The test phase of a node's policy (design.md §8, `cursus experiment --listen`).
TEST = "test"


@dataclasses.dataclass
class Job:
    """One job as the hooks see it: a node evaluation (`kind` EVALUATE: `targets` are the target
    training tasks, `parent_payload` the parent's policy), or a test phase (`kind` TEST: `targets`
    are the target test tasks, `parent_payload` the policy to test, `seed` the test seed)."""

    curriculum: tuple[str, ...]
    seed: int
    protocol: Protocol
    targets: tuple[str, ...]
    settings: dict
    parent_payload: bytes
    kind: str = EVALUATE

    @property
    def appended_task(self) -> str | None:
        """The task this node adds (None for the root)."""
        return self.curriculum[-1] if self.curriculum else None


@dataclasses.dataclass
class Evaluation:
    """A node's result: its numbers and its child policy (what `Domain.evaluate` returns)."""

    score: float
    policy_change: float
    source_steps: int
    source_episodes: int
    target_steps: int
    target_episodes: int
    capped_configurations: int
    child_policy: Any
    #: The standard error of `score` when the job asks for K >= 2 scorings (`protocol.score_seeds`):
    #: set exactly then (design.md §5.1).
    score_stderr: float | None = None

    def numbers(self) -> dict[str, Any]:
        """Every field but the child policy, by name: the numbers of the wire's `ResultHeader`."""
        return {
            field.name: getattr(self, field.name) for field in dataclasses.fields(self) if field.name != "child_policy"
        }

    def check(self, appended_task: str | None = None, score_seeds: int = 1) -> None:
        """Raises ValueError naming the field if a number is outside what the coordinator takes
        (common/src/node_result.rs), if a node that appends `appended_task` reports no source
        step or episode (training a task runs at least one episode of at least one step, design.md
        §3.1; only the root trains nothing), or if `score_stderr` is not given exactly when the job
        scores `score_seeds` >= 2 times (design.md §5.1). Numbers of any numeric type (numpy's
        included) are stored as Python `float` and `int`."""
        score = _real(self.score)
        if score is None or not math.isfinite(score) or abs(score) > MAX_COUNT:
            raise ValueError(f"score must be a finite number with |score| <= 2^53, got {self.score!r}")
        if self.score_stderr is not None:
            stderr = _real(self.score_stderr)
            if stderr is None or not math.isfinite(stderr) or stderr < 0.0:
                raise ValueError(f"score_stderr must be a finite number >= 0, got {self.score_stderr!r}")
            self.score_stderr = stderr
        if score_seeds >= 2 and self.score_stderr is None:
            raise ValueError(
                f"score_stderr is None, but the job scores every node {score_seeds} times (protocol.score_seeds): "
                f"report the standard error of the mean score (cursus.protocol.mean_and_stderr)"
            )
        if score_seeds < 2 and self.score_stderr is not None:
            raise ValueError(
                f"score_stderr is {self.score_stderr!r}, but the job scores every node once (protocol.score_seeds = 1): "
                f"leave it None"
            )
        change = _real(self.policy_change)
        if change is None or not 0.0 <= change <= 1.0:
            raise ValueError(f"policy_change must be a number in [0, 1], got {self.policy_change!r}")
        self.score, self.policy_change = score, change
        for field in ("source_steps", "source_episodes", "target_steps", "target_episodes", "capped_configurations"):
            setattr(self, field, count(field, getattr(self, field)))
        if self.capped_configurations > self.source_episodes:
            raise ValueError(
                f"capped_configurations ({self.capped_configurations}) exceeds source_episodes ({self.source_episodes})"
            )
        if appended_task is not None and (self.source_steps == 0 or self.source_episodes == 0):
            raise ValueError(
                f"source_steps is {self.source_steps} and source_episodes {self.source_episodes} for a node that appends "
                f"{appended_task!r}: training a task takes at least one episode of at least one step (only the root "
                f"trains nothing); report what the training cost"
            )


def count(field: str, value: Any) -> int:
    """`value` as a Python int if it is a whole number from 0 to 2^53 of any integer type (int, numpy's
    integers: anything `operator.index` takes, but bool); ValueError naming `field` otherwise."""
    try:
        number = operator.index(value)
    except TypeError:
        number = None
    if number is None or isinstance(value, bool) or not 0 <= number <= MAX_COUNT:
        raise ValueError(f"{field} must be an integer from 0 to 2^53, got {value!r}")
    return number


def _real(value: Any) -> float | None:
    """`value` as a float if it is a real number (int, float, numpy's floats and integers) but bool;
    None otherwise."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        return None
    return float(value)


def trained_count(field: str, value: Any, task: str) -> int:
    """What `train` returned as its `field` (steps or episodes) for `task`: a whole number from 1 to
    2^53 of any integer type; ValueError naming the hook otherwise (0 would under-charge the budget,
    and be cached)."""
    try:
        number = count(field, value)
    except ValueError:
        number = None
    if number is None or number == 0:
        raise ValueError(
            f"train returned {field}={value!r} for task {task!r}: training a task takes at least one episode of at "
            f"least one step; return the {field} it took, a whole number from 1 to 2^53"
        )
    return number


def parent_policy(domain, job: Job) -> Any:
    """A fresh copy of the parent policy: `initial_policy()` for an empty payload (the root)."""
    if not job.parent_payload:
        return domain.initial_policy()
    return domain.deserialize(job.parent_payload)


def evaluate(domain, job: Job) -> Evaluation:
    """The protocol of the module header with `domain`'s hooks."""
    policy = parent_policy(domain, job)
    source_steps = source_episodes = capped = 0
    change = 0.0
    if job.appended_task is not None:
        parent = parent_policy(domain, job)
        trained = domain.train(policy, job.appended_task, seeds.configuration_seed(job.seed, 0))
        if not isinstance(trained, Trained):
            raise TypeError(f"train must return cursus.Trained(policy, steps, episodes, capped), got {trained!r}")
        policy = trained.policy
        source_steps = trained_count("steps", trained.steps, job.appended_task)
        source_episodes = trained_count("episodes", trained.episodes, job.appended_task)
        capped = int(bool(trained.capped))
        change = float(domain.policy_change(parent, policy))
    child_payload = domain.serialize(policy)
    scores, target_steps, target_episodes = [], 0, 0
    for k in range(job.protocol.score_seeds):
        total = 0.0
        for index, task in enumerate(job.targets):
            copy = domain.deserialize(child_payload)
            scored = domain.score(copy, task, seeds.scoring_seed(job.seed, k, index))
            if not isinstance(scored, Scored):
                raise TypeError(f"score must return cursus.Scored(total_return, steps, episodes), got {scored!r}")
            total += scored.total_return
            target_steps += scored.steps
            target_episodes += scored.episodes
        scores.append(total / len(job.targets))
    score, stderr = mean_and_stderr(scores)
    return Evaluation(
        score=score,
        score_stderr=stderr,
        policy_change=change,
        source_steps=source_steps,
        source_episodes=source_episodes,
        target_steps=target_steps,
        target_episodes=target_episodes,
        capped_configurations=capped,
        child_policy=policy,
    )


@dataclasses.dataclass
class PolicyTest:
    """A test job's result (design.md §8): the mean over the test tasks of the summed returns, the
    learning curve (the mean return of each episode over the test tasks), steps and episodes."""

    score: float
    curve: list[float]
    steps: int
    episodes: int


def test_phase(domain, job: Job) -> PolicyTest:
    """The test phase (design.md §8) with `domain`'s `test` hook: for each target test task i,
    from a fresh copy of the job's policy, `test(copy, task_i, mix_seed(seed, i))`, which runs
    `protocol.test_episodes` learning episodes and returns each one's return. Summed in the order
    common/src/evaluation.rs `learning_curves` sums them."""
    episodes = job.protocol.test_episodes
    curve = [0.0] * episodes
    total, steps = 0.0, 0
    for index, task in enumerate(job.targets):
        copy = parent_policy(domain, job)
        tested = domain.test(copy, task, seeds.mix_seed(job.seed, index))
        if not isinstance(tested, Tested):
            raise TypeError(f"test must return cursus.Tested(returns, steps), got {tested!r}")
        returns = list(tested.returns)
        if len(returns) != episodes:
            raise ValueError(
                f"test returned {len(returns)} returns for task {task!r}: the test phase runs "
                f"protocol.test_episodes = {episodes} learning episodes, one return each"
            )
        for point, value in enumerate(returns):
            number = _real(value)
            if number is None or not math.isfinite(number):
                raise ValueError(
                    f"test returned {value!r} as the return of episode {point} of task {task!r}: not a finite number"
                )
            total += number
            curve[point] += number / len(job.targets)
        steps += count("steps", tested.steps)
    score = total / max(len(job.targets), 1)
    if abs(score) > MAX_COUNT:
        raise ValueError(f"the test score {score!r} exceeds the bound 2^53")
    return PolicyTest(score=score, curve=curve, steps=steps, episodes=episodes * len(job.targets))


def mean_and_stderr(scores: list[float]) -> tuple[float, float | None]:
    """The mean of the K scorings' scores and, for K >= 2, its standard error: the sample standard
    deviation (divisor K - 1) over sqrt(K), summed in order as common/src/evaluation.rs
    `mean_and_stderr` does (design.md §5.1). One score is returned as it is, with None."""
    if len(scores) == 1:
        return scores[0], None
    count = float(len(scores))
    total = 0.0
    for score in scores:
        total += score
    mean = total / count
    squares = 0.0
    for score in scores:
        squares += (score - mean) * (score - mean)
    return mean, math.sqrt(squares / (count - 1.0)) / math.sqrt(count)
