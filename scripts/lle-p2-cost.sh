#!/usr/bin/env bash
# Cost of one LLE evaluation at the defaults over problem P2: a 5 × 5 grid of cell centres
# over K1 ∈ [0.5, 1], K2 ∈ [0, 0.5] (Ω = 0.6), evaluated one at a time in one process.
# Prints per point the LLE, its uncertainty, the averaging time used, RHS calls and the
# time, then the median, mean and maximum time. Extra arguments go to `worker eval`, e.g.
# `--lle-method paper` for the presets' estimator (the default is the perturbation one).
# Usage: scripts/lle-p2-cost.sh [worker eval options]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p stickslip-worker
w=target/release/worker
out=$(mktemp)
trap 'rm -f "$out"' EXIT
for i in 0 1 2 3 4; do
  for j in 0 1 2 3 4; do
    k1=$(python3 -c "print(0.5 + 0.5 * ($i + 0.5) / 5)")
    k2=$(python3 -c "print(0.5 * ($j + 0.5) / 5)")
    "$w" eval --set K1="$k1" --set K2="$k2" --set Omega=0.6 "$@" >> "$out"
    echo >> "$out"
  done
done
python3 - "$out" <<'PY'
import json, sys
text = open(sys.argv[1]).read()
dec = json.JSONDecoder()
items, i = [], 0
while i < len(text):
    if text[i].isspace():
        i += 1
        continue
    obj, i = dec.raw_decode(text, i)
    items.append(obj)
ms = []
print(" K1     K2     LLE        ±        T_avg  RHS calls  ms")
for d in items:
    p, l = d["params"], d["lle"]
    ms.append(1e3 * d["seconds"])
    print(f"{p['K1']:.3f} {p['K2']:.3f} {l['value']:+.5f} {l['uncertainty']:.5f} {l['t_averaged']:6.0f} {d['stats']['rhs_calls']:9d} {ms[-1]:6.1f}")
s = sorted(ms)
print(f"median {s[len(s)//2]:.1f} ms, mean {sum(s)/len(s):.1f} ms, max {s[-1]:.1f} ms over {len(s)} points")
PY
