#!/usr/bin/env bash
# The compose deployment, checked end to end with `docker compose` (the plugin) or, failing that,
# `docker-compose`: builds an image from this checkout (deploy/docker/build-image.sh, tagged for
# this test and removed after it), then runs deploy/docker-compose.yml exactly as documented,
# attached, under a time limit:
#
#   1. `config` and `ps` work without CURSUS_TOKEN set;
#   2. `up --scale worker=2 --exit-code-from coordinator` on a fresh volume returns by itself with
#      the coordinator's status 0, both workers evaluated nodes, and the results file (found from
#      the coordinator's `run finished` log line) equals `cursus run`'s (best and evaluations,
#      `from_cache` left out: deploy/check-results.py);
#   3. the same `up` again on the warm volume — a run that finishes from the cache, which used to
#      leave `up` waiting for ever on workers retrying a coordinator that was gone — returns by
#      itself with status 0, every node from the cache, same results;
#   4. `up` with CURSUS_DOMAIN=keycorridor (and a small CURSUS_BUDGET, nothing else: no task file)
#      returns by itself with status 0, and its results file equals `cursus run --domain
#      keycorridor`'s: the coordinator takes the domain's shipped task file itself;
#   5. `up` with an empty CURSUS_TOKEN returns by itself with the coordinator's status 2 and a
#      message naming the token.
#
# Every compose command's output goes to a log in the work directory, shown when a step fails.
# The compose project (containers, network, volume) and the image are removed at the end.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
limit="${CURSUS_SMOKE_TIMEOUT:-600}" # seconds each `up` may take

fail() {
  echo "compose smoke: $*" >&2
  exit 1
}
if docker compose version >/dev/null 2>&1; then
  compose=(docker compose)
elif command -v docker-compose >/dev/null 2>&1; then
  compose=(docker-compose)
else
  fail "neither 'docker compose' (the Compose plugin) nor 'docker-compose' is installed"
fi
docker info >/dev/null || fail "no Docker engine answers ('docker info' failed)"

project="cursus-smoke-$$"
compose+=(-f "$root/deploy/docker-compose.yml" -p "$project")
export CURSUS_IMAGE="cursus-smoke:$$" CURSUS_BUDGET=2M # the default search: long enough for both workers to join
keycorridor_budget=10M # a few KeyCorridor nodes: seconds
unset CURSUS_DOMAIN CURSUS_TASKS CURSUS_SEED CURSUS_GENERATOR # the defaults, whatever the caller's shell holds
target="${CARGO_TARGET_DIR:-$root/target}" # where build-image.sh's cargo build puts the binary
case "$target" in /*) ;; *) target="$PWD/$target" ;; esac
cursus="$target/release/cursus"
token="smoke-$$-$RANDOM"
work="$(mktemp -d)"
cleanup() {
  local status=$?
  if ! "${compose[@]}" down -v --remove-orphans >"$work/down.log" 2>&1; then
    cat "$work/down.log" >&2
    echo "compose smoke: 'down -v' failed: project $project may be left behind" >&2
    status=1
  fi
  docker image rm "$CURSUS_IMAGE" >/dev/null 2>&1 || true
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT

# Runs one compose command, its output in $work/$1.log; fails showing the log if it fails.
logged() {
  local name="$1"
  shift
  "${compose[@]}" "$@" >"$work/$name.log" 2>&1 || {
    tail -40 "$work/$name.log" >&2
    fail "'${compose[*]} $*' failed (log above)"
  }
}

# Runs `up` attached, under the time limit; prints its exit status (the coordinator's). The
# coordinator logs its per-node `node evaluated` lines (DEBUG), which check-results.py counts.
up() {
  local name="$1" status=0
  CURSUS_LOG="info,cursus_coordinator::grpc::service=debug" timeout "$limit" "${compose[@]}" up --scale worker=2 --exit-code-from coordinator \
    >"$work/$name.log" 2>&1 || status=$?
  if [ "$status" = 124 ]; then
    tail -40 "$work/$name.log" >&2
    fail "$name: 'up' did not return within $limit s"
  fi
  echo "$status"
}

coordinator_container() {
  docker ps -aq --filter "label=com.docker.compose.project=$project" \
    --filter "label=com.docker.compose.service=coordinator" | head -n 1
}

# Copies the results file named in the coordinator's last `run finished` line to $work/$1.json.
fetch_results() {
  local container path
  container="$(coordinator_container)"
  [ -n "$container" ] || fail "no coordinator container in project $project"
  docker logs "$container" >"$work/coordinator.log" 2>&1
  path="$(grep '"message":"run finished"' "$work/coordinator.log" | tail -n 1 |
    sed -n 's/.*"results":"\([^"]*\)".*/\1/p')"
  [ -n "$path" ] || { tail -20 "$work/coordinator.log" >&2; fail "the coordinator logged no 'run finished' line with a results file"; }
  case "$path" in /*) ;; *) path="/data/$path" ;; esac
  docker cp "$container:$path" "$work/$1.json"
  echo "compose smoke: results file $path"
}

echo "== compose smoke: ${compose[*]}"
IMAGE="$CURSUS_IMAGE" "$root/deploy/docker/build-image.sh" 2>"$work/build.log" | tee "$work/build.out" || {
  tail -40 "$work/build.log" >&2
  fail "the image build failed (log above)"
}
(cd "$work" && "$cursus" run --budget "$CURSUS_BUDGET" --output local.json &&
  "$cursus" run --domain keycorridor --budget "$keycorridor_budget" --output keycorridor-local.json) \
  >"$work/local.log" 2>&1 || { tail -20 "$work/local.log" >&2; fail "cursus run (the reference) failed"; }

echo "== compose smoke 1: config and ps without CURSUS_TOKEN"
unset CURSUS_TOKEN
logged config config -q
logged ps ps

echo "== compose smoke 2: up on a fresh volume"
export CURSUS_TOKEN="$token"
status="$(up first)"
[ "$status" = 0 ] || { tail -40 "$work/first.log" >&2; fail "first up: returned $status, expected the coordinator's 0"; }
container="$(coordinator_container)"
[ "$(docker inspect --format '{{.State.ExitCode}}' "$container")" = 0 ] || fail "first up: the coordinator did not exit 0"
fetch_results first
python3 "$root/deploy/check-results.py" --name "compose smoke 2 (fresh volume, up returned 0)" \
  "$work/first.json" "$work/local.json" --log "$work/first.log"

echo "== compose smoke 3: up again on the warm volume (finishes from the cache)"
status="$(up second)"
[ "$status" = 0 ] || { tail -40 "$work/second.log" >&2; fail "second up: returned $status, expected the coordinator's 0"; }
fetch_results second
python3 "$root/deploy/check-results.py" --name "compose smoke 3 (warm volume, up returned 0)" \
  --all-from-cache "$work/second.json" "$work/local.json"

echo "== compose smoke 4: up with CURSUS_DOMAIN=keycorridor, no task file given"
status="$(CURSUS_DOMAIN=keycorridor CURSUS_BUDGET="$keycorridor_budget" up keycorridor)"
[ "$status" = 0 ] || { tail -40 "$work/keycorridor.log" >&2; fail "keycorridor up: returned $status, expected the coordinator's 0"; }
fetch_results keycorridor
# One worker may do it all in a search this small: the distribution is step 2's to check.
python3 "$root/deploy/check-results.py" --name "compose smoke 4 (KeyCorridor, its shipped task file)" \
  --min-workers 1 "$work/keycorridor.json" "$work/keycorridor-local.json" --log "$work/keycorridor.log"

echo "== compose smoke 5: up with an empty CURSUS_TOKEN"
export CURSUS_TOKEN=""
status="$(up empty-token)"
[ "$status" = 2 ] || { tail -40 "$work/empty-token.log" >&2; fail "up with an empty token: returned $status, expected 2"; }
# The message names the token, as text (`error: token: …`) or as the
# JSON error object (`"error":"token: …"`) in the compose file's --log-format=json.
grep -qE 'error: token|"error":"token' "$work/empty-token.log" || { tail -20 "$work/empty-token.log" >&2; fail "up with an empty token: no message naming the token"; }
echo "compose smoke: an empty token is refused: $(grep -oE 'error: token[^"]*|"error":"token[^"]*' "$work/empty-token.log" | head -n 1)"
echo "compose smoke: ok"
