#!/usr/bin/env bash
# The paper's loop on seeds 3000+ (RESULTS.md, "Pre-stated: the paper's loop on seeds 3000
# onwards"), one arm after another, two trials at a time. Re-run it to continue after an
# interruption: finished arms are skipped, trials resume from their logs. Each trial
# records the build that ran it.
#   BIN=path/to/pour_study OUT=/path/to/studies lab/results/run_s3000.sh
# Each finished arm is archived (with its trials' setups beside it) into ARCHIVE.
set -u
BIN=${BIN:-target/release/pour_study}
OUT=${OUT:-out/s3000}
ARCHIVE=${ARCHIVE:-lab/results/archive/s3000}
mkdir -p "$OUT"
run() { # name label trials flags...
    local name=$1 label=$2 n=$3
    shift 3
    if [[ -f $ARCHIVE/$name.csv ]]; then
        return
    fi
    echo "$(date -u +%FT%TZ) start $name" >>"$OUT/queue.log"
    nice -n 10 "$BIN" --out "$OUT/$name" --trials "$n" --seed 3000 --episodes 100 --jobs 2 \
        --quiet --paper-loop "$@" >>"$OUT/$name.log" 2>&1 &&
        "$BIN" --out "$OUT/$name" --merge --seed 3000 --episodes 100 --quiet --paper-loop "$@" \
            --labels "$label" --archive "$ARCHIVE/$name.csv" >>"$OUT/$name.log" 2>&1
    echo "$(date -u +%FT%TZ) end $name rc=$?" >>"$OUT/queue.log"
}
run lwr "LWR (paper's loop)" 40 --model lwr
run dnn "DNN (paper's loop)" 40
run dnn_paper "DNN-paper (paper's loop)" 30 --model dnn-paper
echo "$(date -u +%FT%TZ) queue done" >>"$OUT/queue.log"
