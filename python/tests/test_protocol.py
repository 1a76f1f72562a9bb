"""The evaluation protocol over a small domain whose hooks record what they were given."""

import pickle
import unittest
from dataclasses import replace as dataclasses_replace

import cursus
from cursus import protocol, seeds

SETTINGS = cursus.Protocol(
    target_episodes=3, test_episodes=5, episode_step_cap=10, convergence=cursus.ConvergenceSettings(2, 1.0, 1, 50)
)


class Recording(cursus.Domain):
    """A policy is a list of the tasks trained on; a score is the policy's length plus the target index."""

    name = "recording"

    def __init__(self):
        self.calls = []

    def initial_policy(self):
        return []

    def train(self, policy, task, seed):
        self.calls.append(("train", list(policy), task, seed))
        policy.append(task)
        return cursus.Trained(policy, steps=100, episodes=7, capped=True)

    def score(self, policy, task, seed):
        self.calls.append(("score", list(policy), task, seed))
        policy.append("scored")  # must not leak into the child or the next target's copy
        return cursus.Scored(total_return=10.0 * len(policy), steps=30, episodes=3)

    def policy_change(self, old, new):
        self.calls.append(("change", list(old), list(new)))
        return 0.25


def job(curriculum, parent, seed=42):
    return cursus.Job(
        curriculum=tuple(curriculum),
        seed=seed,
        protocol=SETTINGS,
        targets=("t0", "t1"),
        settings={},
        parent_payload=parent,
    )


class ProtocolTest(unittest.TestCase):
    def test_the_root_is_only_scored_from_the_initial_policy(self):
        domain = Recording()
        result = domain.evaluate(job([], b""))
        self.assertEqual(
            domain.calls,
            [("score", [], "t0", seeds.target_seed(42, 0)), ("score", [], "t1", seeds.target_seed(42, 1))],
        )
        self.assertEqual((result.score, result.policy_change), (10.0, 0.0))
        self.assertEqual((result.source_steps, result.source_episodes, result.capped_configurations), (0, 0, 0))
        self.assertEqual((result.target_steps, result.target_episodes), (60, 6))
        self.assertEqual(result.child_policy, [])

    def test_a_node_trains_a_copy_then_scores_fresh_copies_of_the_child(self):
        domain = Recording()
        result = domain.evaluate(job(["a", "b"], pickle.dumps(["a"])))
        self.assertEqual(
            domain.calls,
            [
                ("train", ["a"], "b", seeds.configuration_seed(42, 0)),
                ("change", ["a"], ["a", "b"]),
                ("score", ["a", "b"], "t0", seeds.target_seed(42, 0)),
                ("score", ["a", "b"], "t1", seeds.target_seed(42, 1)),
            ],
        )
        # Each target's copy had 2 entries, then "scored": 30 each, the mean is 30.
        self.assertEqual(result.score, 30.0)
        self.assertEqual(result.child_policy, ["a", "b"])
        self.assertEqual((result.source_steps, result.source_episodes, result.capped_configurations), (100, 7, 1))
        self.assertEqual(result.policy_change, 0.25)
        result.check()

    def test_k_scorings_run_in_one_job_with_their_seeds_and_give_the_mean_and_its_stderr(self):
        class Seeded(Recording):
            """Scores the seed's last digit, so that the two scorings differ."""

            def score(self, policy, task, seed):
                self.calls.append(("score", list(policy), task, seed))
                return cursus.Scored(total_return=float(seed % 10), steps=30, episodes=3)

        domain = Seeded()
        twice = cursus.Job(("a",), 42, dataclasses_replace(SETTINGS, score_seeds=2), ("t0", "t1"), {}, pickle.dumps([]))
        result = domain.evaluate(twice)
        scorings = [(k, j) for k in range(2) for j in range(2)]
        self.assertEqual(
            [call[3] for call in domain.calls if call[0] == "score"],
            [seeds.scoring_seed(42, k, j) for k, j in scorings],
        )
        self.assertEqual(seeds.scoring_seed(42, 0, 1), seeds.target_seed(42, 1))
        # Each scoring's score is the mean over the two targets; the node's, the mean of the two.
        per_scoring = [(seeds.scoring_seed(42, k, 0) % 10 + seeds.scoring_seed(42, k, 1) % 10) / 2 for k in range(2)]
        self.assertNotEqual(per_scoring[0], per_scoring[1])
        self.assertEqual(result.score, (per_scoring[0] + per_scoring[1]) / 2)
        # Two scores a, b: sd |a - b| / sqrt(2), over sqrt(2): |a - b| / 2.
        self.assertAlmostEqual(result.score_stderr, abs(per_scoring[0] - per_scoring[1]) / 2, places=12)
        self.assertEqual((result.target_steps, result.target_episodes), (120, 12))
        self.assertEqual((result.source_steps, result.source_episodes), (100, 7))
        result.check("a", 2)
        once = Seeded().evaluate(job(["a"], pickle.dumps([])))
        self.assertIsNone(once.score_stderr)
        self.assertEqual(once.score, per_scoring[0])

    def test_a_standard_error_is_given_exactly_for_k_of_two_or_more(self):
        good = protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None)
        good.check(None, 1)
        with self.assertRaises(ValueError) as raised:
            protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None).check(None, 3)
        self.assertIn("score_stderr is None, but the job scores every node 3 times", str(raised.exception))
        with self.assertRaises(ValueError) as raised:
            protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None, score_stderr=0.5).check(None, 1)
        self.assertIn("score_stderr is 0.5, but the job scores every node once", str(raised.exception))
        for bad in (float("nan"), -1.0, float("inf"), "0.5"):
            with self.assertRaises(ValueError) as raised:
                protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None, score_stderr=bad).check(None, 2)
            self.assertIn("score_stderr must be a finite number >= 0", str(raised.exception))
        protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None, score_stderr=0).check(None, 2)

    def test_mean_and_stderr_match_the_rust_definition(self):
        self.assertEqual(protocol.mean_and_stderr([-3.25]), (-3.25, None))
        # 1, 2, 6: mean 3, squares 14, sample variance 7, sd sqrt(7), over sqrt(3).
        mean, stderr = protocol.mean_and_stderr([1.0, 2.0, 6.0])
        self.assertEqual(mean, 3.0)
        self.assertAlmostEqual(stderr, (7 / 3) ** 0.5, places=12)
        self.assertEqual(protocol.mean_and_stderr([5.0, 5.0]), (5.0, 0.0))

    def test_same_seed_same_result(self):
        first = Recording().evaluate(job(["a"], pickle.dumps([]), seed=7))
        second = Recording().evaluate(job(["a"], pickle.dumps([]), seed=7))
        self.assertEqual(first, second)

    def test_a_hook_returning_the_wrong_type_is_named(self):
        class Sloppy(Recording):
            def train(self, policy, task, seed):
                return policy

        with self.assertRaises(TypeError) as raised:
            Sloppy().evaluate(job(["a"], pickle.dumps([])))
        self.assertIn("train must return cursus.Trained", str(raised.exception))

    def test_results_outside_the_coordinators_bounds_are_named(self):
        good = protocol.Evaluation(1.0, 0.5, 10, 2, 10, 2, 1, None)
        good.check()
        for field, bad in (
            ("score", float("nan")),
            ("score", 2.0**60),
            ("policy_change", 1.5),
            ("source_steps", -1),
            ("target_episodes", 2.5),
            ("capped_configurations", 3),
        ):
            with self.subTest(field):
                evaluation = protocol.Evaluation(**{**good.__dict__, field: bad})
                with self.assertRaises(ValueError) as raised:
                    evaluation.check()
                self.assertIn(field, str(raised.exception))

    def test_step_counts_of_any_integer_type_are_taken_as_ints(self):
        class Index:
            """An integer type of another library: it has `__index__`, as numpy's integers do."""

            def __init__(self, value):
                self.value = value

            def __index__(self):
                return self.value

        class Counting(Recording):
            def train(self, policy, task, seed):
                return cursus.Trained(policy + [task], steps=Index(100), episodes=Index(7))

        result = Counting().evaluate(job(["a"], pickle.dumps([])))
        self.assertEqual((result.source_steps, result.source_episodes), (100, 7))
        self.assertIs(type(result.source_steps), int)
        evaluation = protocol.Evaluation(1.0, 0.5, Index(10), Index(2), Index(10), Index(2), Index(1), None)
        evaluation.check("a")
        self.assertEqual((evaluation.source_steps, evaluation.capped_configurations), (10, 1))
        self.assertIs(type(evaluation.target_steps), int)

    def test_numpy_numbers_are_taken(self):
        try:
            import numpy
        except ImportError:
            self.skipTest("numpy is not installed")
        evaluation = protocol.Evaluation(
            numpy.float32(1.5), numpy.float64(0.5), numpy.int64(10), numpy.uint32(2), numpy.int32(3), 2, 0, None
        )
        evaluation.check("a")
        self.assertEqual((evaluation.score, evaluation.source_steps, evaluation.source_episodes), (1.5, 10, 2))
        self.assertIs(type(evaluation.source_steps), int)
        self.assertIs(type(evaluation.score), float)

    def test_a_training_of_no_step_is_refused_naming_the_hook(self):
        for steps, episodes in ((0, 5), (5, 0), (True, 5), (-3, 5), (2.0, 5)):
            with self.subTest(steps=steps, episodes=episodes):

                class Free(Recording):
                    def train(self, policy, task, seed, steps=steps, episodes=episodes):
                        return cursus.Trained(policy + [task], steps=steps, episodes=episodes)

                with self.assertRaises(ValueError) as raised:
                    Free().evaluate(job(["a"], pickle.dumps([])))
                message = str(raised.exception)
                self.assertTrue(message.startswith("train returned "), message)
                self.assertIn("for task 'a'", message)

    def test_only_the_root_may_report_no_source_step(self):
        root = protocol.Evaluation(1.0, 0.0, 0, 0, 10, 2, 0, None)
        root.check()
        root.check(None)
        for steps, episodes in ((0, 0), (0, 3), (3, 0)):
            with self.subTest(steps=steps, episodes=episodes):
                evaluation = protocol.Evaluation(1.0, 0.0, steps, episodes, 10, 2, 0, None)
                with self.assertRaises(ValueError) as raised:
                    evaluation.check("a")
                self.assertIn("for a node that appends 'a'", str(raised.exception))


if __name__ == "__main__":
    unittest.main()


class Testing(Recording):
    """A test phase: episode e of target task i returns 10·(policy length) + i + e."""

    def test(self, policy, task, seed):
        self.calls.append(("test", list(policy), task, seed))
        policy.append("tested")  # must not leak into the next task's copy
        index = int(task[1:])
        return cursus.Tested(returns=[10.0 * len(policy) + index + e for e in range(5)], steps=50)


class TestPhaseTest(unittest.TestCase):
    def test_each_test_task_gets_a_fresh_copy_and_the_curve_is_the_mean_over_tasks(self):
        domain = Testing()
        trained = pickle.dumps(["a"], protocol=5)
        tested = protocol.test_phase(domain, dataclasses_replace(job(["a"], trained, seed=9), kind=protocol.TEST))
        self.assertEqual(
            domain.calls,
            [("test", ["a"], "t0", seeds.mix_seed(9, 0)), ("test", ["a"], "t1", seeds.mix_seed(9, 1))],
        )
        # Policy length 2 (the copy's "a" plus "tested"): returns 20 + i + e.
        self.assertEqual(tested.curve, [20.5 + e for e in range(5)])
        self.assertEqual(tested.score, (110.0 + 115.0) / 2)  # the mean of the tasks' summed returns
        self.assertEqual((tested.steps, tested.episodes), (100, 10))

    def test_a_test_hook_with_the_wrong_number_of_returns_is_an_error_naming_the_count(self):
        class Short(Testing):
            def test(self, policy, task, seed):
                return cursus.Tested(returns=[1.0, 2.0], steps=2)

        with self.assertRaisesRegex(ValueError, "2 returns for task 't0'.*test_episodes = 5"):
            protocol.test_phase(Short(), job([], b""))

    def test_a_domain_without_the_test_hook_says_what_to_add(self):
        with self.assertRaisesRegex(NotImplementedError, "needs the `test` hook"):
            protocol.test_phase(Recording(), job([], b""))
