# Cursus on Kubernetes: the volume and the Service every search shares (cursus.yaml), the first
# search (run/: the coordinator and worker Jobs and their settings), and the token's Secret.
#
#   head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n' > deploy/k8s/token   # once; git ignores it
#   kubectl apply -k deploy/k8s                      # or `kubectl kustomize deploy/k8s` to see it
#   kubectl logs -f job/cursus-coordinator
#   kubectl patch job cursus-workers -p '{"spec":{"parallelism":8}}'   # more (or fewer) workers
#
# The next search: copy next-run/ (say to deploy/k8s/run-2/), set its nameSuffix and its run.toml,
# and `kubectl apply -k deploy/k8s/run-2` once the last search is over (its Jobs then are
# cursus-coordinator-run-2 and cursus-workers-run-2; the volume, the cache and the Service are the
# same). Two searches at once are not supported: they would share the ReadWriteOnce volume and the
# cache, which one process holds at a time.
#
# The token: a Secret generated from the file `token` here (secretGenerator), so that one apply
# creates everything and the token is never in git (.gitignore lists deploy/k8s/token). Its name
# is kept fixed (no content hash) because the searches of next-run/ refer to it from another
# kustomization; a new token is a new file and `kubectl apply -k deploy/k8s` again (running pods
# keep the old one). To keep the token out of files altogether (an external secret manager),
# delete the secretGenerator and create a Secret `cursus-token` with the key `token` by other means.
#
# The image is the one deploy/docker/build-image.sh (or deploy/docker/Dockerfile) builds, pushed to
# a registry the cluster can pull from: set it in run/kustomization.yaml (`images:`, which every
# search uses), e.g. `(cd deploy/k8s/run && kustomize edit set image cursus=registry.example/cursus:1)`. Results: `.cursus/results/<run
# id>.json` on the volume (the coordinator logs the path in its `run finished` line); the image has
# no shell or tar, so fetch them with the helper pod tools/results-reader.yaml (applied on demand,
# not listed here):
#
#   kubectl apply -f deploy/k8s/tools/results-reader.yaml
#   kubectl wait --for=condition=Ready pod/cursus-results-reader
#   kubectl cp cursus-results-reader:/data/.cursus/results ./results
#   kubectl delete -f deploy/k8s/tools/results-reader.yaml
#
# Pod Security: every pod meets the "restricted" standard, so the namespace may enforce it:
# `kubectl label namespace NAME pod-security.kubernetes.io/enforce=restricted`.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - cursus.yaml
  - run
secretGenerator:
  - name: cursus-token
    type: Opaque
    files:
      - token
    options:
      disableNameSuffixHash: true
