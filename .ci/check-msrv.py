#!/usr/bin/env python3
"""Checks the workspace's declared minimum Rust version (`rust-version` in Cargo.toml) against the
locked dependency graph: every package that declares a newer `rust-version` makes the declaration
false, and this script fails naming it. (Our own code is checked by clippy's `incompatible_msrv`
lint, which reads the same field.)"""

import json
import subprocess
import sys


def version(text):
    parts = (text.split(".") + ["0", "0"])[:3]
    return tuple(int(part) for part in parts)


metadata = json.loads(
    subprocess.run(
        ["cargo", "metadata", "--format-version", "1", "--locked"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
)
workspace = set(metadata["workspace_members"])
declared = {package["rust_version"] for package in metadata["packages"] if package["id"] in workspace}
if len(declared) != 1 or None in declared:
    sys.exit(f"check-msrv: every workspace crate must inherit one rust-version, found {declared}")
(ours,) = declared
newer = sorted(
    (package["name"], package["version"], package["rust_version"])
    for package in metadata["packages"]
    if package["id"] not in workspace
    and package.get("rust_version")
    and version(package["rust_version"]) > version(ours)
)
if newer:
    for name, release, needs in newer:
        print(f"check-msrv: {name} {release} needs Rust {needs}, the workspace declares {ours}")
    sys.exit(1)
print(f"check-msrv: {len(metadata['packages'])} packages, none needs more than Rust {ours}")
