#!/usr/bin/env python3
"""Throughput of one Python worker with an instant domain, beside the Rust worker's and beside
the same hooks called in a plain loop.

Starts a real `cursus coordinator` on loopback twice over a whole tree of the same shape (10
sources, curricula of length <= 3: 821 nodes):
1. an external domain, `instant`, whose hooks return at once, served by one Python worker (this
   SDK, `cursus.serve`, in this process);
2. the synthetic domain (common/src/domain/synthetic/task_file.rs: formula, no RL), served by one
   Rust `cursus worker`.
Each is timed from the worker's start to its end (the run finished), so the figures hold the
coordinator's search, cache and gRPC costs as well as the worker's (the Python worker's CPU time,
this process's, is given too: its own share). Then
3. the plain loop: the evaluations of run 1, in its order, made by calling the same hooks as the
   SDK's protocol does (`initial_policy` or `deserialize` of the parent's payload, `train`,
   `policy_change`, `serialize`, then `deserialize` and `score` for each target task), the
   parents' payloads held in a dict: no envelope, digest, coordinator or gRPC. Its scores are
   checked against the run's.
The SDK's overhead per evaluation is (1's time - 3's time) / evaluations, the figure of the 1 ms
goal; 1 - 2 is the Python worker's cost over the Rust worker. Prints one JSON line.

`--policy-mib M` makes every child policy M MiB of incompressible bytes, in both domains (a
Python policy is its count, a tag drawn from the training seed, and M MiB of random bytes made
once), to time large policies; with `--sources 3` (16 nodes) it stays short.

    python python/benchmarks/worker_throughput.py --cursus target/release/cursus
    python python/benchmarks/worker_throughput.py --cursus target/release/cursus --sources 3 --policy-mib 48
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import pathlib
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time

import cursus

TOKEN = "benchmark-token"


class Instant(cursus.Domain):
    """Hooks that return at once: a policy is a number, training adds one, the score is it."""

    name = "instant"
    version = 1

    def initial_policy(self):
        return 0

    def train(self, policy, task, seed):
        return cursus.Trained(policy + 1, steps=1, episodes=1)

    def score(self, policy, task, seed):
        return cursus.Scored(float(policy), steps=1, episodes=1)


class Heavy(cursus.Domain):
    """Instant hooks over a large policy: (count, tag, blob), its payload the count and tag (8
    bytes each) and the blob, `size` random bytes made once; training counts one and takes the
    training seed as its tag, so that every node's child policy is a different one."""

    name = "instant"
    version = 1

    def __init__(self, size: int):
        self.blob = os.urandom(size)

    def initial_policy(self):
        return (0, 0, self.blob)

    def train(self, policy, task, seed):
        return cursus.Trained((policy[0] + 1, seed, policy[2]), steps=1, episodes=1)

    def score(self, policy, task, seed):
        return cursus.Scored(float(policy[0]), steps=1, episodes=1)

    def serialize(self, policy):
        return b"".join((struct.pack("<QQ", policy[0], policy[1]), policy[2]))

    def deserialize(self, data):
        count, tag = struct.unpack_from("<QQ", data)
        return (count, tag, memoryview(data)[16:])


def start_coordinator(cursus_binary: str, folder: pathlib.Path, run: list[str]) -> tuple[subprocess.Popen, str]:
    """A coordinator on a free loopback port running `run`; returns it and its URL."""
    process = subprocess.Popen(
        [
            cursus_binary,
            "coordinator",
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            str(folder / "token"),
            "--cache-dir",
            str(folder / "cache"),
            "--output",
            str(folder / "results.json"),
            "--budget",
            "unlimited",
            "--max-length",
            "3",
            *run,
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "RUST_LOG": "info"},
    )
    for line in process.stderr:
        found = re.search(r"address=(\S+)", line)
        if "listening" in line and found:
            threading.Thread(target=lambda: process.stderr.read(), daemon=True).start()
            return process, f"http://{found.group(1)}"
    raise SystemExit(f"the coordinator did not start: {' '.join(run)}")


def evaluations(folder: pathlib.Path) -> list[dict]:
    """The run's evaluations (results.json), each checked to be one made by a worker, not the cache."""
    results = json.loads((folder / "results.json").read_text())
    made = [evaluation for evaluation in results["evaluations"] if not evaluation["from_cache"]]
    if len(made) != results["trained"]:
        raise SystemExit(
            f"results.json: {len(made)} evaluations not from the cache, but trained = {results['trained']}"
        )
    return made


def plain_loop(domain, made: list[dict], targets: list[str]) -> float:
    """Seconds to make the evaluations `made` by calling `domain`'s hooks in a loop, as the SDK's
    protocol calls them (module header); raises if a score differs from the run's."""
    payloads: dict[tuple, bytes] = {}
    scores = []
    started = time.perf_counter()
    for index, evaluation in enumerate(made):
        curriculum = tuple(evaluation["curriculum"])
        if curriculum:
            parent = payloads[curriculum[:-1]]
            policy, before = domain.deserialize(parent), domain.deserialize(parent)
            policy = domain.train(policy, curriculum[-1], index).policy
            domain.policy_change(before, policy)
        else:
            policy = domain.initial_policy()
        payload = payloads[curriculum] = domain.serialize(policy)
        total = 0.0
        for target, task in enumerate(targets):
            total += domain.score(domain.deserialize(payload), task, target).total_return
        scores.append(total / len(targets))
    seconds = time.perf_counter() - started
    if scores != [evaluation["score"] for evaluation in made]:
        raise SystemExit("the plain loop's scores differ from the run's")
    return seconds


def python_run(cursus_binary: str, folder: pathlib.Path, sources: list[str], domain) -> tuple[list[dict], float, float]:
    """The Python worker's run: its evaluations, wall-clock seconds and CPU seconds."""
    (folder / "tasks.toml").write_text(
        'format = "cursus-external-tasks"\nversion = 1\ndomain = "instant"\ndomain-version = 1\n'
        f'sources = {json.dumps(sources)}\ntarget-training = ["t"]\ntarget-test = ["t"]\n'
    )
    coordinator, url = start_coordinator(
        cursus_binary, folder, ["--domain", "external", "--tasks", str(folder / "tasks.toml")]
    )
    started, cpu = time.perf_counter(), time.process_time()
    code = cursus.serve(domain, url, token=TOKEN, name="python-bench", handle_signals=False)
    seconds = time.perf_counter() - started
    cpu = time.process_time() - cpu  # this process's threads: the SDK's and gRPC's
    if code != 0 or coordinator.wait(60) != 0:
        raise SystemExit(f"the Python run failed: worker exit {code}, coordinator exit {coordinator.returncode}")
    return evaluations(folder), seconds, cpu


def rust_run(
    cursus_binary: str, folder: pathlib.Path, sources: list[str], policy_bytes: int
) -> tuple[list[dict], float]:
    (folder / "synthetic.txt").write_text(f"sources {' '.join(sources)}\npolicy-bytes {policy_bytes}\n")
    coordinator, url = start_coordinator(
        cursus_binary, folder, ["--domain", "synthetic", "--tasks", str(folder / "synthetic.txt")]
    )
    started = time.perf_counter()
    worker = subprocess.run(
        [
            cursus_binary,
            "--quiet",
            "worker",
            "--coordinator",
            url,
            "--token-file",
            str(folder / "token"),
            "--name",
            "rust-bench",
        ],
        check=False,  # the exit code is checked below, with the coordinator's
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    seconds = time.perf_counter() - started
    if worker.returncode != 0 or coordinator.wait(60) != 0:
        raise SystemExit(
            f"the Rust run failed: worker exit {worker.returncode}, coordinator exit {coordinator.returncode}"
        )
    return evaluations(folder), seconds


def figures_of(made: list[dict], seconds: float) -> dict:
    return {
        "evaluations": len(made),
        "seconds": round(seconds, 3),
        "evaluations_per_second": round(len(made) / seconds, 1),
        "ms_per_evaluation": round(1000 * seconds / len(made), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cursus", default=shutil.which("cursus") or "target/release/cursus", help="the cursus binary")
    parser.add_argument("--sources", type=int, default=10, help="source tasks (10: 821 nodes; 3: 16)")
    parser.add_argument("--policy-mib", type=float, default=0, help="child policies of this many MiB (0: tiny ones)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    sources = [f"s{index}" for index in range(args.sources)]
    policy_bytes = int(args.policy_mib * (1 << 20))
    domain = Heavy(policy_bytes) if policy_bytes else Instant()
    figures = {}
    with tempfile.TemporaryDirectory() as folder:
        folder = pathlib.Path(folder)
        (folder / "token").write_text(TOKEN)
        made, seconds, cpu = python_run(args.cursus, folder, sources, domain)
    figures["python"] = figures_of(made, seconds)
    figures["python"]["cpu_ms_per_evaluation"] = round(1000 * cpu / len(made), 3)
    with tempfile.TemporaryDirectory() as folder:
        folder = pathlib.Path(folder)
        (folder / "token").write_text(TOKEN)
        figures["rust"] = figures_of(*rust_run(args.cursus, folder, sources, policy_bytes or 64))
    plain = plain_loop(domain, made, ["t"])
    figures["plain_loop"] = figures_of(made, plain)
    figures["sdk_overhead_ms_per_evaluation"] = round(1000 * (seconds - plain) / len(made), 3)
    figures["target_sdk_overhead_ms_per_evaluation"] = 1.0
    figures["python_over_rust_ms_per_evaluation"] = round(
        figures["python"]["ms_per_evaluation"] - figures["rust"]["ms_per_evaluation"], 3
    )
    figures["policy_bytes"] = policy_bytes or None
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
