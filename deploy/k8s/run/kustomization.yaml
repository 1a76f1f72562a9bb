# One search: the two Jobs and the ConfigMap of their settings. Part of ../kustomization.yaml (the
# first search); ../next-run/ starts another under other names. The ConfigMap's name carries a
# hash of its files, which kustomize writes into the Jobs: changed settings make new pod templates.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - jobs.yaml
configMapGenerator:
  - name: cursus-run
    files:
      - run.toml
      - server.toml
      - worker.toml
# The image every search's pods run (the cluster must be able to pull it).
images:
  - name: cursus
    newTag: local
