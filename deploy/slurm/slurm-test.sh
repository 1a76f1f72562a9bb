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
#      the script's bound (CURSUS_WORKER_GRACE=10 s here), not at its time limit. (This job asks
#      for a fixed CURSUS_PORT; the others listen on a port the system picks.)
#   5. a seed sweep: `--array=1-2` on a fresh CURSUS_DIR: both tasks complete, each has its own
#      cache and results file under seed-<task id>/, each equal to `cursus run --seed <task id>`'s,
#      and the two differ;
#   6. drain before the time limit: SIGTERM to the batch script (`scancel --signal=TERM --batch`,
#      what `#SBATCH --signal=B:TERM@120` sends) in the middle of a synthetic search slow enough to
#      be caught running (about 30 nodes of 0.3 s each): the workers drain, the coordinator stops,
#      the job requeues itself, runs again and finishes from the cache (stored nodes reused), with
#      `cursus run`'s results;
#   7. the same for real: `--time=1 --signal=B:TERM@50` and nodes of 4 s, so that Slurm's own
#      timer signals each run of the job before the search is over; the job drains, requeues
#      itself and resumes, as often as it takes, and completes with `cursus run`'s results, never
#      reaching its time limit.
#
#   deploy/slurm/slurm-test.sh                 # uses target/release/cursus ($CURSUS_BIN to change)
#
# Every job but test 7's has a 5-minute time limit as a safety net; a job that reaches it fails
# the test. Jobs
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

# Submits cursus.sbatch (coordinator + 2 workers) with binary $1 and coordinator options $2...;
# $sbatch_options (an array) are added to sbatch's, $job_env to the job's environment (--export).
# RUST_LOG (passed on by --export=ALL) turns on the coordinator's per-node `node evaluated` lines
# (DEBUG), which check-results.py counts. No CURSUS_PORT unless $job_env sets one: the coordinator
# listens on a port the system picks.
sbatch_options=()
job_env=""
state="$work/state" # the jobs' CURSUS_DIR
submit() {
  local binary="$1"
  shift
  RUST_LOG="info,cursus_coordinator::grpc::service=debug" sbatch --parsable --ntasks=3 --overcommit --time=5 --chdir="$work" --job-name=cursus-test \
    --export="ALL,CURSUS_BIN=$binary,CURSUS_DIR=$state,CURSUS_WORKER_GRACE=10$job_env" \
    "${sbatch_options[@]}" "$sbatch_file" "$@" | cut -d';' -f1 | tee -a "$work/submitted"
}

field() { # field JOB NAME: one field of `scontrol show job` (JOB may be ARRAY_TASK)
  scontrol show job "$1" | grep -oE "(^| )$2=[^ ]*" | head -n 1 | cut -d= -f2-
}

log_of() { # the output file of job $1 (an array task's is named by its own job id)
  echo "$work/cursus-$(field "$1" JobId).log"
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
    tail -30 "$(log_of "$job")" >&2 || true
    fail "job $job (restart $restarts) did not complete by itself within $bound s: state ${state:-unknown}, exit $(field "$job" ExitCode)"
  fi
  echo $((SECONDS - start))
}

# Starts requeued job $1 now rather than after Slurm's hold (BeginTime) once it has been pending
# for 5 s; true if it did. Released at once, a job that requeued itself may be started while its
# last run is still being torn down, and Slurm kills it ("Job credential revoked").
pending_since=""
release_requeued() {
  if [ "$(field "$1" JobState)" != PENDING ]; then
    pending_since=""
    return 1
  fi
  [ -n "$pending_since" ] || pending_since=$SECONDS
  [ $((SECONDS - pending_since)) -ge 5 ] || return 1
  scontrol update jobid="$1" StartTime=now 2>/dev/null || return 1
  pending_since=""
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
# A search slow enough to be signalled mid-run (test 6): about 30 synthetic nodes of 0.3 s each.
printf 'sources a b c d e\nduration-ms 300\n' >"$work/slow.txt"
# The references: `cursus run` with each budget (local threads, its own cache).
mkdir -p "$work/local"
if ! (cd "$work/local" && "$cursus" run --budget "$budget" --output small.json &&
  "$cursus" run --budget "$double" --output large.json &&
  "$cursus" run --budget "$budget" --seed 2 --output seed-2.json &&
  "$cursus" run --domain synthetic --tasks "$work/slow.txt" --budget 150k --output slow.json) >"$work/local/run.log" 2>&1; then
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
job_env=",CURSUS_PORT=$port" # the fixed-port path
late="$(submit "$work/late-cursus" --budget "$budget")"
job_env=""
took="$(wait_completed "$late" 0)"
grep -q "late worker: starting" "$work/cursus-$late.log" || fail "job $late: the late workers never started"
python3 "$check" --name "job $late (late workers, ended by itself in $took s)" --all-from-cache \
  "$work/state/results/slurm-$late.json" "$work/local/small.json"
[ "$took" -le 60 ] || fail "job $late took $took s to end with late workers (bound: 60 s)"

echo "== slurm test 5: a seed sweep: a 2-task job array (--array=1-2), seeds 1 and 2"
state="$work/sweep"
sbatch_options=(--array=1-2)
array="$(submit "$cursus" --budget "$budget")"
sbatch_options=()
for task in 1 2; do
  took="$(wait_completed "${array}_$task" 0)"
  reference="$work/local/small.json" # seed 1, the default
  [ "$task" = 1 ] || reference="$work/local/seed-$task.json"
  python3 "$check" --name "array task ${array}_$task (seed $task, its own cache and results, ended by itself in $took s)" \
    "$state/seed-$task/results/slurm-${array}_$task.json" "$reference" --log "$(log_of "${array}_$task")"
  [ -d "$state/seed-$task/cache" ] || fail "array task ${array}_$task: no cache in $state/seed-$task/cache"
  grep -q "seed $task" "$(log_of "${array}_$task")" || fail "array task ${array}_$task: its log does not name seed $task"
done
python3 - "$state/seed-1/results/slurm-${array}_1.json" "$state/seed-2/results/slurm-${array}_2.json" <<'PY'
import json, sys
one, two = (json.load(open(path, encoding="utf-8")) for path in sys.argv[1:])
if [row["score"] for row in one["evaluations"]] == [row["score"] for row in two["evaluations"]]:
    sys.exit("slurm test: the sweep's seeds 1 and 2 scored every node the same: the seed did not reach the run")
print(f"slurm test: seeds 1 and 2 differ: best {one['best']} vs {two['best']}")
PY
# Both tasks at once, on ports the system picked, or one after the other (the node's CPUs decide).
ports="$(for task in 1 2; do grep -o 'coordinator listening on [^ ]*' "$(log_of "${array}_$task")" | tail -n 1; done | tr '\n' ' ')"
if [[ "$(field "${array}_2" StartTime)" < "$(field "${array}_1" EndTime)" ]]; then overlap="at the same time"; else overlap="one after the other"; fi
echo "slurm test: the array's tasks ran $overlap ($ports)"

echo "== slurm test 6: SIGTERM before the time limit (what --signal=B:TERM@120 sends): drain, requeue, resume"
state="$work/drain"
drained="$(submit "$cursus" --domain synthetic --tasks "$work/slow.txt" --budget 150k)"
# The signal once the run is under way: a few nodes committed, more to come.
for _ in $(seq "$bound"); do
  committed="$(grep -c '"message":"node committed"' "$work/cursus-$drained.log" 2>/dev/null || true)"
  [ "${committed:-0}" -ge 3 ] && break
  sleep 1
done
grep -q '"message":"run finished"' "$work/cursus-$drained.log" && fail "job $drained finished before the signal"
scancel --signal=TERM --batch "$drained"
for _ in $(seq "$bound"); do
  [ "$(field "$drained" Restarts)" = 1 ] && release_requeued "$drained" && break
  sleep 1
done
took="$(wait_completed "$drained" 1)"
log="$work/cursus-$drained.log"
for expected in "draining the workers" '"message":"shutting down"' "requeueing job $drained"; do
  grep -q "$expected" "$log" || { tail -40 "$log" >&2; fail "job $drained: no '$expected' in its log"; }
done
python3 "$check" --name "job $drained (drained by SIGTERM, requeued, resumed, ended by itself in $took s)" \
  "$state/results/slurm-$drained.json" "$work/local/slow.json"
python3 - "$(run_finished_line "$drained")" <<'PY'
import json, sys
resumed = json.loads(sys.argv[1])
if resumed["cache_hits"] == 0:
    sys.exit(f"slurm test: the requeued job retrained everything: {resumed}")
print(f"slurm test: the requeued job resumed from the cache: {resumed['cache_hits']} stored nodes, {resumed['trained']} trained")
PY
echo "== slurm test 7: a real time limit: --time=1 --signal=B:TERM@50 (Slurm's own timer), requeued until done"
# The same search with 4 s nodes (the duration changes no result: slow.json is the reference): about
# 60 s of work on 2 workers, as long as the whole time limit, so the job cannot end before Slurm
# signals it. The signal is due 10 s into the minute, but Slurm looks at time limits only every
# 30 s or so and may send it up to a minute early or some 30 s late: with 1.5 s nodes (about 23 s of
# work) a late signal once came after the job had finished, and the test saw no restart.
printf 'sources a b c d e\nduration-ms 4000\n' >"$work/slower.txt"
state="$work/time-limit"
sbatch_options=(--time=1 --signal=B:TERM@50) # after submit's --time=5: the last one counts
job_env=",CURSUS_MAX_REQUEUES=30"
limited="$(submit "$cursus" --domain synthetic --tasks "$work/slower.txt" --budget 150k)"
sbatch_options=()
job_env=""
log="$work/cursus-$limited.log"
start=$SECONDS
state_now=""
while [ $((SECONDS - start)) -lt 300 ]; do
  release_requeued "$limited" || true
  state_now="$(field "$limited" JobState)"
  case "$state_now" in
    COMPLETED) grep -q '"message":"run finished"' "$log" && break ;;
    FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | PREEMPTED | BOOT_FAIL | DEADLINE) break ;;
  esac
  sleep 1
done
restarts="$(field "$limited" Restarts)"
if [ "$state_now" != COMPLETED ] || [ "$(field "$limited" ExitCode)" != 0:0 ]; then
  tail -40 "$log" >&2
  fail "job $limited did not complete within 300 s: state ${state_now:-unknown} after $restarts restarts"
fi
[ "$restarts" -ge 1 ] || fail "job $limited was never signalled before its time limit (no restart)"
grep -q "draining the workers" "$log" || fail "job $limited: no drain in its log"
python3 "$check" --name "job $limited (--time=1: signalled, drained and requeued $restarts times, completed in $((SECONDS - start)) s)" \
  "$state/results/slurm-$limited.json" "$work/local/slow.json"
echo "slurm test: ok"
