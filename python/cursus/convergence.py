"""The convergence rule of common/src/convergence.rs, for `train` hooks that want it.

Episodes are grouped into consecutive windows of `window` episodes. When a window completes, its
mean return is compared with the previous window's: the window is stable if the means differ by
less than `tolerance` (absolute, in return units) and at least one of its episodes reached the goal
(so an agent that never solves the task does not look converged). Training has converged after
`patience` stable windows in a row; it stops anyway after `max_episodes` episodes (capped).

    rule = Convergence.of(self.protocol)
    while not rule.done:
        episode_return, reached_goal, steps = run_episode(...)
        rule.record(episode_return, reached_goal)
    return Trained(policy, steps=..., episodes=rule.episodes, capped=rule.capped)
"""

from __future__ import annotations

CONTINUE = "continue"
CONVERGED = "converged"
CAPPED = "capped"


class Convergence:
    """Tracks one task configuration's episodes; `record` returns the status after each."""

    def __init__(self, window: int, tolerance: float, patience: int, max_episodes: int):
        self.window = max(1, int(window))
        self.tolerance = float(tolerance)
        self.patience = max(1, int(patience))
        self.max_episodes = max(1, int(max_episodes))
        self.episodes = 0
        self.stable_windows = 0
        self.last_window_mean: float | None = None
        self.status = CONTINUE
        self._window_sum = 0.0
        self._window_episodes = 0
        self._window_reached_goal = False

    @classmethod
    def of(cls, protocol) -> Convergence:
        """The rule the coordinator set (`protocol.convergence`, a `ConvergenceSettings`)."""
        rule = protocol.convergence
        return cls(rule.window, rule.tolerance, rule.patience, rule.max_episodes)

    @property
    def done(self) -> bool:
        """True once converged or capped."""
        return self.status != CONTINUE

    @property
    def capped(self) -> bool:
        """True if the episode cap stopped training before the rule was met."""
        return self.status == CAPPED

    def record(self, episode_return: float, reached_goal: bool = True) -> str:
        """Records one episode; returns CONTINUE, CONVERGED or CAPPED (final once reached)."""
        self.episodes += 1
        if self.status != CONTINUE:
            return self.status
        self._window_sum += episode_return
        self._window_episodes += 1
        self._window_reached_goal |= bool(reached_goal)
        if self._window_episodes == self.window:
            self._close_window()
        if self.status == CONTINUE and self.episodes >= self.max_episodes:
            self.status = CAPPED
        return self.status

    def _close_window(self) -> None:
        mean = self._window_sum / self.window
        if self.last_window_mean is not None:
            stable = abs(mean - self.last_window_mean) < self.tolerance and self._window_reached_goal
            self.stable_windows = self.stable_windows + 1 if stable else 0
        self.last_window_mean = mean
        self._window_sum = 0.0
        self._window_episodes = 0
        self._window_reached_goal = False
        if self.stable_windows >= self.patience:
            self.status = CONVERGED
