#!/usr/bin/env bash
# Reproduces the paper's results (docs/methods.md §8) with one command: Table 2 (P0 with TPLHD 20 and
# 60, EIGF 60 with the default and a coarse search, MEPE 60), Table 3 (kriging, SVR, RBF
# network and MLP on 20-200 one-shot TPLHD samples, plus the MLP trained MATLAB's way) and
# the classification rows on P1-P5 at the paper's budgets (MiVor with the authors' and the
# literal crowding rule, the guided MiVor, mivor-guided-u, the default mivor-guided-uv and the
# class-balanced SUR), every study repeated (default 20 seeds, as the paper averages). Scores use the reference sets
# shipped in data/reference. The analysis of the differences (docs/reproduction-notes.md)
# is appended; after editing it, `coordinator paper --render-only` re-renders the report.
# Writes ${OUT:-results/paper}/REPORT.md (our figures beside the paper's, verdicts, timings,
# pictures in figures/) and one directory per study with its journal, samples, metrics and
# plots. Interrupted? Run it again: finished studies are replayed from their journals and
# unfinished ones continue, so no evaluation is repeated.
#
# Usage: scripts/reproduce-paper.sh [REPEATS] [extra `coordinator paper` options]
#   e.g. scripts/reproduce-paper.sh 5 --only table2,P2
set -euo pipefail
cd "$(dirname "$0")/.."
repeats=${1:-20}
shift || true
out=${OUT:-results/paper}
cargo build --release -q -p stickslip-coordinator -p stickslip-worker
start=$(date +%s)
target/release/coordinator paper --out "$out" --repeats "$repeats" "$@"
end=$(date +%s)
echo "reproduction: $((end - start)) s wall on $(nproc) cores; report: $out/REPORT.md"
