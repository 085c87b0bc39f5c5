#!/usr/bin/env bash
# Runs the Rust propagation benches and the numpy peer side by side, then prints both times
# and their ratios. Usage: bash benches/peers/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
python3 -c "import numpy, scipy" 2>/dev/null || python3 -m pip install --quiet numpy scipy
cargo bench --bench lib -- "propagation|peak"
python3 benches/peers/compare.py
