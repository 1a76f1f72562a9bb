"""The opaque policy envelope: round trip, digest, and every decoding rule of docs/policy-format.md."""

import hashlib
import random
import struct
import unittest
import zlib

from cursus import envelope


class EnvelopeTest(unittest.TestCase):
    def test_round_trip_and_layout(self):
        for payload in (b"", b"x", bytes(range(256)) * 40):
            data = envelope.encode(payload)
            self.assertEqual(envelope.decode(data), payload)
            self.assertEqual(data[:8], b"CRSP\x01\x00\x03\x00")
            self.assertEqual(struct.unpack_from("<Q", data, 8)[0], len(payload))
            self.assertEqual(struct.unpack_from("<I", data, 16)[0], zlib.crc32(payload, zlib.crc32(data[:16])))

    def test_an_incompressible_payload_is_stored_and_a_compressible_one_compressed(self):
        incompressible = random.Random(7).randbytes(1 << 20)
        data = envelope.encode(incompressible)
        self.assertEqual(envelope.compression_level(incompressible), 0)
        self.assertEqual(data[20:22], b"\x78\x01", "a zlib stream at level 0 (stored blocks)")
        self.assertLess(len(data), len(incompressible) + 200)
        self.assertEqual(envelope.decode(data), incompressible)
        compressible = bytes(range(256)) * 4096
        self.assertEqual(envelope.compression_level(compressible), 6)
        self.assertLess(len(envelope.encode(compressible)), len(compressible) // 10)
        # Small payloads are compressed whatever they hold (no probe).
        self.assertEqual(envelope.compression_level(incompressible[:1000]), 6)

    def test_a_stored_stream_is_zlibs_and_is_read_without_inflating(self):
        # Around the 65535-byte block size: one block, one byte more, two whole blocks and more.
        for size in (65 * 1024 + 1, 65535 * 2, 65535 * 2 + 1, 300_001):
            with self.subTest(size=size):
                payload = random.Random(size).randbytes(size)
                data = envelope.encode(payload)
                self.assertEqual(envelope.compression_level(payload), 0)
                self.assertEqual(zlib.decompress(data[20:]), payload, "any zlib reader inflates it")
                self.assertEqual(len(data), 20 + 2 + 5 * -(-size // 65535) + size + 4)
                self.assertEqual(envelope.read_stored(memoryview(data)[20:], size), payload)
                self.assertEqual(envelope.decode(data), payload)
                self.assertEqual(envelope.decode(bytearray(data)), payload)
        payload = random.Random(1).randbytes(1 << 20)
        self.assertEqual(envelope.encode(bytearray(payload)), envelope.encode(memoryview(payload)))

    def test_zlibs_own_stored_streams_and_mixed_ones_decode(self):
        payload = random.Random(3).randbytes(100_000) + bytes(range(256)) * 400
        header = b"CRSP" + struct.pack("<HBBQ", 1, 3, 0, len(payload))
        checksum = struct.pack("<I", zlib.crc32(payload, zlib.crc32(header)))
        # zlib's level 0 (its own block sizes), and a stored block followed by compressed ones.
        raw = zlib.compressobj(6, zlib.DEFLATED, -15)
        body = b"\x78\x01\x00" + struct.pack("<HH", 60_000, 60_000 ^ 0xFFFF) + payload[:60_000]
        body += raw.compress(payload[60_000:]) + raw.flush() + struct.pack(">I", zlib.adler32(payload))
        self.assertIsNone(envelope.read_stored(memoryview(body), len(payload)), "a compressed block follows")
        for stream in (zlib.compress(payload, 0), body, zlib.compress(payload, 6)):
            self.assertEqual(envelope.decode(header + checksum + stream), payload)

    def test_a_damaged_stored_stream_is_refused_by_the_same_rules(self):
        good = envelope.encode(random.Random(5).randbytes(100_000))
        cases = {
            "does not inflate": good[:-1] + bytes([good[-1] ^ 1]),  # the Adler-32
            "bytes follow": good + b"\x00",
            "checksum mismatch": good[:16] + bytes([good[16] ^ 1]) + good[17:],
            "shorter than declared": good[:8] + struct.pack("<Q", 100_001) + good[16:],
        }
        for reason, data in cases.items():
            with self.subTest(reason):
                with self.assertRaises(envelope.EnvelopeError) as raised:
                    envelope.decode(data)
                self.assertIn(reason, str(raised.exception))

    def test_digest_is_hex_sha256_of_the_envelope(self):
        data = envelope.encode(b"policy")
        self.assertEqual(envelope.digest(data), hashlib.sha256(data).hexdigest())

    def test_a_rust_encoded_opaque_policy_decodes(self):
        # The Rust encoder stores payloads under 512 bytes as one stored deflate block: zlib
        # header 78 01, final stored block 01, LEN, NLEN, the bytes, Adler-32.
        payload = b"abc"
        header = b"CRSP" + struct.pack("<HBBQ", 1, 3, 0, 3)
        checksum = struct.pack("<I", zlib.crc32(payload, zlib.crc32(header)))
        stored = b"\x78\x01\x01\x03\x00\xfc\xff" + payload + struct.pack(">I", zlib.adler32(payload))
        self.assertEqual(envelope.decode(header + checksum + stored), payload)

    def test_every_violation_is_refused_with_its_reason(self):
        good = envelope.encode(b"some payload bytes")
        cases = {
            "truncated": good[:19],
            "bad magic": b"XRSP" + good[4:],
            "unsupported version": good[:4] + b"\x02\x00" + good[6:],
            "unknown kind": good[:6] + b"\x09" + good[7:],
            "reserved byte": good[:7] + b"\x01" + good[8:],
            "q-table policy": good[:6] + b"\x02" + good[7:],
            "too large": good[:8] + struct.pack("<Q", 1 << 40) + good[16:],
            "shorter than declared": good[:8] + struct.pack("<Q", 19) + good[16:],
            "longer than declared": good[:8] + struct.pack("<Q", 17) + good[16:],
            "bytes follow": good + b"\x00",
            "checksum mismatch": good[:16] + bytes([good[16] ^ 1]) + good[17:],
            "does not inflate": good[:20] + b"\xff\xff\xff",
        }
        for reason, data in cases.items():
            with self.subTest(reason):
                with self.assertRaises(envelope.EnvelopeError) as raised:
                    envelope.decode(data)
                self.assertIn(reason, str(raised.exception))


if __name__ == "__main__":
    unittest.main()
