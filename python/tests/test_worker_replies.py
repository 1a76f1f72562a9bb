"""What the worker says about a coordinator's replies: a run of a domain it does not serve (a WARN
naming both), and a TLS handshake failure with no --tls-ca (the exit's message names the flag)."""

import unittest

import grpc

import cursus
from cursus._proto import cursus_pb2 as pb
from cursus.config import WorkerConfig
from cursus.exits import REFUSED, WorkerExit
from cursus.worker import Worker


class Lake(cursus.Domain):
    name = "frozen-lake"

    def initial_policy(self):
        return 0


class HandshakeFailed(grpc.RpcError):
    """A failed call as grpc reports a certificate the channel does not trust."""

    def code(self):
        return grpc.StatusCode.UNAVAILABLE

    def details(self):
        return "failed to connect to all addresses; Ssl handshake failed: CERTIFICATE_VERIFY_FAILED"


def worker(url):
    # The channel connects lazily: nothing listens at port 1, and nothing is sent.
    return Worker(Lake(), WorkerConfig(coordinator=url, token="t", name="unit"))


class WorkerRepliesTest(unittest.TestCase):
    def test_a_run_of_another_domain_is_a_warning_naming_both(self):
        reply = pb.RegisterReply(worker_id="w", run_domain=pb.ServedDomain(name="frozenlake", version=1))
        with self.assertLogs("cursus.worker", "WARNING") as logs:
            worker("http://127.0.0.1:1").warn_if_not_serving(reply)
        self.assertEqual(len(logs.output), 1)
        self.assertIn("does not serve the run's domain", logs.output[0])
        self.assertIn("domain=frozen-lake run_domain='frozenlake' run_version=1", logs.output[0])

    def test_the_runs_own_domain_or_an_older_coordinator_is_no_warning(self):
        for reply in (
            pb.RegisterReply(worker_id="w", run_domain=pb.ServedDomain(name="frozen-lake", version=1)),
            pb.RegisterReply(worker_id="w"),
        ):
            with self.subTest(reply=str(reply)), self.assertNoLogs("cursus.worker", "WARNING"):
                worker("http://127.0.0.1:1").warn_if_not_serving(reply)

    def test_an_untrusted_certificate_without_a_ca_names_the_flag(self):
        with self.assertRaises(WorkerExit) as raised:
            worker("https://127.0.0.1:1").failed(HandshakeFailed())
        self.assertEqual(raised.exception.code, REFUSED)
        self.assertIn("no --tls-ca given", str(raised.exception))


if __name__ == "__main__":
    unittest.main()
