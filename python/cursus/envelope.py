"""The Cursus policy envelope for opaque policies (docs/policy-format.md, kind 3, `cursus.opaque.v1`).

Layout, little-endian: magic `CRSP`, u16 version 1, u8 kind 3, u8 reserved 0, u64 payload length,
u32 CRC-32 of the 16 header bytes followed by the payload, then the payload as one zlib stream.
A policy's digest is the lowercase hex SHA-256 of the envelope bytes. An envelope with an empty
payload is the root's parent: "no policy yet, start from `initial_policy()`".
"""

from __future__ import annotations

import hashlib
import struct
import zlib

MAGIC = b"CRSP"
VERSION = 1
KIND_OPAQUE = 3
FORMAT_TAG = "cursus.opaque.v1"
HEADER = struct.Struct("<4sHBBQ")
HEADER_BYTES = 20
MAX_PAYLOAD = 1 << 28
KIND_NAMES = {1: "tile-weights", 2: "q-table", 3: "opaque"}


class EnvelopeError(ValueError):
    """Bytes that are not a valid opaque policy envelope; the message says which rule failed."""


# Payloads of more than 4 samples are probed before compressing: a payload whose samples zlib
# cannot shrink by a tenth (random floats, an already compressed model) is stored as it is, in
# stored deflate blocks, which any zlib reader inflates, instead of spending seconds on it.
SAMPLE_BYTES = 1 << 14
SAMPLES = 4
STORE_ABOVE_RATIO = 0.9


def compression_level(payload: bytes) -> int:
    """6 (zlib's default) unless evenly spaced samples of `payload` do not compress: then 0."""
    if len(payload) <= SAMPLES * SAMPLE_BYTES:
        return 6
    stride = (len(payload) - SAMPLE_BYTES) // (SAMPLES - 1)
    samples = b"".join(payload[i * stride : i * stride + SAMPLE_BYTES] for i in range(SAMPLES))
    return 0 if len(zlib.compress(samples, 1)) > STORE_ABOVE_RATIO * len(samples) else 6


def encode(payload: bytes) -> bytes:
    """The envelope of `payload` (at most 256 MiB)."""
    payload = bytes(payload)
    if len(payload) > MAX_PAYLOAD:
        raise EnvelopeError(f"payload of {len(payload)} bytes exceeds the format's {MAX_PAYLOAD}")
    header = HEADER.pack(MAGIC, VERSION, KIND_OPAQUE, 0, len(payload))
    checksum = zlib.crc32(payload, zlib.crc32(header))
    return header + struct.pack("<I", checksum) + zlib.compress(payload, compression_level(payload))


def decode(data: bytes) -> bytes:
    """The payload of an opaque envelope, after every check of docs/policy-format.md."""
    data = bytes(data)
    if len(data) < HEADER_BYTES:
        raise EnvelopeError(f"truncated: {len(data)} bytes, an envelope has at least {HEADER_BYTES}")
    magic, version, kind, reserved, length = HEADER.unpack_from(data, 0)
    (checksum,) = struct.unpack_from("<I", data, 16)
    if magic != MAGIC:
        raise EnvelopeError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise EnvelopeError(f"unsupported version {version}, this reader knows {VERSION}")
    if kind not in KIND_NAMES:
        raise EnvelopeError(f"unknown kind {kind}")
    if reserved != 0:
        raise EnvelopeError(f"reserved byte is {reserved}, must be 0")
    if kind != KIND_OPAQUE:
        raise EnvelopeError(f"a {KIND_NAMES[kind]} policy, not an opaque one ({FORMAT_TAG})")
    body = data[HEADER_BYTES:]
    if length > min(MAX_PAYLOAD, 1032 * len(body)):
        raise EnvelopeError(f"declared payload length {length} is too large for {len(body)} body bytes")
    inflater = zlib.decompressobj()
    try:
        payload = inflater.decompress(body, length + 1)
    except zlib.error as error:
        raise EnvelopeError(f"the body does not inflate: {error}") from None
    if len(payload) < length:
        raise EnvelopeError(f"payload shorter than declared: {len(payload)} of {length} bytes")
    if len(payload) > length:
        raise EnvelopeError(f"payload longer than declared {length} bytes")
    if not inflater.eof:
        raise EnvelopeError("the zlib stream does not end")
    if inflater.unused_data or inflater.unconsumed_tail:
        raise EnvelopeError("bytes follow the zlib stream")
    if zlib.crc32(payload, zlib.crc32(data[0:16])) != checksum:
        raise EnvelopeError("checksum mismatch")
    return payload


def digest(data: bytes) -> str:
    """The lowercase hex SHA-256 of envelope bytes (how the wire names a policy)."""
    return hashlib.sha256(data).hexdigest()
