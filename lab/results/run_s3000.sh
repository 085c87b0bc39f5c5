#!/usr/bin/env bash
# The paper's loop on seeds 3000+ (RESULTS.md, "Pre-stated: the paper's loop on seeds 3000
# onwards"), one arm after another, two trials at a time. Re-run it to continue after an
# interruption: finished arms are skipped, trials resume from their logs. Each trial
# records the build that ran it.
#   BIN=path/to/pour_study OUT=/path/to/studies lab/results/run_s3000.sh
# Each finished arm is archived (with its trials' setups beside it) into ARCHIVE.
source "$(dirname "$0")/s3000_queue.sh"
run lwr "LWR (paper's loop)" 40 --model lwr
run dnn "DNN (paper's loop)" 40
run dnn_paper "DNN-paper (paper's loop)" 30 --model dnn-paper
echo "$(date -u +%FT%TZ) queue done" >>"$OUT/queue.log"
