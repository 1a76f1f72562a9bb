"""The convergence rule, on the cases of common/src/convergence.rs's own tests."""

import unittest

from cursus.convergence import CAPPED, CONTINUE, CONVERGED, Convergence


def run(rule, returns, reached_goal=True):
    for episode_return in returns:
        if rule.record(episode_return, reached_goal) != CONTINUE:
            break
    return rule.episodes, rule.status


class ConvergenceTest(unittest.TestCase):
    def test_constant_returns_converge_after_patience_plus_one_windows(self):
        rule = Convergence(10, 2.0, 3, 1000)
        self.assertEqual(run(rule, [40.0] * 100), (40, CONVERGED))
        self.assertEqual(rule.last_window_mean, 40.0)

    def test_a_learning_curve_converges_once_it_flattens(self):
        # Rises by 1 per episode for 100 episodes, then 40 ± 1: window 11 still differs from
        # window 10 (34.5 vs 40); windows 12, 13, 14 are stable: converged at episode 140.
        curve = [e - 60.0 if e < 100 else 40.0 + (1.0 if e % 2 == 0 else -1.0) for e in range(1000)]
        self.assertEqual(run(Convergence(10, 2.0, 3, 1000), curve), (140, CONVERGED))

    def test_the_cap_stops_a_noisy_curve(self):
        noisy = [0.0 if (e // 10) % 2 == 0 else 10.0 for e in range(1000)]
        rule = Convergence(10, 2.0, 3, 95)
        self.assertEqual(run(rule, noisy), (95, CAPPED))
        self.assertTrue(rule.capped and rule.done)

    def test_a_window_without_the_goal_is_never_stable(self):
        rule = Convergence(5, 2.0, 1, 50)
        self.assertEqual(run(rule, [-100.0] * 100, reached_goal=False), (50, CAPPED))


if __name__ == "__main__":
    unittest.main()
