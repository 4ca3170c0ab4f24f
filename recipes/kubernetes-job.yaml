# Regression scenarios as a Kubernetes Indexed Job: 4 pods, pod i runs shard i+1 of 4 (from
# JOB_COMPLETION_INDEX and KITCHEN_SIM_SHARDS) and writes its rows to the shared volume; then run
#   kitchen-sim regress merge /results/shard-*.jsonl --junit /results/regress.xml
# once all pods are done. The image is recipes/Dockerfile's.
apiVersion: batch/v1
kind: Job
metadata:
  name: kitchen-sim-regress
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: regress
          image: kitchen-sim:latest
          env:
            - name: KITCHEN_SIM_SHARDS
              value: "4"
          command: ["sh", "-c"]
          # exit 1 (a scenario failed) is the merge's verdict; only an error (2) fails the pod
          args:
            - kitchen-sim regress tests/scenarios --jsonl /results/shard-$JOB_COMPLETION_INDEX.jsonl || [ $? -eq 1 ]
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: kitchen-sim-results
