#!/usr/bin/env bash
# Cursus on Slurm: the coordinator on the job's first node, one worker per remaining task.
#
#   sbatch --nodes=4 --ntasks-per-node=8 deploy/slurm/cursus.sbatch --budget 80M --domain keycorridor
#
# Arguments are passed to `cursus coordinator` (the options of `cursus run`). The cache and results
# live in $CURSUS_DIR (default: the submission directory), so a requeued job resumes.
#SBATCH --job-name=cursus
#SBATCH --output=cursus-%j.log
set -euo pipefail

cursus="${CURSUS_BIN:-cursus}"
dir="${CURSUS_DIR:-$SLURM_SUBMIT_DIR/.cursus}"
port="${CURSUS_PORT:-50051}"
export CURSUS_TOKEN="${CURSUS_TOKEN:-$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')}"
coordinator_host="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"

srun --nodes=1 --ntasks=1 --nodelist="$coordinator_host" --exact \
  "$cursus" --log-format=json coordinator --listen "0.0.0.0:$port" \
  --cache-dir "$dir/cache" --output "$dir/results/slurm-$SLURM_JOB_ID.json" "$@" &
coordinator=$!

srun --ntasks=$((SLURM_NTASKS - 1)) --exact \
  "$cursus" --log-format=json worker --coordinator "http://$coordinator_host:$port" --slots 1 &
workers=$!

wait "$coordinator"
wait "$workers" || true
