#!/bin/bash
# A sweep as a Slurm job array: one array task per shard. Submit from the repository root:
#   mkdir -p logs && sbatch docs/slurm/sweep.sbatch
# Other shard counts: sbatch --array=0-63 --export=ALL,SHARDS=64 docs/slurm/sweep.sbatch
#SBATCH --job-name=rlqr_sweep
#SBATCH --array=0-15            # N = 16 shards (array indices 0..N-1; keep SHARDS equal to N)
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
#SBATCH --output=logs/%x-%a.out # Slurm does not create logs/: mkdir -p logs before sbatch
set -euo pipefail
N="${SHARDS:-16}"
CTRLGRAPH="${CTRLGRAPH:-./target/release/ctrlgraph}"
SWEEP="${SWEEP:-graphs/experiments/rlqr_sweep.ron}"
OUT="${OUT:-runs/rlqr_sweep}"
"${CTRLGRAPH}" sweep "${SWEEP}" \
    --shard "${SLURM_ARRAY_TASK_ID}/${N}" --threads "${SLURM_CPUS_PER_TASK}" \
    --out "${OUT}/shard-${SLURM_ARRAY_TASK_ID}"
