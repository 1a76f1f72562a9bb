#!/usr/bin/env bash
# deploy/slurm/cursus.sbatch, checked on a real Slurm (deploy/slurm/start-single-node.sh starts a
# one-node one): each job is a coordinator and 2 workers (`--ntasks=3 --overcommit`) on a Block
# Dude search of $CURSUS_BUDGET (default 2M, the default search) steps, and each must end by itself.
#
#   1. a fresh cache: the job completes, both workers evaluated nodes, and the results file equals
#      `cursus run`'s (best and evaluations, `from_cache` left out: deploy/check-results.py);
#   2. `scontrol requeue` of that job: it runs again under the same job id on the same cache dir,
#      resumes from the cache (every node from the cache, nothing retrained), same results;
#   3. a second submission on the same cache dir with twice the budget: the stored nodes are reused
#      (trained < evaluations), results equal `cursus run`'s for that budget;
#   4. late workers: both worker tasks start 5 s after the job (the run, all from the cache, is over
#      by then, so no coordinator ever answers them); the job must still end by itself, within
#      the script's bound (CURSUS_WORKER_GRACE=10 s here), not at its time limit.
#
#   deploy/slurm/slurm-test.sh                 # uses target/release/cursus ($CURSUS_BIN to change)
#
# Every job has a 5-minute time limit as a safety net; a job that reaches it fails the test. Jobs
# still known to Slurm when the test ends are cancelled.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cursus="$(realpath "${CURSUS_BIN:-$root/target/release/cursus}")"
budget="${CURSUS_BUDGET:-2M}" # the default search: long enough for both workers to join
sbatch_file="$root/deploy/slurm/cursus.sbatch"
check="$root/deploy/check-results.py"
bound=120 # seconds a job may take from submission to its end

fail() {
  echo "slurm test: $*" >&2
  exit 1
}
[ -x "$cursus" ] || fail "no cursus binary at $cursus (cargo build --release --bin cursus, or set CURSUS_BIN)"
sinfo --noheader >/dev/null 2>&1 || fail "no Slurm controller answers (start one: deploy/slurm/start-single-node.sh start)"

work="$(mktemp -d /tmp/cursus-slurm-test.XXXXXX)"
cleanup() {
  local job
  if [ -f "$work/submitted" ]; then
    while read -r job; do scancel "$job" 2>/dev/null || true; done <"$work/submitted"
  fi
  rm -rf "$work"
}
trap cleanup EXIT
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')"

# A cursus that starts its `worker` runs 5 s late (for case 4); everything else runs at once.
cat >"$work/late-cursus" <<EOF
#!/bin/sh
if [ "\$2" = worker ]; then
  echo "slurm test: late worker: starting in 5 s" >&2
  sleep 5
fi
exec "$cursus" "\$@"
EOF
chmod +x "$work/late-cursus"

# Submits cursus.sbatch (coordinator + 2 workers) with binary $1 and coordinator options $2...
# RUST_LOG (passed on by --export=ALL) turns on the coordinator's per-node `node evaluated` lines
# (DEBUG), which check-results.py counts.
submit() {
  local binary="$1"
  shift
  RUST_LOG="info,cursus_coordinator::grpc::service=debug" sbatch --parsable --ntasks=3 --overcommit --time=5 --chdir="$work" --job-name=cursus-test \
    --export="ALL,CURSUS_BIN=$binary,CURSUS_DIR=$work/state,CURSUS_PORT=$port,CURSUS_WORKER_GRACE=10" \
    "$sbatch_file" "$@" | tee -a "$work/submitted"
}

field() { # field JOB NAME: one field of `scontrol show job`
  scontrol show job "$1" | grep -oE "(^| )$2=[^ ]*" | head -n 1 | cut -d= -f2-
}

# Waits (at most $bound s) until job $1 has ended with restart count $2; fails unless it completed
# by itself with exit status 0. Prints the seconds it took.
wait_completed() {
  local job="$1" restarts="$2" start=$SECONDS state=""
  while [ $((SECONDS - start)) -lt "$bound" ]; do
    state="$(field "$job" JobState)"
    if [ "$(field "$job" Restarts)" = "$restarts" ]; then
      case "$state" in
        COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | PREEMPTED | BOOT_FAIL | DEADLINE) break ;;
      esac
    fi
    sleep 1
  done
  if [ "$state" != COMPLETED ] || [ "$(field "$job" ExitCode)" != 0:0 ]; then
    tail -30 "$work/cursus-$job.log" >&2 || true
    fail "job $job (restart $restarts) did not complete by itself within $bound s: state ${state:-unknown}, exit $(field "$job" ExitCode)"
  fi
  echo $((SECONDS - start))
}

run_finished_line() { # the coordinator's last `run finished` log line in job $1's output
  grep '"message":"run finished"' "$work/cursus-$1.log" | grep '"run":' | tail -n 1
}

double="$(python3 - "$budget" <<'PY'
import re, sys
match = re.fullmatch(r"(\d+)([kMG]?)", sys.argv[1])
if not match:
    sys.exit(f"slurm test: CURSUS_BUDGET must be a whole number with an optional k, M or G suffix, got {sys.argv[1]!r}")
print(int(match[1]) * {"": 1, "k": 10**3, "M": 10**6, "G": 10**9}[match[2]] * 2)
PY
)"
# The references: `cursus run` with each budget (local threads, its own cache).
mkdir -p "$work/local"
if ! (cd "$work/local" && "$cursus" run --budget "$budget" --output small.json &&
  "$cursus" run --budget "$double" --output large.json) >"$work/local/run.log" 2>&1; then
  tail -20 "$work/local/run.log" >&2
  fail "cursus run (the reference) failed"
fi

echo "== slurm test 1: coordinator + 2 workers on a fresh cache"
first="$(submit "$cursus" --budget "$budget")"
took="$(wait_completed "$first" 0)"
python3 "$check" --name "job $first (fresh cache, ended by itself in $took s)" \
  "$work/state/results/slurm-$first.json" "$work/local/small.json" --log "$work/cursus-$first.log"

echo "== slurm test 2: scontrol requeue of job $first (resumes from the cache)"
scontrol requeue "$first"
# A requeued job is held for a while (BeginTime); let it start at once.
for _ in $(seq 30); do
  [ "$(field "$first" JobState)" = PENDING ] && scontrol update jobid="$first" StartTime=now 2>/dev/null && break
  sleep 1
done
took="$(wait_completed "$first" 1)"
python3 "$check" --name "job $first after requeue (ended by itself in $took s)" --all-from-cache \
  "$work/state/results/slurm-$first.json" "$work/local/small.json"

echo "== slurm test 3: a second submission on the same cache with twice the budget"
second="$(submit "$cursus" --budget "$double")"
took="$(wait_completed "$second" 0)"
python3 "$check" --name "job $second (budget $double, ended by itself in $took s)" \
  "$work/state/results/slurm-$second.json" "$work/local/large.json" --log "$work/cursus-$second.log"
python3 - "$(run_finished_line "$second")" "$(run_finished_line "$first")" <<'PY'
import json, sys
second, first = json.loads(sys.argv[1]), json.loads(sys.argv[2])
if second["cache_hits"] < first["evaluations"] or second["trained"] >= second["evaluations"]:
    sys.exit(f"slurm test: the second submission retrained stored nodes: {second}")
print(f"slurm test: second submission reused {second['cache_hits']} stored nodes, trained {second['trained']}")
PY

echo "== slurm test 4: workers that start after the run is over"
late="$(submit "$work/late-cursus" --budget "$budget")"
took="$(wait_completed "$late" 0)"
grep -q "late worker: starting" "$work/cursus-$late.log" || fail "job $late: the late workers never started"
python3 "$check" --name "job $late (late workers, ended by itself in $took s)" --all-from-cache \
  "$work/state/results/slurm-$late.json" "$work/local/small.json"
[ "$took" -le 60 ] || fail "job $late took $took s to end with late workers (bound: 60 s)"
echo "slurm test: ok"
