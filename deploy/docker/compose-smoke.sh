#!/usr/bin/env bash
# The docker-compose deployment, checked end to end: builds cursus:local from this checkout, runs
# deploy/docker-compose.yml with a coordinator and two worker containers on a Block Dude search,
# and checks that the run finished, both workers took part, and the results equal `cursus run`'s.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
compose=(docker-compose -f "$root/deploy/docker-compose.yml" -p "cursus-smoke-$$")
export CURSUS_TOKEN="smoke-$$-$RANDOM" CURSUS_BUDGET=400k
work="$(mktemp -d)"
cleanup() {
  "${compose[@]}" down -v >/dev/null 2>&1 || true
  rm -rf "$work"
}
trap cleanup EXIT

"$root/deploy/docker/build-image.sh"
"${compose[@]}" up -d --scale worker=2 >/dev/null 2>&1
coordinator="$("${compose[@]}" ps -q coordinator)"
status="$(timeout 600 docker wait "$coordinator")"
"${compose[@]}" logs --no-color >"$work/compose.log" 2>&1
if [ "$status" != 0 ]; then
  tail -40 "$work/compose.log"
  echo "compose smoke: the coordinator exited with $status" >&2
  exit 1
fi
docker cp "$coordinator:/data/results/compose.json" "$work/distributed.json"
(cd "$work" && "$root/target/release/cursus" run --budget "$CURSUS_BUDGET" --output local.json >/dev/null 2>&1)
python3 - "$work/distributed.json" "$work/local.json" "$work/compose.log" <<'PY'
import json, re, sys
def evaluations(path):
    results = json.load(open(path))
    rows = results["evaluations"]
    for row in rows:
        row.pop("from_cache")
    return results["best"], rows
distributed, local = evaluations(sys.argv[1]), evaluations(sys.argv[2])
workers = set(re.findall(r'"message":"node evaluated".*?"worker":"([^"]+)"', open(sys.argv[3]).read()))
if len(workers) < 2:
    sys.exit(f"compose smoke: expected evaluations on 2 workers, saw {sorted(workers)}")
if distributed != local:
    sys.exit("compose smoke: the distributed results differ from cursus run's")
print(f"compose smoke: ok: {len(distributed[1])} evaluations on workers {sorted(workers)}, "
      f"best {' -> '.join(distributed[0]['curriculum']) or '(none)'}, identical to cursus run")
PY
