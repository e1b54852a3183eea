#!/usr/bin/env bash
# The two Lyapunov estimators side by side (docs/lyapunov-estimators.md):
#  1. P1 (Ω ∈ [0.2, 1], K1 = 1, K2 = 0) at N points (default 201) with the paper's estimator
#     (the presets' settings) and with the small-δ perturbation estimator;
#  2. the checks of the paper's estimator: Ω ≤ 0.36 regular but for listed exceptions, the
#     five TPLHD start points of the paper (0.2, 0.36, 0.52, 0.68, 0.84) regular, the
#     chaotic Ω windows;
#  3. the figures p1-estimators.png (λ1 along P1 with ±2 s.e. bands) and
#     p2-estimator-disagreement.png (the paper-estimator P2 map with the points where the
#     perturbation estimator's sign differs, from the two shipped P2 reference sets).
# Outputs go to ${OUT:-results/estimators}/; figures also to ${FIGURES:-results/paper/figures}.
# Usage: scripts/estimators.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-201}
out=${OUT:-results/estimators}
figures=${FIGURES:-results/paper/figures}
mkdir -p "$out" "$figures"
cargo build --release -q -p stickslip-worker
cargo build --release -q -p stickslip-coordinator --example estimator_figures
w=target/release/worker
common=(scan --set K1=1 --set K2=0 --set mu_k=0.15 --param Omega --from 0.2 --to 1.0 --points "$n")
t0=$(date +%s.%N)
"$w" "${common[@]}" --lle-method paper -o "$out/p1-paper.csv"
t1=$(date +%s.%N)
"$w" "${common[@]}" --lle-method perturbation -o "$out/p1-perturbation.csv"
t2=$(date +%s.%N)
python3 - "$out" "$t0" "$t1" "$t2" <<'PY'
import csv, sys
out, t0, t1, t2 = sys.argv[1], *map(float, sys.argv[2:])
rows = list(csv.DictReader(open(f"{out}/p1-paper.csv")))
om = [float(r["Omega"]) for r in rows]
lle = [float(r["lle"]) for r in rows]
unc = [float(r["uncertainty"]) for r in rows]
n = len(rows)
print(f"P1, {n} points, paper's estimator: {t1 - t0:.1f} s wall; perturbation: {t2 - t1:.1f} s")
print(f"  chaotic (LLE >= 0): {sum(v >= 0 for v in lle)}/{n}")
low = [(o, v, u) for o, v, u in zip(om, lle, unc) if o <= 0.36 + 1e-9 and v >= 0]
print(f"  chaotic points with Ω <= 0.36: {len(low)}")
for o, v, u in low:
    print(f"    Ω = {o:.4f}: λ1 = {v:+.5f} ± {u:.5f}")
for s in (0.2, 0.36, 0.52, 0.68, 0.84):
    i = min(range(n), key=lambda i: abs(om[i] - s))
    verdict = "chaotic" if lle[i] >= 0 else "regular"
    print(f"  TPLHD start Ω = {s}: λ1 = {lle[i]:+.5f} ± {unc[i]:.5f} ({verdict})")
wins, start = [], None
for i, v in enumerate(lle):
    if v >= 0 and start is None:
        start = om[i]
    if v < 0 and start is not None:
        wins.append((start, om[i - 1]))
        start = None
if start is not None:
    wins.append((start, om[-1]))
print("  chaotic Ω windows:", ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in wins))
changes = sum((lle[i] >= 0) != (lle[i + 1] >= 0) for i in range(n - 1))
print(f"  sign changes along Ω: {changes}; |λ1| <= 2 s.e.: {sum(abs(v) <= 2 * u for v, u in zip(lle, unc))}")
PY
p2_paper=$(ls data/reference/P2-10000-*.csv | head -1)
p2_pert=$(ls data/reference/P2-perturbation-10000-*.csv | head -1)
target/release/examples/estimator_figures "$out/p1-paper.csv" "$out/p1-perturbation.csv" \
  "$p2_paper" "$p2_pert" "$figures"
