# Cursus on Kubernetes: what every search shares — the volume (cache and results) and the Service
# the workers reach the coordinator by (and Prometheus its metrics). The search itself (two Jobs and their settings) is in
# run/; kustomization.yaml puts both together with the token's Secret. See kustomization.yaml for
# the commands.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cursus-data
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 5Gi
---
apiVersion: v1
kind: Service
metadata:
  name: cursus-coordinator
  # For a Prometheus that discovers Services (the usual kubernetes_sd endpoints-role relabelling):
  # the metrics port of the coordinator (run/server.toml's metrics_listen). A Prometheus Operator
  # would select the port by its name, `metrics`, in a ServiceMonitor instead.
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "9464"
    prometheus.io/path: /metrics
spec:
  selector:
    app: cursus-coordinator
  ports:
    - name: grpc
      port: 50051
      targetPort: 50051
    - name: metrics
      port: 9464
      targetPort: 9464
