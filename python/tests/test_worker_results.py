"""How a result goes on the wire (`worker.result_messages`): its header, then the child policy in
chunks of at most 1 MiB made from views of it, which parse back to the same bytes."""

import os
import unittest

from cursus._proto import cursus_pb2 as pb
from cursus.worker import CHUNK_BYTES, result_messages, varint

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


if __name__ == "__main__":
    unittest.main()
