# A spec's campaign as a Kubernetes Indexed Job: pod k of K runs `hac campaign --shard k/K`
# (samples i with i % K == k) into /data/out/NAME/shard-k on a shared volume, the counterpart of
# examples/slurm/campaign.sbatch. `hac campaign merge` then combines the shards into the same
# samples.csv and summary.json, byte for byte, that one process writes (docs/campaigns.md).
#
# NOT TESTED: the repository's tests have no Kubernetes cluster (tests/campaign_slurm.rs runs the
# Slurm version for real); this file is only checked to be valid YAML. Read it before you apply it.
#
# Before applying:
#   - image: `registry.example.invalid/you/hac:latest` is a placeholder for an image of your own
#     with the `hac` binary on PATH and the spec (and anything it reads) at /work/specs, e.g.
#     built from `cargo build --release` (target/release/hac) and the repository's specs/.
#   - the campaign: CAMPAIGN and SPEC below; SHARDS must equal `completions` (the shard count).
#   - storage: the claim must be ReadWriteMany (NFS, CephFS, EFS, Filestore...) when the pods
#     can land on different nodes; adjust storageClassName to your cluster's.
# Run, wait, merge (the merge reads every shard, so it runs once all pods have succeeded):
#   kubectl apply -f examples/kubernetes/campaign-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/hac-campaign
#   kubectl run hac-merge --rm -i --restart=Never --image=registry.example.invalid/you/hac:latest \
#     --overrides='{"spec":{"containers":[{"name":"hac-merge","image":"registry.example.invalid/you/hac:latest",
#       "command":["sh","-c","hac campaign merge /data/out/outer_robustness/shard-* --out /data/out/outer_robustness"],
#       "volumeMounts":[{"name":"data","mountPath":"/data"}]}],
#       "volumes":[{"name":"data","persistentVolumeClaim":{"claimName":"hac-campaign-data"}}]}}'
# then copy /data/out/NAME/samples.csv and summary.json out of the volume (kubectl cp from a pod
# that mounts it). Delete the Job (kubectl delete job hac-campaign) before running it again: a
# Job's pod template cannot be changed in place.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: hac-campaign-data
spec:
  accessModes: [ReadWriteMany]
  # storageClassName: nfs-client
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: hac-campaign
spec:
  completionMode: Indexed
  # K, the number of shards: pod k gets JOB_COMPLETION_INDEX=k, 0 <= k < K.
  completions: 8
  # How many run at once (at most K).
  parallelism: 8
  # A failed shard is retried per index; a deterministic failure fails the Job after this many.
  backoffLimit: 6
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: hac
          image: registry.example.invalid/you/hac:latest
          workingDir: /work
          env:
            - name: SPEC
              value: specs/pendulum.spec
            - name: CAMPAIGN
              value: outer_robustness
            # Must equal `completions` above.
            - name: SHARDS
              value: "8"
            # Must equal the cpu request below: the threads this shard flies on.
            - name: THREADS
              value: "2"
            # The SDPs are tiny: OpenBLAS's own threads would only contend with the campaign's.
            - name: OPENBLAS_NUM_THREADS
              value: "1"
          # JOB_COMPLETION_INDEX is set by Kubernetes in every pod of an Indexed Job.
          command:
            - sh
            - -c
            - >-
              exec hac campaign "$SPEC" "$CAMPAIGN"
              --shard "$JOB_COMPLETION_INDEX/$SHARDS"
              --out "/data/out/$CAMPAIGN/shard-$JOB_COMPLETION_INDEX"
              --threads "$THREADS"
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 2Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: hac-campaign-data
