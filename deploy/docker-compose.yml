# A coordinator and workers on one machine, each in its own container on a private network.
#
#   deploy/docker/build-image.sh                      # builds cursus:local from this checkout
#   export CURSUS_TOKEN=$(head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n')
#   docker-compose -f deploy/docker-compose.yml up --scale worker=2
#
# (Not --abort-on-container-exit: workers exit when the run is over, a moment before the
# coordinator has written its results. deploy/docker/compose-smoke.sh runs exactly this as a test.)
#
# The coordinator runs the search given in `command` (the same options as `cursus run`), writes the
# results to the `cursus-data` volume and exits; workers exit when the run is over. Logs are JSON
# lines (`docker-compose logs -f coordinator`). Re-running reuses the cached policies.
version: "3.8"

services:
  coordinator:
    image: ${CURSUS_IMAGE:-cursus:local}
    command:
      - --log-format=json
      - coordinator
      - --listen=0.0.0.0:50051
      - --cache-dir=/data/cache
      - --output=/data/results/compose.json
      - --budget=${CURSUS_BUDGET:-2000000}
      - --generator=${CURSUS_GENERATOR:-SourceTaskUtilityLazyDFS}
      - --worker-timeout=10
    environment:
      CURSUS_TOKEN: ${CURSUS_TOKEN:?set CURSUS_TOKEN to a shared secret}
    volumes:
      - cursus-data:/data
    user: "0"

  worker:
    image: ${CURSUS_IMAGE:-cursus:local}
    command:
      - --log-format=json
      - worker
      - --coordinator=http://coordinator:50051
      - --slots=1
    environment:
      CURSUS_TOKEN: ${CURSUS_TOKEN:?set CURSUS_TOKEN to a shared secret}
    depends_on:
      - coordinator

volumes:
  cursus-data:
