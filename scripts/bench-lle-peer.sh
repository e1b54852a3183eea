#!/usr/bin/env bash
# The project's paper Lyapunov estimator against an independent numba implementation of the
# same procedure (scripts/lle_numba.py), side by side in one run (issue 26, item 5).
#
# On 10 fixed points of problem P2 (K1 ∈ [0.5, 1], K2 ∈ [0, 0.5]; Ω = 0.6, μk = 0.15 and the
# other values of docs/methods.md §1): 7 regular points across the box and 3 of the few
# chaotic ones of the P2 reference set (data/reference/P2-10000-*.csv, λ1 ≈ +0.003), it runs
#   target/release/worker eval --lle-method paper --fixed-time --t-average 800   per point,
#   scripts/lle_numba.py --fixed-time --t-average 800                           on all points
# and prints per point λ1 of both, |diff|, the times and the ratio numba/rust, then the
# same timings for the default early-stop estimator (no --fixed-time: ≥ 5 blocks, 5 s.e.).
#
# Timings: "rust ms" is the `seconds` of worker eval's JSON, which includes the sticking
# time's separate adaptive integration (0–250 s); "rust-lle ms" subtracts the time of that
# integration alone (`worker eval --no-lle --rtol 1e-7 --atol 1e-9`, the same tolerances).
# "numba ms" is the estimate alone, after JIT compilation (the script warms up first). Each
# is the fastest of REPEAT runs (default 3). The ratios compare numba with rust-lle.
#
# Needs the release binaries (cargo build --release -p stickslip-worker) and numba
# (pip install numba). Takes about a minute on 2 cores.
# Usage: scripts/bench-lle-peer.sh            (REPEAT=1 scripts/bench-lle-peer.sh: faster)
set -euo pipefail
cd "$(dirname "$0")/.."
w=${WORKER:-target/release/worker}   # WORKER=path/to/worker compares another build
[[ -x $w ]] || { echo "missing $w: build it with cargo build --release -p stickslip-worker" >&2; exit 1; }
python3 -c "import numba" 2>/dev/null || { echo "numba not installed: pip install numba" >&2; exit 1; }
REPEAT=${REPEAT:-3}
# K1 K2 (Ω = 0.6): corners and centre of the box, two more regular points, three chaotic ones.
POINTS=(
  "0.5 0.0"
  "0.5 0.5"
  "1.0 0.0"
  "1.0 0.5"
  "0.75 0.25"
  "0.625 0.375"
  "0.9 0.2"
  "0.83125 0.1283"
  "0.8063 0.13305"
  "0.7564 0.14255"
)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
ats=()
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); REPEAT=$REPEAT"
for mode in fixed early; do
  flags=(--lle-method paper --t-average 800)
  nflags=(--t-average 800)
  if [[ $mode == fixed ]]; then flags+=(--fixed-time); nflags+=(--fixed-time); fi
  : > "$tmp/rust-$mode.jsonl"
  ats=()
  for pt in "${POINTS[@]}"; do
    read -r k1 k2 <<< "$pt"
    ats+=(--at "K1=$k1,K2=$k2,Omega=0.6")
    for ((r = 0; r < REPEAT; r++)); do
      "$w" eval --set K1="$k1" --set K2="$k2" --set Omega=0.6 "${flags[@]}" \
        | jq -c --arg mode "$mode" '{mode: $mode, K1: .params.K1, K2: .params.K2, lle: .lle.value,
            se: .lle.uncertainty, t_avg: .lle.t_averaged, seconds}' >> "$tmp/rust-$mode.jsonl"
    done
  done
  python3 scripts/lle_numba.py "${ats[@]}" "${nflags[@]}" --repeat "$REPEAT" \
    > "$tmp/numba-$mode.jsonl" 2> "$tmp/numba-$mode.err"
  cat "$tmp/numba-$mode.err" >&2
done
: > "$tmp/stick.jsonl"
for pt in "${POINTS[@]}"; do
  read -r k1 k2 <<< "$pt"
  for ((r = 0; r < REPEAT; r++)); do
    "$w" eval --set K1="$k1" --set K2="$k2" --set Omega=0.6 --no-lle --rtol 1e-7 --atol 1e-9 \
      | jq -c '{K1: .params.K1, K2: .params.K2, seconds}' >> "$tmp/stick.jsonl"
  done
done
python3 - "$tmp" <<'PY'
import json, statistics, sys
d = sys.argv[1]
load = lambda f: [json.loads(l) for l in open(f"{d}/{f}") if l.strip()]
def fastest(rows):
    best = {}
    for r in rows:
        k = (r["K1"], r["K2"])
        if k not in best or r["seconds"] < best[k]["seconds"]:
            best[k] = r
    return best
stick = fastest(load("stick.jsonl"))
for mode, title in [("fixed", "fixed time (--fixed-time --t-average 800)"),
                    ("early", "default early stop (>= 5 blocks, |λ1| > 5 s.e.; timing)")]:
    rust = fastest(load(f"rust-{mode}.jsonl"))
    numba = {(r["params"]["K1"], r["params"]["K2"]): r for r in load(f"numba-{mode}.jsonl")}
    print(f"\n== paper estimator, {title}")
    print(f"{'K1':>8} {'K2':>8} {'λ1 rust':>22} {'λ1 numba':>22} {'|diff|':>9} {'T_avg':>5}"
          f" {'rust ms':>8} {'rust-lle':>8} {'numba ms':>8} {'ratio':>6}")
    ratios, ratios_total, reg, cha = [], [], [], []
    for k, r in rust.items():
        n = numba[k]
        diff = abs(r["lle"] - n["lle"]) if n["status"] == "ok" else float("nan")
        (reg if r["lle"] < 0 else cha).append(diff)
        ms_r = 1e3 * r["seconds"]
        ms_l = ms_r - 1e3 * stick[k]["seconds"]
        ms_n = 1e3 * n["seconds"]
        ratios.append(ms_n / ms_l)
        ratios_total.append(ms_n / ms_r)
        tavg = f"{r['t_avg']:.0f}" + ("" if r["t_avg"] == n.get("t_averaged") else "≠")
        print(f"{k[0]:8.5g} {k[1]:8.5g} {r['lle']:+22.15e} {n['lle']:+22.15e} {diff:9.2e} {tavg:>5}"
              f" {ms_r:8.1f} {ms_l:8.1f} {ms_n:8.1f} {ratios[-1]:6.2f}")
    print(f"max |diff|: regular points (λ1 < 0, {len(reg)}) {max(reg, default=float('nan')):.2e}, "
          f"chaotic points (λ1 >= 0, {len(cha)}) {max(cha, default=float('nan')):.2e}")
    print(f"median ratio numba/rust-lle {statistics.median(ratios):.2f} "
          f"(numba/rust eval total {statistics.median(ratios_total):.2f}); "
          f"total ms rust-lle {sum(1e3 * rust[k]['seconds'] - 1e3 * stick[k]['seconds'] for k in rust):.0f}, "
          f"numba {sum(1e3 * numba[k]['seconds'] for k in rust):.0f}")
PY
