# Cursus on Kubernetes: the coordinator as a Job behind a Service, workers as a second Job that
# joins it; both end by themselves when the run is over.
#
#   kubectl create secret generic cursus-token --from-literal=token=$(openssl rand -hex 16)
#   kubectl apply -k deploy/k8s                      # this file, through kustomization.yaml
#   kubectl logs -f job/cursus-coordinator
#   kubectl patch job cursus-workers -p '{"spec":{"parallelism":8}}'   # more (or fewer) workers
#
# The image is the one deploy/docker/build-image.sh (or deploy/docker/Dockerfile) builds, pushed to
# a registry the cluster can pull from: set it in kustomization.yaml (`images:`). Every pod runs
# as the image's user `cursus` (uid 1000); `fsGroup` makes the volume writable to it.
#
# The run's end: the coordinator writes its results file, then tells the workers the run is over;
# they exit 0 and the coordinator exits 0. The workers' Job has no `completions` (a work queue, in
# Kubernetes' terms): it is complete once a worker has exited 0 and none is left running, and
# `parallelism` can be patched to any number at any time. Finished Jobs (and their pods) are
# deleted after a day (`ttlSecondsAfterFinished`); the volume, with the cache and the results,
# stays. Results: `.cursus/results/<run id>.json` on the volume (the coordinator logs the path in
# its `run finished` line); the image has no shell or tar, so fetch them with the helper pod in
# tools/results-reader.yaml:
#
#   kubectl apply -f deploy/k8s/tools/results-reader.yaml
#   kubectl wait --for=condition=Ready pod/cursus-results-reader
#   kubectl cp cursus-results-reader:/data/.cursus/results ./results
#   kubectl delete -f deploy/k8s/tools/results-reader.yaml
#
# Workers' exit statuses (`cursus worker`): 0 = the run is over; 5 = drained (SIGTERM before the
# run was over: a node drain, an eviction, a scale-down): replaced without counting (Ignore);
# 2 = bad configuration and 4 = refused for good (wrong token, protocol version, TLS): the Job
# fails at once (podFailurePolicy), since a new pod would fail the same way; 3 = no coordinator
# answered for the worker's --give-up-after (default 300 s, longer than a coordinator restart):
# counted against backoffLimit, the pod is replaced while the run is on. A pod that fails because
# it was evicted or preempted (DisruptionTarget) is replaced without counting. Only a worker whose
# run is over exits 0, so only the run's end completes the Job (a Job without completions creates
# no new pods once one has exited 0).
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
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app: cursus-coordinator
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 1000
        fsGroup: 1000
      containers:
        - name: coordinator
          image: cursus:local
          workingDir: /data
          args:
            - --log-format=json
            - coordinator
            - --listen=0.0.0.0:50051
            - --budget=2000000
            # Worker pods may wait for a node (scheduling, autoscaling, image pulls): the run
            # waits this long with no live worker before it fails.
            - --no-worker-grace=600
          env:
            - name: CURSUS_TOKEN
              valueFrom:
                secretKeyRef: { name: cursus-token, key: token }
          ports:
            - name: grpc
              containerPort: 50051
          resources:
            requests: { cpu: 250m, memory: 512Mi }
            limits: { memory: 2Gi }
          # The gRPC health service answers on the run's port without the token.
          readinessProbe:
            grpc: { port: 50051 }
            periodSeconds: 10
          livenessProbe:
            grpc: { port: 50051 }
            initialDelaySeconds: 10
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 6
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
  parallelism: 4 # no `completions`: patch parallelism to scale, without a cap
  backoffLimit: 8
  ttlSecondsAfterFinished: 86400
  podFailurePolicy:
    rules:
      - action: FailJob # bad configuration, or refused for good: a new pod would fail the same way
        onExitCodes: { containerName: worker, operator: In, values: [2, 4] }
      - action: Ignore # drained before the run was over (exit 5): replace it without counting
        onExitCodes: { containerName: worker, operator: In, values: [5] }
      - action: Ignore # evicted or preempted: replace it without counting
        onPodConditions:
          - { type: DisruptionTarget, status: "True" }
  template:
    metadata:
      labels:
        app: cursus-worker
    spec:
      restartPolicy: Never # required by podFailurePolicy; failed pods are replaced by the Job
      terminationGracePeriodSeconds: 45 # a worker drains for up to --drain-grace (30 s) on SIGTERM
      securityContext:
        runAsNonRoot: true
        runAsUser: 1000
        runAsGroup: 1000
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
            limits: { memory: 2Gi }
