# A helper pod to copy the results (and, if wanted, the cache) off the `cursus-data` volume: the
# cursus image has no shell or tar, which `kubectl cp` needs. Not part of kustomization.yaml;
# apply it when the run is over (a ReadWriteOnce volume is mounted by one node at a time):
#
#   kubectl apply -f deploy/k8s/tools/results-reader.yaml
#   kubectl wait --for=condition=Ready pod/cursus-results-reader
#   kubectl cp cursus-results-reader:/data/.cursus/results ./results
#   kubectl delete -f deploy/k8s/tools/results-reader.yaml
#
# It uses a small public image with a shell and tar (busybox); it mounts the volume read-only and
# deletes itself after an hour at the latest. Like the Jobs, it meets Pod Security "restricted"
# (non-root, seccomp RuntimeDefault, no privilege escalation, no capabilities, a read-only root
# file system: `kubectl cp` only reads).
apiVersion: v1
kind: Pod
metadata:
  name: cursus-results-reader
spec:
  restartPolicy: Never
  activeDeadlineSeconds: 3600
  securityContext:
    runAsNonRoot: true
    runAsUser: 1000
    runAsGroup: 1000
    fsGroup: 1000
    seccompProfile: { type: RuntimeDefault }
  containers:
    - name: reader
      image: busybox:1.36
      command: ["sleep", "3600"]
      resources:
        requests: { cpu: 10m, memory: 16Mi }
        limits: { memory: 64Mi }
      securityContext:
        allowPrivilegeEscalation: false
        readOnlyRootFilesystem: true
        capabilities: { drop: ["ALL"] }
      volumeMounts:
        - { name: data, mountPath: /data, readOnly: true }
  volumes:
    - name: data
      persistentVolumeClaim: { claimName: cursus-data, readOnly: true }
