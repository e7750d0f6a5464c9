# A rehearsal campaign as a Kubernetes Indexed Job: four pods, each with its
# JOB_COMPLETION_INDEX (0-3); Kubernetes does not export the completion count, so the pod
# template sets JOB_COMPLETIONS to the Job's `completions` (keep the two equal). Every shard
# writes into the shared volume; the second Job merges them once the first has finished:
#   kubectl apply -f ci/kubernetes/campaign-job.yaml   (the shard Job)
#   kubectl wait --for=condition=complete job/hoistsim-campaign   (or =failed: a shard with a failed case)
#   kubectl apply -f ci/kubernetes/campaign-merge-job.yaml
# The image is one you build with hoistsim and the repository's config/ in /opt/hoistsim.
apiVersion: batch/v1
kind: Job
metadata:
  name: hoistsim-campaign
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimitPerIndex: 0
  maxFailedIndexes: 4
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example.com/hoistsim:latest
          workingDir: /opt/hoistsim
          env:
            - name: JOB_COMPLETIONS
              value: "4"
            - name: CAMPAIGN
              value: config/campaigns/estop-sweep.toml
          command: ["/bin/sh", "-c"]
          args:
            - hoistsim scenario "$CAMPAIGN" --shard auto --retries 2 --out "/results/shard-$JOB_COMPLETION_INDEX"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hoistsim-campaign-results
