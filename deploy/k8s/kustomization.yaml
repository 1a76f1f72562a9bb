# `kubectl apply -k deploy/k8s` (or `kubectl kustomize deploy/k8s` to see the result). Set the
# image the cluster pulls here, e.g. `kustomize edit set image cursus=registry.example/cursus:1`.
# tools/ holds manifests applied on demand (the results reader), not listed here.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - cursus.yaml
images:
  - name: cursus
    newTag: local
