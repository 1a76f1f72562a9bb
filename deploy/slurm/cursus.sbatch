#!/usr/bin/env bash
# Cursus on Slurm: the coordinator on the job's first node, one worker per remaining task.
#
#   sbatch --nodes=4 --ntasks-per-node=8 deploy/slurm/cursus.sbatch --budget 80M --domain keycorridor
#   sbatch --ntasks=3 --overcommit deploy/slurm/cursus.sbatch      # one small node: 3 tasks, 2 CPUs
#   sbatch --array=1-4 --ntasks=3 --overcommit deploy/slurm/cursus.sbatch   # a seed sweep: seeds 1..4
#
# Arguments are passed to `cursus coordinator` (the options of `cursus run`). With --ntasks=N the
# job is a coordinator and N-1 workers; with more tasks than CPUs (one small node) add --overcommit,
# or the job waits for ever (reason PartitionConfig).
#
# Where things go ($CURSUS_DIR, default: the submission directory's .cursus):
#   - a plain job: cache $CURSUS_DIR/cache, results $CURSUS_DIR/results/slurm-<job id>.json. Jobs
#     that run one after another share the cache (a larger budget reuses the stored nodes); two
#     that run at once must not (sled locks the cache directory: the second waits 5 s, then fails),
#     so give each its own CURSUS_DIR, or a seed (below), or make it an array task.
#   - an array task (`--array=1-4`): the seed is the task id (SLURM_ARRAY_TASK_ID, plus
#     $CURSUS_SEED_OFFSET, default 0), passed as `--seed` (so give no --seed of your own), and the
#     task has its own directory $CURSUS_DIR/seed-<seed>/ with cache/ and
#     results/slurm-<array job id>_<task id>.json. One cache per seed, not one shared by the
#     tasks: the seed is part of every cache key (docs/design.md §7), so the tasks could reuse
#     nothing of each other's, and sled's lock would make all but one of them fail. A later sweep
#     over the same seeds (a larger budget, say) reuses each seed's cache.
#   - a plain job with CURSUS_SEED set: as an array task of that seed (seed-<seed>/, --seed).
#
# Port: the coordinator listens on a free port the system picks (`--listen 0.0.0.0:0`), read from
# its `listening` log line, and the workers are started with it, so jobs sharing a node never
# collide. CURSUS_PORT=P asks for port P; CURSUS_PORT_RANGE=LO-HI (for a site that opens only some
# ports between nodes) tries up to 5 ports of that range, the first derived from the job id, the
# next one whenever the coordinator cannot listen.
#
# Time limit: `--signal=B:TERM@120` has Slurm send this script SIGTERM 120 s before the job's time
# limit (also `scancel --signal=TERM --batch <job>` by hand). The script then drains: SIGTERM to
# the worker step (each worker finishes or hands back its jobs within its --drain-grace, 30 s, and
# exits 5), then to the coordinator (it flushes the cache and exits: the same command resumes),
# and requeues the job (`scontrol requeue`, at most $CURSUS_MAX_REQUEUES times, default 10; 0:
# never) so that it resumes from the cache when it runs again. Give the job a --time that fits in
# the partition and is well above 3 minutes (Slurm may send the signal up to 60 s early, so a job
# of 3 minutes or less is signalled at once); each run of it trains on where the last one stopped. A requeued job (this way,
# `scontrol requeue`, or a node failure with --requeue) keeps its job id, so the same directory
# and results file.
#
# The job ends by itself: when the coordinator step ends (the run is over, or it failed), the
# workers have $CURSUS_WORKER_GRACE seconds (default 30) to exit on their own (they do when the
# coordinator tells them the run is over); if any is still running then — one that started after
# the run ended, or one retrying a coordinator that is gone: there is nothing left to drain — the
# worker step's srun gets SIGTERM, on which Slurm cancels the step (SIGTERM to the tasks, SIGKILL
# after KillWait); should even that hang, the script exits after another $CURSUS_WORKER_GRACE
# seconds, which ends the job and its steps. The job's exit status is the coordinator's (0 after
# a drain that requeued the job). Workers that accept --give-up-after are given
# $CURSUS_GIVE_UP_AFTER (default 300) so that they also stop by themselves when no coordinator
# answers. deploy/slurm/slurm-test.sh runs this script on a real one-node Slurm as a test.
#
# Environment: CURSUS_BIN (default: cursus on PATH), CURSUS_DIR, CURSUS_SEED, CURSUS_SEED_OFFSET,
# CURSUS_PORT, CURSUS_PORT_RANGE, CURSUS_TOKEN (default: a random one for this job),
# CURSUS_WORKER_SLOTS (default 1), CURSUS_WORKER_GRACE, CURSUS_GIVE_UP_AFTER, CURSUS_MAX_REQUEUES.
#SBATCH --job-name=cursus
#SBATCH --output=cursus-%j.log
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:TERM@120
set -euo pipefail

cursus="${CURSUS_BIN:-cursus}"
dir="${CURSUS_DIR:-$SLURM_SUBMIT_DIR/.cursus}"
slots="${CURSUS_WORKER_SLOTS:-1}"
grace="${CURSUS_WORKER_GRACE:-30}"
give_up_after="${CURSUS_GIVE_UP_AFTER:-300}"
max_requeues="${CURSUS_MAX_REQUEUES:-10}"
if [ "${SLURM_NTASKS:-1}" -lt 2 ]; then
  echo "cursus.sbatch: needs at least 2 tasks (a coordinator and a worker), got ${SLURM_NTASKS:-1}: submit with --ntasks" >&2
  exit 2
fi
number() { # number NAME VALUE: VALUE, or exit 2 naming NAME unless it is a whole number
  case "$2" in
    '' | *[!0-9]*)
      echo "cursus.sbatch: $1 must be a whole number, got '$2'" >&2
      exit 2
      ;;
  esac
}

# The seed, its directory and the results file's name.
seed_options=()
results_name="slurm-$SLURM_JOB_ID"
if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
  number CURSUS_SEED_OFFSET "${CURSUS_SEED_OFFSET:-0}"
  seed=$((SLURM_ARRAY_TASK_ID + ${CURSUS_SEED_OFFSET:-0}))
  results_name="slurm-${SLURM_ARRAY_JOB_ID}_$SLURM_ARRAY_TASK_ID"
elif [ -n "${CURSUS_SEED:-}" ]; then
  number CURSUS_SEED "$CURSUS_SEED"
  seed="$CURSUS_SEED"
fi
if [ -n "${seed:-}" ]; then
  dir="$dir/seed-$seed"
  seed_options=(--seed "$seed")
fi
results="$dir/results/$results_name.json"

# The ports to try, in order: 0 (the system picks a free one) unless CURSUS_PORT or
# CURSUS_PORT_RANGE says otherwise.
ports=(0)
if [ -n "${CURSUS_PORT:-}" ]; then
  number CURSUS_PORT "$CURSUS_PORT"
  ports=("$CURSUS_PORT")
elif [ -n "${CURSUS_PORT_RANGE:-}" ]; then
  low="${CURSUS_PORT_RANGE%-*}" high="${CURSUS_PORT_RANGE#*-}"
  number "CURSUS_PORT_RANGE's low end" "$low"
  number "CURSUS_PORT_RANGE's high end" "$high"
  if [ "$low" -lt 1 ] || [ "$high" -gt 65535 ] || [ "$low" -gt "$high" ]; then
    echo "cursus.sbatch: CURSUS_PORT_RANGE must be LO-HI within 1-65535, got '$CURSUS_PORT_RANGE'" >&2
    exit 2
  fi
  span=$((high - low + 1))
  ports=()
  for attempt in 0 1 2 3 4; do
    [ "$attempt" -lt "$span" ] && ports+=("$((low + (SLURM_JOB_ID + attempt) % span))")
  done
fi

export CURSUS_TOKEN="${CURSUS_TOKEN:-$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')}"
coordinator_host="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"
echo "cursus.sbatch: job $SLURM_JOB_ID (restart ${SLURM_RESTART_COUNT:-0}${seed:+, seed $seed}): coordinator on $coordinator_host, $((SLURM_NTASKS - 1)) workers, results $results"

# Draining (on SIGTERM from --signal or scancel): the steps get SIGTERM by name, not by killing
# their srun (on which Slurm would kill the tasks after KillWait, cutting the workers' drain short).
draining=0 trapped=0
coordinator="" workers=""
# shellcheck disable=SC2317 # called from the trap
signal_step() { # signal_step NAME PID: SIGTERM to the tasks of this job's step NAME (srun PID)
  local step found=""
  for step in $(squeue --steps --jobs="$SLURM_JOB_ID" --noheader --format="%i %j" 2>/dev/null | awk -v name="$1" '$2 == name { print $1 }'); do
    scancel --signal=TERM "$step" 2>/dev/null && found=1
  done
  # No such step known (squeue failed, say): SIGTERM to its srun, which cancels the step.
  [ -n "$found" ] || kill -TERM "$2" 2>/dev/null || true
}
alive() { [ -n "$1" ] && kill -0 "$1" 2>/dev/null; }
ends_within() { # ends_within PID SECONDS: true if PID ended within SECONDS
  local deadline=$((SECONDS + $2))
  while alive "$1"; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 1
  done
}
# shellcheck disable=SC2317 # the TERM trap
drain() {
  trapped=1
  [ "$draining" = 0 ] || return 0
  draining=1
  echo "cursus.sbatch: SIGTERM (time limit near): draining the workers, then stopping the coordinator"
  if alive "$workers"; then
    signal_step cursus-workers "$workers"
    ends_within "$workers" $((grace + 15)) || echo "cursus.sbatch: workers still running $((grace + 15)) s after SIGTERM"
  fi
  alive "$coordinator" && signal_step cursus-coordinator "$coordinator"
  return 0
}
trap drain TERM

# Starts the coordinator step listening on port $1, options $2...; sets $coordinator (srun's pid) and, once the
# coordinator logs that it listens, $port. Returns 1 if it ended before listening.
start_coordinator() {
  local listen_port="$1" log="$work/coordinator-$1.log"
  shift
  : >"$log"
  srun --nodes=1 --ntasks=1 --nodelist="$coordinator_host" --exact --job-name=cursus-coordinator \
    "$cursus" --log-format=json coordinator --listen "0.0.0.0:$listen_port" \
    --cache-dir "$dir/cache" --output "$results" "${seed_options[@]}" "$@" \
    > >(tee -a "$log") 2>&1 &
  coordinator=$!
  port=""
  while [ -z "$port" ]; do
    port="$(grep -m 1 '"message":"listening"' "$log" | sed -n 's/.*"address":"[^"]*:\([0-9][0-9]*\)".*/\1/p' || true)"
    [ -n "$port" ] && return 0
    alive "$coordinator" || return 1
    sleep 0.2
  done
}

work="$(mktemp -d "${TMPDIR:-/tmp}/cursus-sbatch.XXXXXX")"
trap 'rm -rf "$work"' EXIT
status=0
for try in "${ports[@]}"; do
  start_coordinator "$try" "$@" && break
  wait "$coordinator" || status=$?
  coordinator=""
  if grep -q "cannot listen" "$work/coordinator-$try.log"; then
    echo "cursus.sbatch: the coordinator cannot listen on port $try: trying the next one"
    continue
  fi
  echo "cursus.sbatch: the coordinator ended (status $status) before it listened"
  exit "$status"
done
if [ -z "$coordinator" ]; then
  echo "cursus.sbatch: the coordinator could not listen on any of the ports ${ports[*]}" >&2
  exit 2
fi
echo "cursus.sbatch: coordinator listening on $coordinator_host:$port"
# A SIGTERM that came while the coordinator step was starting found no step to signal.
[ "$draining" = 0 ] || signal_step cursus-coordinator "$coordinator"

worker_options=(--coordinator "http://$coordinator_host:$port" --slots "$slots")
if "$cursus" worker --help 2>/dev/null | grep -q -- --give-up-after; then
  worker_options+=(--give-up-after "$give_up_after")
fi
if [ "$draining" = 0 ]; then
  srun --ntasks=$((SLURM_NTASKS - 1)) --exact --job-name=cursus-workers \
    "$cursus" --log-format=json worker "${worker_options[@]}" &
  workers=$!
fi

# `wait` returns early when the trap runs (SIGTERM): wait again for the coordinator's own status.
while :; do
  trapped=0
  status=0
  wait "$coordinator" || status=$?
  [ "$trapped" = 1 ] || break
done
echo "cursus.sbatch: coordinator step ended with status $status"

if [ "$draining" = 1 ]; then
  alive "$workers" && { kill -TERM "$workers" 2>/dev/null || true; }
  restarts="${SLURM_RESTART_COUNT:-0}"
  if [ "$restarts" -lt "$max_requeues" ]; then
    echo "cursus.sbatch: requeueing job $SLURM_JOB_ID (restart $((restarts + 1)) of at most $max_requeues): it resumes from the cache in $dir/cache"
    scontrol requeue "$SLURM_JOB_ID"
    exit 0
  fi
  echo "cursus.sbatch: drained, not requeued (restart $restarts, CURSUS_MAX_REQUEUES=$max_requeues): submit the same command again to resume from the cache in $dir/cache"
  exit "$status"
fi

if alive "$workers" && ! ends_within "$workers" "$grace"; then
  echo "cursus.sbatch: workers still running ${grace} s after the coordinator ended: sending SIGTERM"
  kill -TERM "$workers" 2>/dev/null || true # srun cancels the step
  if ! ends_within "$workers" "$grace"; then
    echo "cursus.sbatch: workers still running ${grace} s after SIGTERM: ending the job"
    exit "$status"
  fi
fi
[ -z "$workers" ] || wait "$workers" || true
exit "$status"
