# Kubernetes Indexed Job: completions = shards; each pod gets
# JOB_COMPLETION_INDEX and runs that shard of the manifest. The volume holds
# inputs, outputs and the shared correspondence cache (ReadWriteMany).
apiVersion: batch/v1
kind: Job
metadata:
  name: dtx-retarget
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: dtx
          image: registry.example.com/pipeline/dtx:0.1.0
          command: ["dtx", "-q", "batch", "/work/retarget-jobs.json",
                    "--shard", "auto", "--shard-count", "8", "--jobs", "4", "--resume",
                    "--report", "/work/reports/shard-$(JOB_COMPLETION_INDEX).json"]
          resources:
            requests: {cpu: "4", memory: 8Gi}
            limits: {memory: 8Gi}
          volumeMounts:
            - {name: work, mountPath: /work}
      volumes:
        - name: work
          persistentVolumeClaim: {claimName: dtx-pipeline}
