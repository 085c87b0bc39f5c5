#!/usr/bin/env bash
# The ablations under the paper's loop on seeds 3000+ (RESULTS.md, "Pre-stated: the
# ablations under the paper's loop on seeds 3000 onwards"), one arm after another, two
# trials at a time, with the binary of the DNN arm they pair with. Re-run it to continue
# after an interruption: finished arms are skipped, trials resume from their logs.
#   BIN=path/to/pour_study OUT=/path/to/studies lab/results/run_s3000_ablations.sh
source "$(dirname "$0")/s3000_queue.sh"
run abl_nocf "no cross-fitting (paper's loop)" 40 --no-cross-fit
run abl_adadelta "the authors' optimiser (paper's loop)" 40 --paper-optimizer
echo "$(date -u +%FT%TZ) ablations done" >>"$OUT/queue.log"
