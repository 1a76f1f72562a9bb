# Cursus on Kubernetes: what every search shares — the volume (cache and results) and the Service
# the workers reach the coordinator by. The search itself (two Jobs and their settings) is in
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
spec:
  selector:
    app: cursus-coordinator
  ports:
    - name: grpc
      port: 50051
      targetPort: 50051
