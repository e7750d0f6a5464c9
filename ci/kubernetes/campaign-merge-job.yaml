# The merge step of ci/kubernetes/campaign-job.yaml: joins /results/shard-* into
# /results/merged (summary.json, junit.xml, index.html) and says which cases are missing.
apiVersion: batch/v1
kind: Job
metadata:
  name: hoistsim-campaign-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.com/hoistsim:latest
          workingDir: /opt/hoistsim
          command: ["/bin/sh", "-c"]
          args:
            - hoistsim campaign merge --out /results/merged /results/shard-*
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: hoistsim-campaign-results
