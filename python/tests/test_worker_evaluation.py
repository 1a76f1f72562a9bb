"""What the worker makes of an evaluation: the child policy's envelope, or the traceback it sends
as the result's error (user exceptions, results out of bounds, a whole-evaluation override)."""

import pickle
import unittest

import cursus
from cursus import envelope
from cursus.config import WorkerConfig
from cursus.worker import Finished, Worker

PROTOCOL = cursus.Protocol(2, 2, 10, cursus.ConvergenceSettings(1, 1.0, 1, 5))


def job(curriculum=("a",)):
    return cursus.Job(tuple(curriculum), 5, PROTOCOL, ("t",), {"k": 1}, pickle.dumps(0))


class Counting(cursus.Domain):
    name = "counting"

    def initial_policy(self):
        return 0

    def train(self, policy, task, seed):
        assert self.settings == {"k": 1} and self.protocol == PROTOCOL
        return cursus.Trained(policy + 1, steps=3, episodes=1)

    def score(self, policy, task, seed):
        return cursus.Scored(float(policy), steps=2, episodes=2)


class Raising(Counting):
    def score(self, policy, task, seed):
        raise KeyError("no such lake")


class OutOfBounds(Counting):
    def policy_change(self, old, new):
        return 2.0


class Free(Counting):
    """Trains at no cost: would under-charge the budget."""

    def train(self, policy, task, seed):
        return cursus.Trained(policy + 1, steps=0, episodes=1)


class FreeWhole(Counting):
    """Overrides the whole evaluation, reporting a non-root node that trained nothing."""

    def evaluate(self, job):
        return cursus.Evaluation(7.0, 0.5, 0, 0, 1, 1, 0, child_policy="mine")


class Whole(Counting):
    """Overrides the whole evaluation."""

    def evaluate(self, job):
        return cursus.Evaluation(7.0, 0.5, 1, 1, 1, 1, 0, child_policy="mine")


def evaluate(domain):
    # The channel connects lazily: nothing listens at port 1, and nothing is sent.
    return Worker(domain, WorkerConfig(coordinator="http://127.0.0.1:1", token="t", name="unit")).evaluate(job())


class WorkerEvaluationTest(unittest.TestCase):
    def test_a_result_carries_the_childs_envelope(self):
        finished = evaluate(Counting())
        self.assertIsInstance(finished, Finished)
        self.assertEqual((finished.evaluation.score, finished.evaluation.source_steps), (1.0, 3))
        self.assertEqual(pickle.loads(envelope.decode(finished.child)), 1)

    def test_a_user_exception_becomes_its_traceback(self):
        error = evaluate(Raising())
        self.assertIsInstance(error, str)
        self.assertTrue(error.startswith("Traceback (most recent call last)"), error)
        self.assertIn("in score", error)
        self.assertIn("KeyError: 'no such lake'", error)

    def test_a_result_out_of_bounds_is_a_failure_naming_the_field(self):
        error = evaluate(OutOfBounds())
        self.assertIn("policy_change must be a number in [0, 1], got 2.0", error)

    def test_a_training_of_no_step_is_a_failure_naming_the_hook(self):
        error = evaluate(Free())
        self.assertIsInstance(error, str)
        self.assertIn("ValueError: train returned steps=0 for task 'a'", error)
        error = evaluate(FreeWhole())
        self.assertIn("source_steps is 0 and source_episodes 0 for a node that appends 'a'", error)

    def test_a_whole_evaluation_override_is_used(self):
        finished = evaluate(Whole())
        self.assertEqual(finished.evaluation.score, 7.0)
        self.assertEqual(pickle.loads(envelope.decode(finished.child)), "mine")


if __name__ == "__main__":
    unittest.main()
