#!/usr/bin/env python3
"""Generates the message module of the Cursus wire contract into python/cursus/_proto/.

    python python/tools/generate_stubs.py           # (re)write the committed module
    python python/tools/generate_stubs.py --check   # exit 1 if it differs from a fresh generation

The source is proto/cursus/v1/cursus.proto; the generator is grpcio-tools, at the version the
`dev` extra of python/pyproject.toml pins (another version writes other bytes). Only the
message module is generated: the client stub is made at run time from the service descriptor
that module holds (`cursus/connection.py`), so no generated service code is kept.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import tempfile

PYTHON_DIR = pathlib.Path(__file__).resolve().parent.parent
REPO = PYTHON_DIR.parent
PROTO_ROOT = REPO / "proto"
PROTO_FILE = "cursus/v1/cursus.proto"
OUTPUT = PYTHON_DIR / "cursus" / "_proto"
GENERATED = ("cursus_pb2.py",)


def generate() -> dict[str, bytes]:
    """The files grpcio-tools makes now, by name."""
    from grpc_tools import protoc  # the `dev` extra

    with tempfile.TemporaryDirectory() as out:
        arguments = [
            "grpc_tools.protoc",
            f"-I{PROTO_ROOT}",
            f"--python_out={out}",
            PROTO_FILE,
        ]
        if protoc.main(arguments) != 0:
            sys.exit(f"grpcio-tools failed on {PROTO_ROOT / PROTO_FILE}")
        folder = pathlib.Path(out) / "cursus" / "v1"
        return {name: (folder / name).read_bytes() for name in GENERATED}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare instead of writing")
    args = parser.parse_args()
    files = generate()
    if args.check:
        stale = [
            name
            for name, content in files.items()
            if not (OUTPUT / name).exists() or (OUTPUT / name).read_bytes() != content
        ]
        if stale:
            sys.exit(
                f"stubs out of date in {OUTPUT}: {', '.join(stale)} differ from a fresh generation "
                f"of {PROTO_FILE}; run python/tools/generate_stubs.py"
            )
        print(f"stubs match a fresh generation of {PROTO_FILE}: {', '.join(files)}")
        return
    for name, content in files.items():
        (OUTPUT / name).write_bytes(content)
    print(f"wrote {', '.join(files)} to {OUTPUT}")


if __name__ == "__main__":
    main()
