# The next search, as a copy of this directory: the Jobs of ../run under names with a suffix (a
# Job's pod template cannot be changed, so a new search needs new Jobs), with the settings of this
# directory's run.toml; server.toml and worker.toml stay ../run's. The volume, the Service and the
# token Secret are the ones ../kustomization.yaml created.
#
#   cp -r deploy/k8s/next-run deploy/k8s/run-2      # a sibling of run/, so that ../run resolves
#   # edit deploy/k8s/run-2/kustomization.yaml (nameSuffix: -run-2) and run-2/run.toml
#   kubectl apply -k deploy/k8s/run-2               # once the last search is over
#   kubectl logs -f job/cursus-coordinator-run-2
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../run
nameSuffix: -next
configMapGenerator:
  - name: cursus-run
    behavior: merge
    files:
      - run.toml
