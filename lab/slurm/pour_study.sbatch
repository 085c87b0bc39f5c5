#!/bin/bash
# One arm of the pouring study as a Slurm job array: one trial per array task.
#
#   sbatch --export=ARM=dnn,FLAGS="--model dnn" lab/slurm/pour_study.sbatch
#   sbatch --export=ARM=lwr,FLAGS="--model lwr" lab/slurm/pour_study.sbatch
#   sbatch --export=ARM=dnn47,FLAGS="--model dnn --redundant" lab/slurm/pour_study.sbatch
#   sbatch --export=ARM=dnn_cem,FLAGS="--model dnn --planner cem" lab/slurm/pour_study.sbatch
#   sbatch --export=ARM=dnn_corr,FLAGS="--model dnn --correlated" lab/slurm/pour_study.sbatch
#
# Each submission also queues a merge job that starts once every trial has finished
# (afterok), and writes out/study/$ARM/learning_curves.png and study.json.
#
# Trial K runs on seed K in every arm, so arms are paired by trial. An interrupted or
# failed task resumes from its episode log when it is resubmitted with the same command;
# the log refuses another setting. Build the binary first, once, on the shared
# filesystem: cargo build --release -p nnddp-lab --bin pour_study
#
#SBATCH --job-name=pour-study
#SBATCH --array=0-9
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=out/study/slurm-%x-%A_%a.out

set -euo pipefail
: "${ARM:?set ARM (the arm's folder name) with sbatch --export}"
: "${FLAGS:?set FLAGS (the arm's pour_study options) with sbatch --export}"
EPISODES="${EPISODES:-100}"
BIN=target/release/pour_study

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    echo "submit with sbatch (this script is one array task)" >&2
    exit 2
fi

if [[ "${SLURM_ARRAY_TASK_ID}" == "0" && -z "$(squeue -h -n "pour-merge-${ARM}" -o %i)" ]]; then
    # Queue the merge once, after the whole array (not again when task 0 is requeued).
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name="pour-merge-${ARM}" \
        --cpus-per-task=1 --time=00:10:00 --output="out/study/slurm-merge-${ARM}-%j.out" \
        --wrap="${BIN} ${FLAGS} --episodes ${EPISODES} --merge --quiet --out out/study/${ARM}"
fi

# shellcheck disable=SC2086
"${BIN}" ${FLAGS} --episodes "${EPISODES}" --trial "${SLURM_ARRAY_TASK_ID}" --jobs 1 --quiet \
    --out "out/study/${ARM}"
