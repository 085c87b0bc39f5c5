#!/usr/bin/env bash
# The arms on seeds 1000+ (RESULTS.md, "The runs on test seeds 1000 onwards", fixed in
# 6ceb9ee), one after another, two trials at a time. Re-run it to
# continue after an interruption: finished arms are skipped, trials resume from their logs.
#   BIN=path/to/pour_study OUT=/path/to/studies lab/results/run_s1000.sh
# Then archive each finished arm (from the repository's root), e.g.
#   $BIN --out $OUT/dnn --merge --seed 1000 --episodes 100 --labels DNN \
#        --archive lab/results/archive/s1000/dnn.csv
# (with the arm's own flags, e.g. --model lwr) and run `$BIN --report lab/RESULTS.md`.
# (These arms' archives name their commit by hand: their trials predate the recorded
# builds of run_s3000.sh.)
set -u
BIN=${BIN:-target/release/pour_study}
OUT=${OUT:-out/s1000}
mkdir -p "$OUT"
run() { # name trials flags...
    local name=$1 n=$2
    shift 2
    if [[ -f $OUT/$name/study.json ]] && grep -q "\"trials\": $n," "$OUT/$name/study.json"; then
        return
    fi
    echo "$(date -u +%FT%TZ) start $name" >>"$OUT/queue.log"
    nice -n 10 "$BIN" --out "$OUT/$name" --trials "$n" --seed 1000 --episodes 100 --jobs 2 \
        --quiet "$@" >>"$OUT/$name.log" 2>&1
    echo "$(date -u +%FT%TZ) end $name rc=$?" >>"$OUT/queue.log"
}
run dnn 30
run lwr 30 --model lwr
run dnn_paper 30 --model dnn-paper
run abl_uncal 10 --uncalibrated
run abl_nocf 10 --no-cross-fit
run abl_adadelta 10 --paper-optimizer
run plain_dnn 20 --plain-stop
run plain_lwr 20 --plain-stop --model lwr
run dnn47 20 --redundant
run cem 20 --planner cem
run corr 20 --correlated
echo "$(date -u +%FT%TZ) queue done" >>"$OUT/queue.log"
