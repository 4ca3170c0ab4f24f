#!/bin/bash
# Regression scenarios as a Slurm job array: task i of 1..4 runs shard i of 4 (from SLURM_ARRAY_TASK_ID,
# SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT); a dependent job merges. Submit from the repository root:
#   jobid=$(sbatch --parsable recipes/slurm-array.sh)
#   sbatch --dependency=afterany:$jobid --wrap "kitchen-sim regress merge results/shard-*.jsonl --junit results/regress.xml"
#SBATCH --job-name=kitchen-sim-regress
#SBATCH --array=1-4
#SBATCH --cpus-per-task=2
#SBATCH --output=results/slurm-%A_%a.out
mkdir -p results
kitchen-sim regress tests/scenarios --jobs "${SLURM_CPUS_PER_TASK:-2}" \
  --jsonl "results/shard-${SLURM_ARRAY_TASK_ID}.jsonl" --out "results/recordings-${SLURM_ARRAY_TASK_ID}"
code=$?
# exit 1 (a scenario failed) is the merge's verdict; only an error (2) fails the task
[ $code -le 1 ]
