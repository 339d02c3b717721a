#!/usr/bin/env bash
# A spec's campaign as a Slurm job array: task k of K flies `hac campaign --shard k/K` (samples i
# with i % K == k) into $OUT/shard-k; `hac campaign merge` then combines the shards into the same
# samples.csv, summary.json and envelope.json, byte for byte, that one process writes (docs/campaigns.md).
#
# Submit from the repository (or wherever SPEC's relative path points; the job runs in the
# submit directory, or in --chdir), with the settings in the environment (sbatch passes it on):
#   SPEC=specs/ghv.spec CAMPAIGN=NAME OUT=out/NAME sbatch --array=0-7 examples/slurm/campaign.sbatch
#   # when every task has finished (or submit with --wait):
#   hac campaign merge out/NAME/shard-* --out out/NAME
#   SPEC      the spec file                                          (required)
#   CAMPAIGN  the name of its `campaign` block                       (required)
#   OUT       the directory that receives shard-0 ... shard-(K-1)    (required; shared by the nodes)
#   HAC       the hac binary                                         (default `hac` on PATH)
# The array must be 0-(K-1) with no step or list, because each task's index and the array's size
# are its shard (`--array=0-15%4` runs 16 shards at most 4 at a time). The #SBATCH lines below are
# defaults: options on the sbatch command line override them. Each task's output is in
# $OUT/logs/task-k.log; Slurm's own file (--output) keeps only what happens before that.
#SBATCH --job-name=hac-campaign
#SBATCH --array=0-3
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

: "${SPEC:?set SPEC to the spec file}"
: "${CAMPAIGN:?set CAMPAIGN to the campaign name}"
: "${OUT:?set OUT to the output directory}"
HAC=${HAC:-hac}
: "${SLURM_ARRAY_TASK_ID:?not a job array task: submit with sbatch --array=0-(K-1)}"

# K: SLURM_ARRAY_TASK_COUNT where Slurm sets it (22.05 does), else from MAX (MIN is 0).
K=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX + 1))}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ "$K" != $((SLURM_ARRAY_TASK_MAX + 1)) ]; then
    echo "campaign.sbatch: the array must be 0-(K-1) with no step or gaps (got" \
        "min ${SLURM_ARRAY_TASK_MIN:-?}, max $SLURM_ARRAY_TASK_MAX, $K tasks)" >&2
    exit 2
fi
k=$SLURM_ARRAY_TASK_ID

mkdir -p "$OUT/logs"
log=$OUT/logs/task-$k.log
echo "campaign.sbatch: shard $k/$K of $CAMPAIGN in $SPEC on $(hostname); log $log"
exec >"$log" 2>&1
echo "job ${SLURM_ARRAY_JOB_ID:-?}_$k on $(hostname), ${SLURM_CPUS_PER_TASK:-1} cpus, in $PWD"
# The SDPs are tiny: OpenBLAS's own threads would only contend with the campaign's.
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1}
set -x
"$HAC" campaign "$SPEC" "$CAMPAIGN" --shard "$k/$K" --out "$OUT/shard-$k" \
    --threads "${SLURM_CPUS_PER_TASK:-1}"
