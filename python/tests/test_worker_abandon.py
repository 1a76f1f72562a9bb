"""A job the coordinator says to abandon (past its evaluation deadline, design.md §6.1): the
heartbeat thread logs an ERROR naming it and starts the process again without leaving; a job it does not
run, or one told while draining, does not restart it."""

import unittest

import cursus
from cursus._proto import cursus_pb2 as pb
from cursus.config import WorkerConfig
from cursus.worker import Worker


class Quiet(cursus.Domain):
    name = "quiet"

    def initial_policy(self):
        return 0


class FakeStub:
    """Answers heartbeats with `abandon_jobs`; stops the worker's heartbeat loop after `beats`."""

    def __init__(self, worker, abandon_jobs, beats=3):
        self.worker, self.abandon_jobs, self.beats = worker, abandon_jobs, beats
        self.heartbeats, self.leaves = [], []

    def Heartbeat(self, request, metadata=None, timeout=None):
        self.heartbeats.append(list(request.running_jobs))
        if len(self.heartbeats) >= self.beats:
            self.worker.stopped.set()
        return pb.HeartbeatReply(known=True, abandon_jobs=self.abandon_jobs)

    def Leave(self, request, metadata=None, timeout=None):
        self.leaves.append(request.worker_id)
        return pb.LeaveReply()


def worker(abandon_jobs, running):
    # The channel connects lazily: nothing listens at port 1, and the fake stub answers instead.
    unit = Worker(Quiet(), WorkerConfig(coordinator="http://127.0.0.1:1", token="t", name="unit"))
    unit.worker_id, unit.heartbeat_interval, unit.running = "w-1", 0.001, set(running)
    unit.stub = FakeStub(unit, abandon_jobs)
    unit.restarts = []
    unit.restart = lambda: unit.restarts.append(sorted(unit.running))
    return unit


class WorkerAbandonTest(unittest.TestCase):
    def test_an_abandoned_running_job_restarts_the_process_without_leaving(self):
        unit = worker(["job-7"], ["job-7"])
        with self.assertLogs("cursus.worker", "ERROR") as logs:
            unit.heartbeat_loop()
        self.assertEqual(unit.restarts, [["job-7"]])
        # No leave: the registration outlives the restart, so a coordinator whose run ends
        # meanwhile lingers for the restarted process.
        self.assertEqual(unit.stub.leaves, [])
        self.assertEqual(unit.stub.heartbeats, [["job-7"]], "no heartbeat after the restart began")
        self.assertIn("job abandoned", logs.output[0])
        self.assertIn("job=job-7", logs.output[0])

    def test_an_abandon_for_a_job_it_does_not_run_changes_nothing(self):
        unit = worker(["job-7"], ["job-8"])
        unit.heartbeat_loop()
        self.assertEqual((unit.restarts, unit.stub.leaves), ([], []))
        self.assertEqual(len(unit.stub.heartbeats), 3)

    def test_while_draining_the_drain_grace_ends_the_worker_instead(self):
        unit = worker(["job-7"], ["job-7"])
        unit.shutdown.set()
        with self.assertLogs("cursus.worker", "ERROR") as logs:
            unit.heartbeat_loop()
        self.assertEqual((unit.restarts, unit.stub.leaves), ([], []))
        self.assertIn("while draining", logs.output[0])


if __name__ == "__main__":
    unittest.main()
