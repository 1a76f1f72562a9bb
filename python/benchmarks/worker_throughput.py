#!/usr/bin/env python3
"""Throughput of one Python worker with an instant domain, beside the Rust worker's.

Starts a real `cursus coordinator` on loopback twice over a whole tree of the same shape (10
sources, curricula of length <= 3: 821 nodes):
1. an external domain, `instant`, whose hooks return at once, served by one Python worker (this
   SDK, `cursus.serve`, in this process);
2. the synthetic domain (common/src/domain/synthetic/task_file.rs: formula, no RL), served by one
   Rust `cursus worker`.
Each is timed from the worker's start to its end (the run finished), so the figures hold the
coordinator's search, cache and gRPC costs as well as the worker's; the difference per evaluation
is the Python SDK's overhead over the Rust worker. Prints one JSON line.

    python python/benchmarks/worker_throughput.py --cursus target/release/cursus
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import pathlib
import re
import shutil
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


def evaluations(folder: pathlib.Path) -> int:
    return json.loads((folder / "results.json").read_text())["trained"]


def python_run(cursus_binary: str, folder: pathlib.Path, sources: list[str]) -> tuple[int, float]:
    (folder / "tasks.toml").write_text(
        'format = "cursus-external-tasks"\nversion = 1\ndomain = "instant"\ndomain-version = 1\n'
        f'sources = {json.dumps(sources)}\ntarget-training = ["t"]\ntarget-test = ["t"]\n'
    )
    coordinator, url = start_coordinator(
        cursus_binary, folder, ["--domain", "external", "--tasks", str(folder / "tasks.toml")]
    )
    started = time.perf_counter()
    code = cursus.serve(Instant(), url, token=TOKEN, name="python-bench", handle_signals=False)
    seconds = time.perf_counter() - started
    if code != 0 or coordinator.wait(60) != 0:
        raise SystemExit(f"the Python run failed: worker exit {code}, coordinator exit {coordinator.returncode}")
    return evaluations(folder), seconds


def rust_run(cursus_binary: str, folder: pathlib.Path, sources: list[str]) -> tuple[int, float]:
    (folder / "synthetic.txt").write_text(f"sources {' '.join(sources)}\npolicy-bytes 64\n")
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cursus", default=shutil.which("cursus") or "target/release/cursus", help="the cursus binary")
    parser.add_argument("--sources", type=int, default=10, help="source tasks (10: 821 nodes)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    sources = [f"s{index}" for index in range(args.sources)]
    figures = {}
    for label, run in (("python", python_run), ("rust", rust_run)):
        with tempfile.TemporaryDirectory() as folder:
            folder = pathlib.Path(folder)
            (folder / "token").write_text(TOKEN)
            count, seconds = run(args.cursus, folder, sources)
        figures[label] = {
            "evaluations": count,
            "seconds": round(seconds, 3),
            "evaluations_per_second": round(count / seconds, 1),
            "ms_per_evaluation": round(1000 * seconds / count, 3),
        }
    figures["python_overhead_ms_per_evaluation"] = round(
        figures["python"]["ms_per_evaluation"] - figures["rust"]["ms_per_evaluation"], 3
    )
    figures["target_python_evaluations_per_second"] = 500
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
