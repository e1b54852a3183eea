#!/usr/bin/env bash
# Studies under a kill loop (issue 23): for each problem, one clean study and RUNS studies
# while a random spawned worker is SIGKILLed every 0.3-0.5 s. Each faulty study must reach
# its budget (exit 0) or exit non-zero saying why; runs whose failed points are the same must
# give the same samples (sync mode: same failures, same study), and a run without failures
# the clean run's samples. Prints one line per run and a verdict per problem.
# Usage: scripts/study-kill-loop.sh [RUNS] [PROBLEM ...]   (default: 5 P0 P2)
#        EXTRA="--max-attempts 1 --budget 120" scripts/study-kill-loop.sh   (more arguments of
#        every `coordinator run`: with one attempt each kill of a busy worker fails its point)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
shift || true
if [ $# -gt 0 ]; then problems=("$@"); else problems=(P0 P2); fi
cargo build --release -q -p stickslip-worker -p stickslip-coordinator
bin=target/release
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
verdict=0
for p in "${problems[@]}"; do
  # shellcheck disable=SC2206
  args=(run --problem "$p" --reference none --quiet --workers 2 ${EXTRA:-})
  "$bin/coordinator" "${args[@]}" -o "$dir/$p-clean" 2>"$dir/$p-clean.log"
  for r in $(seq 1 "$runs"); do
    out="$dir/$p-run$r"
    "$bin/coordinator" "${args[@]}" -o "$out" 2>"$out.log" &
    coord=$!
    kills=0
    start=$(date +%s.%N)
    while kill -0 "$coord" 2>/dev/null; do
      # 0.3-0.5 s, uniformly.
      sleep "0.$((3 + RANDOM % 3))$((RANDOM % 10))"
      mapfile -t kids < <(pgrep -P "$coord" || true)
      if [ ${#kids[@]} -gt 0 ]; then
        victim=${kids[$((RANDOM % ${#kids[@]}))]}
        kill -KILL "$victim" 2>/dev/null && kills=$((kills + 1))
      fi
    done
    set +e
    wait "$coord"
    code=$?
    set -e
    end=$(date +%s.%N)
    echo "$p run $r: exit $code, $kills kills, $(awk "BEGIN{printf \"%.1f\", $end - $start}") s: $(tail -1 "$out.log")"
    echo "$code" >"$out.code"
  done
  python3 - "$dir" "$p" "$runs" <<'PY' || verdict=1
import csv, json, os, sys
d, p, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
DROP = {"worker", "seconds", "attempt"}
def samples(run):
    path = os.path.join(d, f"{p}-{run}", "samples.csv")
    if not os.path.exists(path):
        return None
    return [tuple(v for k, v in row.items() if k not in DROP) for row in csv.DictReader(open(path))]
def failed_ids(run):
    j = os.path.join(d, f"{p}-{run}", "journal.jsonl")
    return tuple(sorted(json.loads(l)["id"] for l in open(j) if '"kind":"failed"' in l))
clean = samples("clean")
ok = True
groups = {}
for r in range(1, runs + 1):
    code = int(open(os.path.join(d, f"{p}-run{r}.code")).read())
    s, f = samples(f"run{r}"), failed_ids(f"run{r}")
    log = open(os.path.join(d, f"{p}-run{r}.log")).read().strip().splitlines()
    said_why = code != 0 and log and log[-1].startswith("error:")
    if code != 0 and not said_why:
        ok = False
        print(f"{p} run {r}: exit {code} without a reason")
    if code == 0 and len(s) != len(clean):
        ok = False
        print(f"{p} run {r}: exit 0 with {len(s)} samples, the budget is {len(clean)}")
    if code == 0:
        groups.setdefault(f, []).append((r, s))
for f, members in groups.items():
    same = all(s == members[0][1] for _, s in members)
    vs_clean = (members[0][1] == clean) if not f else None
    print(f"{p}: failed ids {list(f) or 'none'}: runs {[r for r, _ in members]} "
          f"give equal samples: {same}" + ("" if vs_clean is None else f"; equal to the clean run: {vs_clean}"))
    ok &= same and vs_clean is not False
print(f"{p}: {'PASS' if ok else 'FAIL'}")
sys.exit(0 if ok else 1)
PY
done
exit $verdict
