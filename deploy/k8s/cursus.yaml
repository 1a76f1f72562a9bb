# Cursus on Kubernetes: the coordinator as a Job behind a Service, workers as a parallel Job that
# joins it. Workers may be scaled at any time (kubectl scale is not available for Jobs; raise
# `parallelism` with kubectl patch); a worker pod that dies has its evaluations reassigned.
#
#   kubectl create secret generic cursus-token --from-literal=token=$(openssl rand -hex 16)
#   kubectl apply -f deploy/k8s/cursus.yaml
#   kubectl logs -f job/cursus-coordinator
#
# The image is the one deploy/docker/build-image.sh (or deploy/docker/Dockerfile) builds, pushed to a
# registry the cluster can pull from; set it below.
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
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cursus-coordinator
spec:
  backoffLimit: 3 # a restarted coordinator resumes from the cache on the volume
  template:
    metadata:
      labels:
        app: cursus-coordinator
    spec:
      restartPolicy: OnFailure
      containers:
        - name: coordinator
          image: cursus:local
          args:
            - --log-format=json
            - coordinator
            - --listen=0.0.0.0:50051
            - --cache-dir=/data/cache
            - --output=/data/results/k8s.json
            - --budget=2000000
          env:
            - name: CURSUS_TOKEN
              valueFrom:
                secretKeyRef: { name: cursus-token, key: token }
          ports:
            - containerPort: 50051
          readinessProbe:
            grpc:
              port: 50051
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: cursus-data }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cursus-workers
spec:
  parallelism: 4
  completions: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: OnFailure
      terminationGracePeriodSeconds: 45 # a worker drains for up to --drain-grace (30 s) on SIGTERM
      containers:
        - name: worker
          image: cursus:local
          args:
            - --log-format=json
            - worker
            - --coordinator=http://cursus-coordinator:50051
            - --slots=1
          env:
            - name: CURSUS_TOKEN
              valueFrom:
                secretKeyRef: { name: cursus-token, key: token }
          resources:
            requests: { cpu: "1", memory: 1Gi }
