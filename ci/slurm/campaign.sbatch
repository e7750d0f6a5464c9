#!/bin/bash
# A rehearsal campaign as a Slurm job array: one task per shard; `--shard auto` reads
# SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT (the array must be
# contiguous, step 1). Submit the array, then the merge once every task has ended:
#   jid=$(sbatch --parsable ci/slurm/campaign.sbatch)
#   sbatch --dependency=afterany:$jid --wrap "hoistsim campaign merge --out campaign-results/merged campaign-results/shard-*"
#SBATCH --job-name=hoistsim-campaign
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --output=hoistsim-campaign-%A_%a.log
set -euo pipefail
HOISTSIM=${HOISTSIM:-hoistsim}
CAMPAIGN=${CAMPAIGN:-config/campaigns/estop-sweep.toml}
OUT=${OUT:-campaign-results}
exec "$HOISTSIM" scenario "$CAMPAIGN" --shard auto --retries 2 --out "$OUT/shard-$SLURM_ARRAY_TASK_ID"
