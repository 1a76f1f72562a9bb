"""How a result goes on the wire (`worker.result_messages`): its header, then the child policy in
chunks of at most 1 MiB made from views of it, which parse back to the same bytes; and how a
parent policy comes back: held as its payload, or fetched in chunks into one buffer and checked."""

import os
import pickle
import unittest

import cursus
from cursus import envelope
from cursus._proto import cursus_pb2 as pb
from cursus.config import WorkerConfig
from cursus.worker import CHUNK_BYTES, Worker, result_messages, varint

HEADER = pb.ResultHeader(worker_id="w", job_id="j", score=1.5)


def parsed(child):
    return [pb.ResultChunk.FromString(message) for message in result_messages(HEADER, child)]


class ResultMessagesTest(unittest.TestCase):
    def test_the_header_comes_first_then_the_policy_in_order(self):
        child = os.urandom(2 * CHUNK_BYTES + 1)
        chunks = parsed(child)
        self.assertEqual(chunks[0].header, HEADER)
        # Two whole chunks and the one byte left: 1 MiB, 1 MiB, 1.
        self.assertEqual([len(chunk.policy_data) for chunk in chunks[1:]], [CHUNK_BYTES, CHUNK_BYTES, 1])
        self.assertEqual(b"".join(chunk.policy_data for chunk in chunks[1:]), child)

    def test_a_policy_of_whole_chunks_has_no_empty_chunk_after_them(self):
        for size in (1, CHUNK_BYTES - 1, CHUNK_BYTES, 3 * CHUNK_BYTES):
            with self.subTest(size=size):
                child = os.urandom(size)
                chunks = parsed(child)
                expected = [min(CHUNK_BYTES, size - start) for start in range(0, size, CHUNK_BYTES)]
                self.assertEqual([len(chunk.policy_data) for chunk in chunks[1:]], expected)
                self.assertEqual(b"".join(chunk.policy_data for chunk in chunks[1:]), child)

    def test_no_policy_is_the_header_alone(self):
        self.assertEqual(parsed(b""), [pb.ResultChunk(header=HEADER)])

    def test_a_chunk_is_the_bytes_protobuf_makes(self):
        for part in (b"x", bytes(range(256)) * 700, os.urandom(CHUNK_BYTES)):
            message = list(result_messages(HEADER, part))[1]
            self.assertEqual(message, pb.ResultChunk(policy_data=part).SerializeToString())

    def test_a_bytearray_or_a_view_is_sent_as_its_bytes(self):
        child = os.urandom(CHUNK_BYTES + 10)
        for given in (bytearray(child), memoryview(child)):
            with self.subTest(type(given).__name__):
                self.assertEqual(b"".join(chunk.policy_data for chunk in parsed(given)[1:]), child)

    def test_chunks_are_made_one_at_a_time(self):
        # The generator holds a view of the policy, not a copy: after the header and one chunk the
        # policy's buffer is still exported (a bytearray cannot be resized while a view exists).
        child = bytearray(os.urandom(3 * CHUNK_BYTES))
        messages = result_messages(HEADER, child)
        next(messages), next(messages)
        with self.assertRaises(BufferError):
            child.extend(b"more")
        self.assertEqual(len(list(messages)), 2)

    def test_varints_are_protobufs(self):
        for value, expected in ((0, b"\x00"), (1, b"\x01"), (127, b"\x7f"), (128, b"\x80\x01"), (300, b"\xac\x02")):
            self.assertEqual(varint(value), expected)
        self.assertEqual(varint(CHUNK_BYTES), b"\x80\x80\x40")


class Counting(cursus.Domain):
    name = "counting"

    def initial_policy(self):
        return 0

    def train(self, policy, task, seed):
        return cursus.Trained(policy + 1, steps=1, episodes=1)

    def score(self, policy, task, seed):
        return cursus.Scored(float(policy), steps=1, episodes=1)


class Chunks:
    """FetchPolicy's stand-in: the envelope in the given chunk sizes; counts the calls."""

    def __init__(self, data, sizes):
        self.data, self.sizes, self.calls = data, sizes, 0

    def __call__(self, request, metadata, timeout):
        self.calls += 1
        start = 0
        for size in self.sizes:
            yield pb.PolicyChunk(data=self.data[start : start + size])
            start += size


def worker():
    # The channel connects lazily: nothing listens at port 1, and nothing is sent.
    return Worker(Counting(), WorkerConfig(coordinator="http://127.0.0.1:1", token="t", name="unit"))


class ParentPolicyTest(unittest.TestCase):
    def setUp(self):
        self.payload = os.urandom(3 * CHUNK_BYTES)
        self.data = envelope.encode(self.payload)
        self.reference = pb.PolicyRef(digest=envelope.digest(self.data), size_bytes=len(self.data))

    def test_a_fetched_parent_is_checked_decoded_and_then_held_as_its_payload(self):
        unit = worker()
        unit.stub.FetchPolicy = Chunks(self.data, [CHUNK_BYTES, CHUNK_BYTES, CHUNK_BYTES, len(self.data)])
        self.assertEqual(unit.parent_payload("w", self.reference, b""), self.payload)
        self.assertEqual(unit.parent_payload("w", self.reference, b""), self.payload)
        self.assertEqual(unit.stub.FetchPolicy.calls, 1, "the second time it is held")
        self.assertEqual(unit.policies.size, len(self.payload))

    def test_a_parent_sent_inline_is_decoded(self):
        self.assertEqual(worker().parent_payload("w", self.reference, self.data), self.payload)

    def test_a_fetch_of_more_or_fewer_bytes_than_declared_is_refused(self):
        for sizes, reason in (([len(self.data), 1], "more bytes than declared"), ([CHUNK_BYTES], "do not match")):
            with self.subTest(reason):
                unit = worker()
                unit.stub.FetchPolicy = Chunks(self.data + b"x", sizes)
                with self.assertRaises(ValueError) as raised:
                    unit.parent_payload("w", self.reference, b"")
                self.assertIn(reason, str(raised.exception))

    def test_a_child_is_held_as_its_payload_with_its_digest_computed_once(self):
        unit = worker()
        job = cursus.Job(
            ("a",), 5, cursus.Protocol(2, 2, 10, cursus.ConvergenceSettings(1, 1.0, 1, 5)), ("t",), {}, b""
        )
        finished = unit.evaluate(job)
        self.assertEqual(finished.digest, envelope.digest(finished.child))
        self.assertEqual(finished.payload, pickle.dumps(1, protocol=5))
        self.assertEqual(envelope.decode(finished.child), finished.payload)


if __name__ == "__main__":
    unittest.main()
