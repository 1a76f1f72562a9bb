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
# A stored zlib stream (RFC 1950/1951): the zlib header of level 0, then blocks of at most 65535
# bytes, each a header byte (1 on the last block, else 0), LEN and its complement NLEN (u16
# little-endian) and the bytes; then the Adler-32 of the payload (u32 big-endian).
ZLIB_STORED_HEADER = b"\x78\x01"
STORED_BLOCK = 65535
BLOCK_HEADER = struct.Struct("<BHH")


def compression_level(payload) -> int:
    """6 (zlib's default) unless evenly spaced samples of `payload` do not compress: then 0."""
    if len(payload) <= SAMPLES * SAMPLE_BYTES:
        return 6
    stride = (len(payload) - SAMPLE_BYTES) // (SAMPLES - 1)
    samples = b"".join(payload[i * stride : i * stride + SAMPLE_BYTES] for i in range(SAMPLES))
    return 0 if len(zlib.compress(samples, 1)) > STORE_ABOVE_RATIO * len(samples) else 6


def encode(payload) -> bytes:
    """The envelope of `payload` (bytes-like, at most 256 MiB), made with one copy of it: the
    envelope's own bytes (compressed, or stored blocks joined once with the header)."""
    view = memoryview(payload).cast("B")
    if len(view) > MAX_PAYLOAD:
        raise EnvelopeError(f"payload of {len(view)} bytes exceeds the format's {MAX_PAYLOAD}")
    header = HEADER.pack(MAGIC, VERSION, KIND_OPAQUE, 0, len(view))
    checksum = struct.pack("<I", zlib.crc32(view, zlib.crc32(header)))
    if compression_level(view) != 0:
        return b"".join((header, checksum, zlib.compress(view, 6)))
    return b"".join((header, checksum, *stored_stream(view)))


def stored_stream(view: memoryview) -> list:
    """The parts of `view`'s zlib stream of stored blocks: headers, and views of the payload."""
    parts = [ZLIB_STORED_HEADER]
    starts = range(0, max(len(view), 1), STORED_BLOCK)
    for start in starts:
        block = view[start : start + STORED_BLOCK]
        parts.append(BLOCK_HEADER.pack(int(start == starts[-1]), len(block), len(block) ^ 0xFFFF))
        parts.append(block)
    parts.append(struct.pack(">I", zlib.adler32(view)))
    return parts


def read_stored(body: memoryview, length: int) -> bytes | None:
    """The payload of `body` if it is a zlib stream of stored blocks only, holding exactly `length`
    bytes, its Adler-32 right and nothing after it (joined once); None otherwise, for zlib to
    inflate it (or say why it cannot)."""
    if body[:2] != ZLIB_STORED_HEADER:
        return None
    parts, position, size = [], 2, 0
    while True:
        if position + BLOCK_HEADER.size > len(body):
            return None
        last, block, complement = BLOCK_HEADER.unpack_from(body, position)
        if last & 0x06 or block ^ complement != 0xFFFF:
            return None  # not a stored block (or a damaged one)
        position += BLOCK_HEADER.size
        size += block
        if size > length or position + block > len(body):
            return None
        parts.append(body[position : position + block])
        position += block
        if last & 1:
            break
    if size != length or len(body) != position + 4:
        return None
    payload = b"".join(parts)
    if struct.unpack_from(">I", body, position)[0] != zlib.adler32(payload):
        return None
    return payload


def decode(data) -> bytes:
    """The payload of an opaque envelope (bytes-like), after every check of docs/policy-format.md;
    a stream of stored blocks is read without inflating it, and the payload is copied once."""
    data = memoryview(data).cast("B")
    if len(data) < HEADER_BYTES:
        raise EnvelopeError(f"truncated: {len(data)} bytes, an envelope has at least {HEADER_BYTES}")
    magic, version, kind, reserved, length = HEADER.unpack_from(data, 0)
    (checksum,) = struct.unpack_from("<I", data, 16)
    if magic != MAGIC:
        raise EnvelopeError(f"bad magic {bytes(magic)!r}, expected {MAGIC!r}")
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
    payload = read_stored(body, length)
    if payload is not None:
        if zlib.crc32(payload, zlib.crc32(data[0:16])) != checksum:
            raise EnvelopeError("checksum mismatch")
        return payload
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
