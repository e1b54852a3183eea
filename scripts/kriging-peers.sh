#!/usr/bin/env bash
# Issue 13's peer comparison on P0's Table 3 designs: our kriging variants (interpolating,
# estimated nugget) and scikit-learn's GaussianProcessRegressor on the same samples and the
# same reference set. Installs scikit-learn into a virtualenv under target/ (needs the
# package registry); the figures are in BENCHMARKS.md ("Kriging variants and peers").
#
# Usage: scripts/kriging-peers.sh [SIZES]   e.g. scripts/kriging-peers.sh 20,50,100,150,200
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-20,50,100,150,200}
export OUT=target/kriging-variants
cargo run --release -q -p stickslip-coordinator --example kriging_variants -- "$sizes"
venv=target/peer-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q scikit-learn
fi
"$venv/bin/python" scripts/kriging_peers.py "$OUT" "$sizes"
