# A surgbench sweep on Kubernetes: an Indexed Job (one pod per shard, the shard from the
# JOB_COMPLETION_INDEX that Kubernetes sets), results on a shared PersistentVolumeClaim, then a
# merge Job that you apply once the sweep Job has completed:
#
#   kubectl create configmap surgbench-sweeps --from-file=sweeps/     # the sweep files -> /sweeps
#   kubectl apply -f deploy/k8s/sweep-job.yaml -l surgbench/step=run   # the volume and the sweep
#   kubectl wait --for=condition=complete --timeout=24h job/surgbench-sweep
#   kubectl apply -f deploy/k8s/sweep-job.yaml -l surgbench/step=merge # then the merge
#   kubectl wait --for=condition=complete --timeout=1h job/surgbench-sweep-merge
#
# (-l picks the objects of this file by their label, so the merge does not start with the sweep.
# `kubectl wait` does not return early when the sweep Job fails; `kubectl get job
# surgbench-sweep` shows its state, `kubectl logs job/surgbench-sweep` a pod's log.)
#
# The image must hold the binary on PATH, the scenarios and models at /scenarios and /models (a
# sweep file names its scenario relative to itself, e.g. "../scenarios/paper_assisted.toml") and
# /bin/sh (for the merge's glob); see docs/sweeps.md for a four-line Dockerfile.
#
# Lines to edit are marked "EDIT". The number of shards appears three times (completions,
# --shards, SHARDS of the merge) and must be the same in all three.
#
# A pod that fails is replaced by a new pod with the same index; --resume lets it continue from
# the runs its shard has already written. Exit code 2 (bad input) fails the whole Job at once.
# To run the sweep again: kubectl delete job surgbench-sweep surgbench-sweep-merge (the
# volume keeps the results; delete the PVC too for a fresh start).
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: surgbench-results
  labels:
    app.kubernetes.io/name: surgbench
    surgbench/step: run
spec:
  # Pods of several nodes write at once: a ReadWriteMany class (NFS, CephFS, EFS, Filestore, ...).
  # With ReadWriteOnce all pods must land on one node.
  accessModes: [ReadWriteMany]
  # storageClassName: nfs-client    # EDIT: your cluster's RWX storage class (else the default)
  resources:
    requests:
      storage: 10Gi                 # EDIT: runs.jsonl is about 2 kB a run, plus plots (and rrd/)
---
apiVersion: batch/v1
kind: Job
metadata:
  name: surgbench-sweep
  labels:
    app.kubernetes.io/name: surgbench
    surgbench/step: run
spec:
  completionMode: Indexed
  completions: 8                    # EDIT: the number of shards (= --shards below, = SHARDS of the merge)
  parallelism: 4                    # EDIT: shards running at once
  backoffLimit: 16                  # failed pods in all before the Job gives up
  podFailurePolicy:                 # (Kubernetes >= 1.29; on an older cluster delete this block)
    rules:
      - action: FailJob             # bad input (exit code 2): a retry cannot help
        onExitCodes:
          containerName: sweep
          operator: In
          values: [2]
      - action: Ignore              # evicted or preempted: retry without counting it
        onPodConditions:
          - type: DisruptionTarget
            status: "True"
  template:
    metadata:
      labels:
        app.kubernetes.io/name: surgbench
        surgbench/step: run
    spec:
      restartPolicy: Never          # a failed shard gets a new pod (required by podFailurePolicy)
      containers:
        - name: sweep
          image: registry.example.com/surgbench:latest   # EDIT: your image
          command:
            - surgbench
            - sweep
            - /sweeps/tracker_rate.toml     # EDIT: the sweep file (a key of the surgbench-sweeps ConfigMap)
            - --out
            - /results
            - --shards
            - "8"                   # EDIT: = completions
            - --jobs
            - $(CPUS)               # = the CPU limit below
            - --resume
          env:
            - name: CPUS
              valueFrom:
                resourceFieldRef:
                  containerName: sweep
                  resource: limits.cpu
                  divisor: "1"
            - name: SURGBENCH_CACHE_DIR       # models generated per geometry, per pod
              value: /cache
          resources:
            requests:
              cpu: "4"              # EDIT: CPUs of a shard (worker threads)
              memory: 2Gi           # EDIT
            limits:
              cpu: "4"              # EDIT: = the request
              memory: 4Gi           # EDIT
          volumeMounts:
            - name: results
              mountPath: /results
            - name: sweeps
              mountPath: /sweeps
              readOnly: true
            - name: cache
              mountPath: /cache
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: surgbench-results
        - name: sweeps              # EDIT: delete this volume and its mount to use the image's /sweeps
          configMap:
            name: surgbench-sweeps
        - name: cache
          emptyDir: {}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: surgbench-sweep-merge
  labels:
    app.kubernetes.io/name: surgbench
    surgbench/step: merge
spec:
  backoffLimit: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: surgbench
        surgbench/step: merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/surgbench:latest   # EDIT: your image
          # Exits 2 when a shard is missing or from another sweep.
          command:
            - sh
            - -c
            - exec surgbench sweep merge /results/shard-*-of-"$SHARDS" --out /results
          env:
            - name: SHARDS
              value: "8"            # EDIT: = completions of the sweep Job
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: surgbench-results
