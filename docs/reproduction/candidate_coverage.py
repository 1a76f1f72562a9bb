"""How many candidates the verified test scores need (docs/experiments.md, "Choosing M").

Reads an experiment's nodes.csv (columns seed, curriculum, train_score, test_score) and, for each
run seed s, takes as a stand-in for the truly best curriculum the one with the highest mean test
score over the *other* seeds (leave-one-out: seed s's own noisy score does not pick it). For each M
it prints how often that curriculum is among seed s's top M by the first test phase, among the top M
by the first test phase or by search score (the candidate set of `--verify-seeds`), and how much of
the leave-one-out achievable gain (best - empty, other seeds' means) the candidate set would lose
at most: the best leave-one-out mean among the candidates against the best overall.

Usage: python3 candidate_coverage.py EXPERIMENT_DIR/nodes.csv [M ...]
"""

import csv
import sys
from collections import defaultdict


def main() -> None:
    path = sys.argv[1]
    ms = [int(m) for m in sys.argv[2:]] or [1, 3, 5, 10, 15, 20, 30]
    test = defaultdict(dict)
    train = defaultdict(dict)
    with open(path, newline="") as file:
        for row in csv.DictReader(file):
            seed = int(row["seed"])
            test[seed][row["curriculum"]] = float(row["test_score"])
            train[seed][row["curriculum"]] = float(row["train_score"])
    seeds = sorted(test)
    curricula = sorted(test[seeds[0]])
    totals = {"test": defaultdict(int), "union": defaultdict(int)}
    lost = defaultdict(float)
    achievable = 0.0
    for seed in seeds:
        others = [other for other in seeds if other != seed]
        mean = {c: sum(test[o][c] for o in others) / len(others) for c in curricula}
        best = max(curricula, key=lambda c: mean[c])
        achievable += mean[best] - mean[""]
        by_test = sorted(curricula, key=lambda c: -test[seed][c])
        by_train = sorted(curricula, key=lambda c: -train[seed][c])
        for m in ms:
            top_test = set(by_test[:m])
            union = top_test | set(by_train[:m]) | {""}
            totals["test"][m] += best in top_test
            totals["union"][m] += best in union
            lost[m] += mean[best] - max(mean[c] for c in union)
    print(f"{len(seeds)} seeds, {len(curricula)} curricula; leave-one-out best per seed")
    print("M  in top M (test)  in candidates (top M test or train)  gain lost by the candidates")
    for m in ms:
        print(
            f"{m:<3} {totals['test'][m] / len(seeds):>15.0%}"
            f" {totals['union'][m] / len(seeds):>37.0%} {lost[m] / achievable:>27.1%}"
        )


if __name__ == "__main__":
    main()
