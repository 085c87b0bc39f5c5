#!/bin/bash
# A study of a built-in time-stepped task as a Slurm job array: one trial (an arm on a
# seed) per array task, then a merge job that writes the study's outputs.
#
#   n=$(target/release/step_study --task pendulum --config p.json --count-trials | jq .trials)
#   sbatch --array=0-$((n - 1)) --export=TASK=pendulum,CONFIG=p.json lab/slurm/step_study.sbatch
#
# CONFIG is a StudyConfig in JSON (`step_study --task T --print-config`), optional.
# Trial K is the K-th (arm, seed) pair, arm by arm, so every arm runs on the same seeds.
# The merge (afterok: once every trial has finished) refuses a trial that is missing,
# unfinished or of another setup. An interrupted or failed task resumes from its episode
# log when it is resubmitted with the same command. Build the binary first, once, on the
# shared filesystem: cargo build --release -p nnddp-lab --bin step_study
#
#SBATCH --job-name=step-study
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=02:00:00
#SBATCH --output=out/step_study/slurm-%x-%A_%a.out

set -euo pipefail
: "${TASK:?set TASK (pendulum, cartpole or mountain-car) with sbatch --export}"
BIN=target/release/step_study
OUT="${OUT:-out/step_study/${TASK}}"
ARGS=(--task "${TASK}" --out "${OUT}")
if [[ -n "${CONFIG:-}" ]]; then
    ARGS+=(--config "${CONFIG}")
fi

if [[ -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
    echo "submit with sbatch --array=0-(trials - 1) (this script is one array task)" >&2
    exit 2
fi

if [[ "${SLURM_ARRAY_TASK_ID}" == "0" && -z "$(squeue -h -n "step-merge-${TASK}" -o %i)" ]]; then
    # Queue the merge once, after the whole array (not again when task 0 is requeued).
    sbatch --dependency="afterok:${SLURM_ARRAY_JOB_ID}" --job-name="step-merge-${TASK}" \
        --cpus-per-task=1 --time=00:10:00 --output="out/step_study/slurm-merge-${TASK}-%j.out" \
        --wrap="${BIN} ${ARGS[*]} --merge"
fi

"${BIN}" "${ARGS[@]}" --trial "${SLURM_ARRAY_TASK_ID}"
