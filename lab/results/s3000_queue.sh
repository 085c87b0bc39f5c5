# The queue of the paper's-loop studies on seeds 3000+, sourced by run_s3000.sh and
# run_s3000_ablations.sh: `run NAME LABEL TRIALS FLAGS...` runs one arm two trials at a
# time (skipped once archived; trials resume from their logs) and archives it.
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
