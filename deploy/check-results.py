#!/usr/bin/env python3
"""Checks a distributed run's results file against `cursus run`'s, for the deployment tests
(deploy/docker/compose-smoke.sh, deploy/slurm/slurm-test.sh).

    check-results.py DISTRIBUTED.json LOCAL.json [--log LOG] [--min-workers N] [--all-from-cache]

The best curriculum and every evaluated node (in commit order, with its score and costs) must be
equal; `from_cache` is left out of the comparison, since it depends on what was cached before.
--log: the coordinator's JSON log lines; at least --min-workers distinct workers (default 2) must
have evaluated nodes. --all-from-cache: every node must have come from the cache (a resumed run
that retrained nothing). Prints one line saying what was checked; exits 1 with the reason otherwise.
"""

import argparse
import json
import re
import sys


def load(path):
    try:
        with open(path, encoding="utf-8") as file:
            return json.load(file)
    except (OSError, ValueError) as error:
        sys.exit(f"check-results: cannot read results file {path}: {error}")


def without_from_cache(results):
    rows = [dict(row) for row in results["evaluations"]]
    for row in rows:
        row.pop("from_cache")
    return results["best"], rows


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("distributed")
    parser.add_argument("local")
    parser.add_argument("--log")
    parser.add_argument("--min-workers", type=int, default=2)
    parser.add_argument("--all-from-cache", action="store_true")
    parser.add_argument("--name", default="distributed run")
    args = parser.parse_args()

    distributed = load(args.distributed)
    local = load(args.local)
    if without_from_cache(distributed) != without_from_cache(local):
        sys.exit(f"check-results: {args.name}: the results in {args.distributed} differ from cursus run's")
    notes = []
    if args.all_from_cache:
        trained = [row for row in distributed["evaluations"] if not row["from_cache"]]
        if trained:
            sys.exit(f"check-results: {args.name}: {len(trained)} nodes were retrained, expected all from the cache")
        notes.append("all from the cache")
    if args.log:
        with open(args.log, encoding="utf-8", errors="replace") as file:
            log = file.read()
        workers = set(re.findall(r'"message":"node evaluated".*?"worker":"([^"]+)"', log))
        if len(workers) < args.min_workers:
            sys.exit(
                f"check-results: {args.name}: expected evaluations on {args.min_workers} workers, saw {sorted(workers)}"
            )
        notes.append(f"on workers {sorted(workers)}")
    best = " -> ".join(distributed["best"]["curriculum"]) or "(none)"
    print(
        f"{args.name}: ok: {len(distributed['evaluations'])} evaluations, best {best}, "
        f"identical to cursus run{', ' if notes else ''}{', '.join(notes)}"
    )


if __name__ == "__main__":
    main()
