#!/usr/bin/env bash
# Per-evaluation overhead of the external-command driver, side by side in one run (issue 25):
# `coordinator grid --model` through one spawned worker over iceoryx2, with a model that does
# no work (f = x1 + x2), in the persistent protocol (one Python process, JSON lines) and the
# one-shot protocol (one Python process per evaluation, files in a scratch directory), beside
# the oscillator's near-empty tasks (sticking time over a 1 ms window) through the same grid
# loop, and a Rust model evaluated in-process by a worker binary of its own
# (examples/models/rust). Each figure is the slope between two grid sizes (best of 3 each), so that start-up
# cancels out. Usage: scripts/bench-models.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --workspace
bin=$PWD/target/release
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
now() { date +%s.%N; }
cat > "$dir/zero.py" <<'PY'
import json, sys
for line in sys.stdin:
    r = json.loads(line)
    p = r["params"]
    print(json.dumps({"id": r["id"], "outputs": {"f": p["x1"] + p["x2"]}}), flush=True)
PY
cat > "$dir/zero_once.py" <<'PY'
import json
p = json.load(open("params.json"))["params"]
json.dump({"outputs": {"f": p["x1"] + p["x2"]}}, open("results.json", "w"))
PY
printf '[model]\ncommand = ["python3", "zero.py"]\noutputs = ["f"]\n[vary]\nx1 = [0, 1]\nx2 = [0, 1]\n' > "$dir/persistent.toml"
printf '[model]\nworker = "%s"\n[vary]\nx1 = [0, 1]\nx2 = [0, 1]\n' "$bin/branin-worker" > "$dir/inprocess.toml"
printf '[model]\ncommand = ["python3", "zero_once.py"]\nprotocol = "one-shot"\ninput_file = "params.json"\nresults_file = "results.json"\noutputs = ["f"]\n[vary]\nx1 = [0, 1]\nx2 = [0, 1]\n' > "$dir/oneshot.toml"
best() {  # best wall time of 3 grids: N, grid arguments...
  local n=$1 b=999; shift
  for _ in 1 2 3; do
    rm -f "$dir/o.csv" "$dir/o.csv.settings.json"
    local t0; t0=$(now)
    "$bin/coordinator" grid "$@" --n "$n" --workers 1 --quiet -o "$dir/o.csv" 2>/dev/null
    local t1; t1=$(now)
    local rows; rows=$(($(wc -l < "$dir/o.csv") - 1))
    if [ "$rows" -ne "$n" ]; then echo "benchmark aborted: $rows rows, not $n" >&2; exit 1; fi
    b=$(python3 -c "print(min($b, $t1 - $t0))")
  done
  echo "$b"
}
slope() {  # label, small N, large N, grid arguments...
  local label=$1 small=$2 large=$3; shift 3
  local a b; a=$(best "$small" "$@"); b=$(best "$large" "$@")
  python3 -c "print(f'  $label: $small points {$a:.3f} s, $large points {$b:.3f} s -> {1e3*($b-$a)/($large-$small):.3f} ms per evaluation')"
}
echo "# per-evaluation cost through one worker (grid loop + bus + driver + program)"
slope "oscillator, near-empty task (evaluated inside the worker)" 1000 5000 \
  --vary K1=0.5:1.0 --vary K2=0:0.5 --no-lle --window-start 0 --window-end 0.001
slope "in-process Rust model (Branin, a worker binary of worker::model::serve_model)" 1000 5000 --model "$dir/inprocess.toml"
slope "persistent Python model (f = x1 + x2)" 1000 5000 --model "$dir/persistent.toml"
slope "one-shot Python model, files in a scratch directory" 50 250 --model "$dir/oneshot.toml"
# What the one-shot figure is made of: the same program started directly, in a loop.
mkdir -p "$dir/direct"
echo '{"id": 1, "params": {"x1": 0.5, "x2": 0.25}}' > "$dir/direct/params.json"
t0=$(now)
for _ in $(seq 50); do (cd "$dir/direct" && python3 "$dir/zero_once.py"); done
t1=$(now)
python3 -c "print(f'  the one-shot program alone, started 50 times by the shell: {1e3*($t1-$t0)/50:.3f} ms per start')"
