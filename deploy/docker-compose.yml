# A coordinator and workers on one machine, each in its own container on a private network.
#
#   deploy/docker/build-image.sh                      # builds cursus:local from this checkout
#   export CURSUS_TOKEN=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
#   docker compose -f deploy/docker-compose.yml up --scale worker=2 --exit-code-from coordinator
#   docker compose -f deploy/docker-compose.yml down  # removes the containers (-v: the volume too)
#
# (`docker-compose`, the older standalone command, takes the same arguments.) `up --exit-code-from
# coordinator` returns by itself when the coordinator exits, with its exit status: it implies
# --abort-on-container-exit, which stops the other containers as soon as one exits. That is safe:
# the coordinator writes its results file before it tells the workers the run is over, so the
# first worker to exit (status 0: the run is over) never cuts the results short; a worker that
# joins after the run is over (the run finished from the cache) is stopped instead of retrying a
# coordinator that is gone. Without it, plain `up` waits for every container and may never return.
# A worker that exits with an error (a wrong token, say) stops the run too, and `up` returns the
# coordinator's status then (non-zero: interrupted, resumable from the cache).
#
# Settings by environment (defaults in brackets): CURSUS_TOKEN (required by the binaries: an
# empty token is refused with a message naming it; `ps`, `logs`, `config` and `down` work without
# it); the run's CURSUS_DOMAIN [blockdude; also keycorridor, chain, synthetic, external],
# CURSUS_TASKS, the task file inside the container [the task set shipped for the domain, built
# into the binary], CURSUS_SEED [1], CURSUS_BUDGET [the domain's: Block Dude 2M steps, KeyCorridor
# 80M, chain 20k, synthetic 100k] and CURSUS_GENERATOR [SourceTaskUtilityLazyDFS], which the
# coordinator reads itself as the defaults of --domain, --tasks, --seed, --budget and --generator
# (`cursus coordinator --help`): one left unset here is unset in the container too, so the
# coordinator's own default applies, per domain; CURSUS_TASKS_DIR, the host directory mounted
# read-only at /tasks [this checkout's common/tasks: point it at your own task files and set
# CURSUS_TASKS=/tasks/<file>]; CURSUS_WORKER_SLOTS, evaluations per worker container [1];
# CURSUS_LOG, the coordinator's RUST_LOG filter [info; per-node lines such as `node evaluated`
# are DEBUG: `info,cursus_coordinator::grpc::service=debug` shows which worker ran each node];
# CURSUS_IMAGE [cursus:local]. For example:
#
#   CURSUS_DOMAIN=keycorridor docker compose -f deploy/docker-compose.yml up --scale worker=2 --exit-code-from coordinator
#
# CURSUS_DOMAIN=external (your own domain in Python, docs/external-tasks.md) needs CURSUS_TASKS,
# your task file under CURSUS_TASKS_DIR, and workers that serve your domain: the `worker` service
# runs `cursus worker`, which serves the built-in domains only, so scale it to 0 and add a service
# running your Python workers (`cursus-worker --coordinator http://coordinator:50051 module:Class`,
# docs/python-sdk.md) from an image of your own, in a second compose file given with a second -f.
#
# The coordinator runs in /data on the `cursus-data` volume with the layout of `cursus run`:
# policies cached in /data/.cursus/cache (a re-run reuses them), results in
# /data/.cursus/results/<run id>.json, named per run by its settings (the run id is logged and
# printed: `results: .cursus/results/…`), so runs with other settings never replace each other's
# results. Logs are JSON lines (`docker compose logs -f coordinator`). Its metrics for Prometheus
# (README, "Monitoring with Prometheus") are published on a free port of the host's loopback:
#
#   curl -s "http://$(docker compose -f deploy/docker-compose.yml port coordinator 9464)/metrics"
# deploy/docker/compose-smoke.sh runs exactly this as a test (CI does).
version: "3.8"

services:
  coordinator:
    image: ${CURSUS_IMAGE:-cursus:local}
    command:
      - --log-format=json
      - coordinator
      - --listen=0.0.0.0:50051
      - --worker-timeout=10
      - --metrics-listen=0.0.0.0:9464
    environment:
      CURSUS_TOKEN: ${CURSUS_TOKEN:-}
      RUST_LOG: ${CURSUS_LOG:-info}
      # No value: passed on from the shell when set there, else unset in the container, so that
      # the coordinator applies its own (per-domain) default.
      CURSUS_DOMAIN:
      CURSUS_TASKS:
      CURSUS_SEED:
      CURSUS_BUDGET:
      CURSUS_GENERATOR:
    working_dir: /data
    volumes:
      - cursus-data:/data
      - ${CURSUS_TASKS_DIR:-../common/tasks}:/tasks:ro
    user: "0"
    # The metrics endpoint, on a free port of the host's loopback (so that two projects never
    # collide): `docker compose -f deploy/docker-compose.yml port coordinator 9464` names it.
    ports:
      - "127.0.0.1::9464"

  worker:
    image: ${CURSUS_IMAGE:-cursus:local}
    command:
      - --log-format=json
      - worker
      - --coordinator=http://coordinator:50051
      - --slots=${CURSUS_WORKER_SLOTS:-1}
    environment:
      CURSUS_TOKEN: ${CURSUS_TOKEN:-}
    depends_on:
      - coordinator

volumes:
  cursus-data:
