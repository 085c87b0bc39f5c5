#!/usr/bin/env bash
# Runs benches/peers/pets.py (nnddp against mbrl-lib's PETS on Pendulum-v1 or the cart-pole swing-up) in a virtual
# environment made on first use (target/pets-venv, or $PETS_VENV) from the package
# registry: torch (CPU use only), mbrl, and the package of python/. mbrl 0.2.0 pins
# hydra-core 1.0 and omegaconf 2.0, which do not import on Python 3.11, and its
# gymnasium 0.26 needs numpy 1: those three are installed at versions that work.
# Usage: bash benches/peers/pets.sh --seeds 3 --out out/peers/pets
set -euo pipefail
cd "$(dirname "$0")/../.."
venv="${PETS_VENV:-target/pets-venv}"
if ! [ -x "$venv/bin/python" ] || ! "$venv/bin/python" -c "import mbrl, torch, nnddp" 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet torch mbrl matplotlib
  "$venv/bin/pip" install --quiet "hydra-core>=1.3" "omegaconf>=2.3" "numpy<2" ./python
fi
"$venv/bin/python" benches/peers/pets.py "$@"
