#!/usr/bin/env bash
# Two worker builds side by side on the sticking-time path (docs/methods.md §2): P0's
# sticking time at 24 points of its box (K1 ∈ {0.5, 0.6, …, 1.0} × K2 ∈ {0, 0.2, 0.4, 0.6}),
# `worker eval --no-lle`, the builds alternating point by point, best of REPEATS each. Prints
# per point the two times and whether the sticking times are the same bits, then the
# medians and their ratio. Exits non-zero if any value differs.
#
#   scripts/bench-sticking.sh OLD_WORKER NEW_WORKER [REPEATS]
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 OLD_WORKER NEW_WORKER [REPEATS]" >&2
    exit 2
fi
old=$1 new=$2 repeats=${3:-3}
for b in "$old" "$new"; do
    [[ -x $b ]] || { echo "$b: not an executable" >&2; exit 2; }
done
python3 - "$old" "$new" "$repeats" <<'EOF'
import json, statistics, subprocess, sys

old, new, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3])

def run(worker, k1, k2):
    out = subprocess.run(
        [worker, "eval", "--no-lle", "--set", f"K1={k1}", "--set", f"K2={k2}"],
        check=True, capture_output=True, text=True,
    ).stdout
    r = json.loads(out)
    # The value as the worker printed it: the JSON text carries every bit.
    return r["seconds"], out.split('"sticking_time":')[1].split()[0]

times = {old: [], new: []}
differ = 0
print(f"{'K1':>4} {'K2':>4} {'old ms':>8} {'new ms':>8}  same value")
for k1 in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0):
    for k2 in (0.0, 0.2, 0.4, 0.6):
        best, vals = {old: float("inf"), new: float("inf")}, {}
        for _ in range(repeats):
            for w in (old, new):
                s, v = run(w, k1, k2)
                best[w] = min(best[w], s)
                vals.setdefault(w, v)
        for w in (old, new):
            times[w].append(best[w])
        same = vals[old] == vals[new]
        differ += not same
        print(f"{k1:4.1f} {k2:4.1f} {best[old]*1e3:8.2f} {best[new]*1e3:8.2f}  {'yes' if same else 'NO: ' + vals[old] + ' / ' + vals[new]}")
mo, mn = statistics.median(times[old]), statistics.median(times[new])
print(f"median per point: old {mo*1e3:.2f} ms, new {mn*1e3:.2f} ms, old / new {mo/mn:.3f}")
sys.exit(1 if differ else 0)
EOF
