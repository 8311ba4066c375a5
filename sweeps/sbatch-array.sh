#!/bin/bash
# A Slurm job array that runs one sweep as 4 shards, then merges them in a dependent job.
#
#   sbatch sweeps/sbatch-array.sh                      # sweeps/design-space.toml, 4 shards
#   SWEEP=sweeps/resonance-40kmh.toml sbatch sweeps/sbatch-array.sh
#
# Each array task runs `pantosweep run … --shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`
# (0-based, as `--array=0-3` numbers the tasks; pantosweep would also read these two variables
# by itself without --shard). Shard I runs the instances whose id % N == I and writes
# hive-style parts, each atomically:
#
#   $OUT_BASE.parts/plan=<hash8>/shard=<I>-of-<N>/part-<chunk>.parquet
#
# A task that is killed (time limit, preemption) is resubmitted with the same command: --resume
# keeps its complete parts and runs the rest (`sbatch --requeue` does this automatically when
# the cluster requeues). The last task submits the merge step, which waits for every task
# (`--dependency=afterok:<array job id>`) and joins the parts, checking that they come from one
# plan and that no row is missing or duplicated:
#
#   pantosweep merge $OUT_BASE.parts/plan=<hash8> --out $OUT_BASE.parquet
#
# Where compute nodes may not submit jobs, set SUBMIT_MERGE=0 and chain the merge from the
# login node instead:
#
#   jid=$(sbatch --parsable sweeps/sbatch-array.sh)
#   sbatch --dependency=afterok:$jid --wrap "pantosweep merge results/design-space.parts --out results/design-space.parquet"
#
# The number of shards is the one place to change: `--array=0-(N-1)` below.
#
#SBATCH --job-name=pantosweep
#SBATCH --array=0-3
#SBATCH --cpus-per-task=8
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=logs/pantosweep-%A_%a.out
## On a GPU partition, also e.g.:  #SBATCH --gres=gpu:1   (the engine then uses the GPU)

set -euo pipefail

SWEEP=${SWEEP:-sweeps/design-space.toml}
NAME=$(basename "$SWEEP" .toml)
OUT_BASE=${OUT_BASE:-results/$NAME}
PANTOSWEEP=${PANTOSWEEP:-pantosweep}
mkdir -p "$(dirname "$OUT_BASE")" logs

"$PANTOSWEEP" run "$SWEEP" \
    --out "$OUT_BASE.parquet" \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --resume

# The last task (by id) submits the merge, to run once every task has succeeded.
if [ "${SUBMIT_MERGE:-1}" = 1 ] && [ "$SLURM_ARRAY_TASK_ID" = "${SLURM_ARRAY_TASK_MAX:-3}" ]; then
    sbatch --job-name=pantosweep-merge \
        --dependency="afterok:${SLURM_ARRAY_JOB_ID}" \
        --output="logs/pantosweep-merge-%j.out" \
        --time=00:20:00 --mem=8G \
        --wrap="'$PANTOSWEEP' merge '$OUT_BASE.parts' --out '$OUT_BASE.parquet'"
fi
