#!/bin/bash
# Runs one sweep on a Slurm cluster: a job array of N shards, then one merge job.
#
#   bash sweeps/sbatch-array.sh sweeps/design-space.toml [SBATCH OPTIONS FOR THE ARRAY...]
#
# Run it with bash from the login node, in the folder the results and logs go under (not with
# sbatch: it submits its own two jobs). It
#
#   1. checks the whole sweep and names its plan folder (`pantosweep plan SWEEP --dir`), so
#      that a bad sweep file fails here and not in N tasks;
#   2. creates the log folder (Slurm opens a job's --output before the job starts: a missing
#      folder fails every task with JobLaunchFailure and no log);
#   3. submits the array; task I runs
#        pantosweep run SWEEP --out OUT.parquet --shard I/N --resume
#      and writes OUT.parts/plan=<hash8>/shard=<I>-of-<N>/part-<chunk>.parquet, each part
#      atomically. A task that is killed and requeued (`--requeue`: node failure, preemption,
#      `scontrol requeue`) keeps its complete parts and runs the rest;
#   4. submits the merge job, once:
#        pantosweep merge OUT.parts/plan=<hash8> --out OUT.parquet
#      with --dependency=afterok:<array> --kill-on-invalid-dep=yes. It starts when every task
#      has succeeded (a requeued task is waited for; there is still one merge) and Slurm cancels
#      it as soon as a task fails or is cancelled, instead of leaving it pending forever. Then
#      fix the cause and run this script again: --resume reruns only the missing parts;
#   5. prints shell assignments on stdout: array_job=…, merge_job=…, plan_dir=…, merged=….
#
# Settings, from the environment (defaults fit any node):
#
#   PANTOSWEEP_SHARDS=4        the number of array tasks, the one place to set the shard count
#   PANTOSWEEP_CPUS=1          CPUs per task (--cpus-per-task); the CPU engine runs that many
#                              threads (pantosweep sizes its pool from SLURM_CPUS_PER_TASK)
#   PANTOSWEEP_MEM             memory per task, e.g. 4G (--mem); unset: the partition's default
#   PANTOSWEEP_TIME            time limit per task, e.g. 01:00:00; unset: the partition's default
#   PANTOSWEEP_MERGE_MEM       the merge job's memory (it holds every row) and time limit;
#   PANTOSWEEP_MERGE_TIME      unset: the partition's defaults
#   PANTOSWEEP_OUT             results/<sweep name>: the result is OUT.parquet, parts OUT.parts/
#   PANTOSWEEP_LOGS=logs       task I logs to LOGS/<name>-<array id>_<I>.out (appended to when
#                              requeued), the merge to LOGS/<name>-merge-<job id>.out
#   PANTOSWEEP                 the binary; default `pantosweep` from PATH (as found here: the
#                              nodes must see the same path)
#
# Slurm's own SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_QOS, … apply to both jobs. Options after
# the sweep file go to the array only. On a GPU partition, give each task a GPU (the engine
# `auto` then uses it; the merge needs none):
#
#   bash sweeps/sbatch-array.sh sweeps/design-space.toml --partition=gpu --gres=gpu:1
#
# `sbatch sweeps/sbatch-array.sh …` is refused with a message: the log folder, the plan folder
# and the dependent merge must be set up before the array exists.
#
#SBATCH --requeue
#SBATCH --open-mode=append

set -euo pipefail

die() {
    echo "sbatch-array.sh: $*" >&2
    exit 2
}

case "${1:-}" in
task)
    # One array task: shard $SLURM_ARRAY_TASK_ID of N.
    [ $# -eq 5 ] || die "usage: task PANTOSWEEP SWEEP OUT N (internal)"
    echo "sbatch-array.sh: task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID:-?} on $(hostname -s)," \
        "restart ${SLURM_RESTART_COUNT:-0}, cpus ${SLURM_CPUS_PER_TASK:-?}, $(date -u +%FT%TZ)" >&2
    exec "$2" run "$3" --out "$4.parquet" --shard "$SLURM_ARRAY_TASK_ID/$5" --resume
    ;;
merge)
    [ $# -eq 4 ] || die "usage: merge PANTOSWEEP PLAN_DIR MERGED (internal)"
    echo "sbatch-array.sh: merge job ${SLURM_JOB_ID:-?} on $(hostname -s), $(date -u +%FT%TZ)" >&2
    exec "$2" merge "$3" --out "$4"
    ;;
"" | -h | --help)
    sed -n '2,/^#SBATCH/p' "${BASH_SOURCE[0]}" | grep -v '^#SBATCH' | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac

# Slurm runs a batch script as a copy named slurm_script.
if [ "$(basename "$0")" = slurm_script ]; then
    die "submit with 'bash sweeps/sbatch-array.sh SWEEP.toml', not with sbatch: it creates the log folder and submits the array and its merge itself"
fi

sweep=$1
shift
[ -f "$sweep" ] || die "$sweep: no such sweep file"
name=$(basename "$sweep" .toml)
out=${PANTOSWEEP_OUT:-results/$name}
out=${out%.parquet}
logs=${PANTOSWEEP_LOGS:-logs}
shards=${PANTOSWEEP_SHARDS:-4}
cpus=${PANTOSWEEP_CPUS:-1}
[[ $shards =~ ^[1-9][0-9]*$ ]] || die "PANTOSWEEP_SHARDS=$shards: expected a positive integer"
[[ $cpus =~ ^[1-9][0-9]*$ ]] || die "PANTOSWEEP_CPUS=$cpus: expected a positive integer"

pantosweep=${PANTOSWEEP:-pantosweep}
if [[ $pantosweep != */* ]]; then
    pantosweep=$(command -v "$pantosweep") ||
        die "'$pantosweep' is not on PATH: add it, or set PANTOSWEEP=/path/to/pantosweep"
fi
[ -x "$pantosweep" ] || die "PANTOSWEEP=$pantosweep is not an executable file"
command -v sbatch >/dev/null || die "sbatch is not on PATH: run this on a Slurm login node"

# Checks every instance of the sweep; the folder the merge joins is this plan's only.
plan_dir=$("$pantosweep" plan "$sweep" --out "$out.parquet" --dir)
mkdir -p "$logs" "$(dirname "$out")"
self=$(readlink -f "${BASH_SOURCE[0]}")

task_opts=(--cpus-per-task="$cpus")
[ -z "${PANTOSWEEP_MEM:-}" ] || task_opts+=(--mem="$PANTOSWEEP_MEM")
[ -z "${PANTOSWEEP_TIME:-}" ] || task_opts+=(--time="$PANTOSWEEP_TIME")
merge_opts=(--cpus-per-task=1)
[ -z "${PANTOSWEEP_MERGE_MEM:-}" ] || merge_opts+=(--mem="$PANTOSWEEP_MERGE_MEM")
[ -z "${PANTOSWEEP_MERGE_TIME:-}" ] || merge_opts+=(--time="$PANTOSWEEP_MERGE_TIME")

array_job=$(sbatch --parsable --job-name="$name" --array="0-$((shards - 1))" "${task_opts[@]}" \
    --output="$logs/$name-%A_%a.out" "$@" \
    "$self" task "$pantosweep" "$sweep" "$out" "$shards")
array_job=${array_job%%;*} # --parsable prints ID or ID;CLUSTER
if ! merge_job=$(sbatch --parsable --job-name="$name-merge" "${merge_opts[@]}" \
    --dependency="afterok:$array_job" --kill-on-invalid-dep=yes \
    --output="$logs/$name-merge-%j.out" \
    "$self" merge "$pantosweep" "$plan_dir" "$out.parquet"); then
    scancel "$array_job" || true
    die "the merge job was refused: cancelled array $array_job"
fi
merge_job=${merge_job%%;*}

echo "sbatch-array.sh: $name: array $array_job ($shards tasks, --cpus-per-task=$cpus), merge $merge_job into $out.parquet" >&2
printf 'array_job=%s\nmerge_job=%s\nplan_dir=%q\nmerged=%q\n' \
    "$array_job" "$merge_job" "$plan_dir" "$out.parquet"
