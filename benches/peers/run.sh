#!/usr/bin/env bash
# Runs the Rust propagation and training benches and the numpy and PyTorch peers side by
# side, then prints the times and their ratios. The peers live in a virtual environment
# (target/peers-venv, or $PEERS_VENV) installed from the package registry on first use.
# Usage: bash benches/peers/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
venv="${PEERS_VENV:-target/peers-venv}"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import numpy, scipy, torch" 2>/dev/null ||
  "$venv/bin/python" -m pip install --quiet numpy scipy torch
cargo bench --bench lib -- "propagation|training|peak"
"$venv/bin/python" benches/peers/compare.py
