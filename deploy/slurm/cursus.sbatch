#!/usr/bin/env bash
# Cursus on Slurm: the coordinator on the job's first node, one worker per remaining task.
#
#   sbatch --nodes=4 --ntasks-per-node=8 deploy/slurm/cursus.sbatch --budget 80M --domain keycorridor
#   sbatch --ntasks=3 --overcommit deploy/slurm/cursus.sbatch      # one small node: 3 tasks, 2 CPUs
#
# Arguments are passed to `cursus coordinator` (the options of `cursus run`). The cache and results
# live in $CURSUS_DIR (default: the submission directory's .cursus), so a requeued job
# (`scontrol requeue`, or a node failure with --requeue) resumes from the cache without retraining
# stored nodes; results go to $CURSUS_DIR/results/slurm-<job id>.json.
#
# The job ends by itself: when the coordinator step ends (the run is over, or it failed), the
# workers have $CURSUS_WORKER_GRACE seconds (default 30) to exit on their own (they do when the
# coordinator tells them the run is over); if any is still running then — one that started after
# the run ended, or one retrying a coordinator that is gone: there is nothing left to drain — the
# worker step's srun gets SIGTERM, on which Slurm cancels the step (SIGTERM to the tasks, SIGKILL
# after KillWait); should even that hang, the script exits after another $CURSUS_WORKER_GRACE
# seconds, which ends the job and its steps. The job's exit status is the coordinator's. Workers that accept --give-up-after are given
# $CURSUS_GIVE_UP_AFTER (default 300) so that they also stop by themselves when no coordinator
# answers. deploy/slurm/slurm-test.sh runs this script on a real one-node Slurm as a test.
#
# Environment: CURSUS_BIN (default: cursus on PATH), CURSUS_DIR, CURSUS_PORT (default 50051),
# CURSUS_TOKEN (default: a random one for this job), CURSUS_WORKER_SLOTS (default 1),
# CURSUS_WORKER_GRACE, CURSUS_GIVE_UP_AFTER.
#SBATCH --job-name=cursus
#SBATCH --output=cursus-%j.log
#SBATCH --open-mode=append
#SBATCH --requeue
set -euo pipefail

cursus="${CURSUS_BIN:-cursus}"
dir="${CURSUS_DIR:-$SLURM_SUBMIT_DIR/.cursus}"
port="${CURSUS_PORT:-50051}"
slots="${CURSUS_WORKER_SLOTS:-1}"
grace="${CURSUS_WORKER_GRACE:-30}"
give_up_after="${CURSUS_GIVE_UP_AFTER:-300}"
if [ "${SLURM_NTASKS:-1}" -lt 2 ]; then
  echo "cursus.sbatch: needs at least 2 tasks (a coordinator and a worker), got ${SLURM_NTASKS:-1}: submit with --ntasks" >&2
  exit 2
fi
export CURSUS_TOKEN="${CURSUS_TOKEN:-$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')}"
coordinator_host="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"
worker_options=(--coordinator "http://$coordinator_host:$port" --slots "$slots")
if "$cursus" worker --help 2>/dev/null | grep -q -- --give-up-after; then
  worker_options+=(--give-up-after "$give_up_after")
fi
echo "cursus.sbatch: job $SLURM_JOB_ID (restart ${SLURM_RESTART_COUNT:-0}): coordinator on $coordinator_host:$port, $((SLURM_NTASKS - 1)) workers"

srun --nodes=1 --ntasks=1 --nodelist="$coordinator_host" --exact \
  "$cursus" --log-format=json coordinator --listen "0.0.0.0:$port" \
  --cache-dir "$dir/cache" --output "$dir/results/slurm-$SLURM_JOB_ID.json" "$@" &
coordinator=$!

srun --ntasks=$((SLURM_NTASKS - 1)) --exact \
  "$cursus" --log-format=json worker "${worker_options[@]}" &
workers=$!

status=0
wait "$coordinator" || status=$?
echo "cursus.sbatch: coordinator step ended with status $status"

# Waits up to $1 seconds for the worker step's srun to end; true if it did.
workers_end_within() {
  local deadline=$((SECONDS + $1))
  while kill -0 "$workers" 2>/dev/null; do
    [ "$SECONDS" -lt "$deadline" ] || return 1
    sleep 1
  done
}

if ! workers_end_within "$grace"; then
  echo "cursus.sbatch: workers still running ${grace} s after the coordinator ended: sending SIGTERM"
  kill -TERM "$workers" 2>/dev/null || true # srun cancels the step
  if ! workers_end_within "$grace"; then
    echo "cursus.sbatch: workers still running ${grace} s after SIGTERM: ending the job"
    exit "$status"
  fi
fi
wait "$workers" || true
exit "$status"
