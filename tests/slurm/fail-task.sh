#!/usr/bin/env bash
# Stands in for the ctrlgraph binary in docs/slurm/sweep.sbatch (CTRLGRAPH=tests/slurm/fail-task.sh): the array
# task FAIL_TASK exits 3 without running anything, as a task killed on a bad node would leave no shard; every other
# task runs REAL_CTRLGRAPH with the same arguments.
set -euo pipefail
if [ "${SLURM_ARRAY_TASK_ID:-}" = "${FAIL_TASK:?}" ]; then
    echo "tests/slurm/fail-task.sh: array task ${SLURM_ARRAY_TASK_ID} fails on purpose (exit 3)" >&2
    exit 3
fi
exec "${REAL_CTRLGRAPH:?}" "$@"
