#!/bin/bash
# A pantosweep that fails on one node: tests/it/slurm.rs submits sweeps/sbatch-array.sh with
# PANTOSWEEP pointing here, PANTOSWEEP_REAL at the real binary and FAIL_SHARD=I. Array task I's
# `run` exits 1 before running anything, as on a node where the binary cannot start; every other
# call runs the real binary.
set -euo pipefail
if [ "${1:-}" = run ] && [ "${SLURM_ARRAY_TASK_ID:-}" = "${FAIL_SHARD:?}" ]; then
    echo "failing-pantosweep.sh: shard $SLURM_ARRAY_TASK_ID fails on purpose" >&2
    exit 1
fi
exec "${PANTOSWEEP_REAL:?}" "$@"
