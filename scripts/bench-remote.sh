#!/usr/bin/env bash
# The zenoh transport beside the iceoryx2 one, measured side by side in one run (loopback):
#  1. per-task overhead: near-empty tasks (sticking time over a 1 ms window) through one
#     worker, the slope between grids of 2000 and 10 000 tasks (best of 3 each, so start-up
#     and connection set-up cancel out), 1 and 2 tasks in flight;
#  2. grid throughput with 1 and 2 workers on real LLE evaluations (100 P2 points at the
#     defaults), and the 1 -> 2 ratio.
# With BASELINE=DIR (a directory holding `coordinator` and `worker` of another build, e.g. the
# previous commit's), only section 1b runs: the per-task overhead over zenoh of those binaries
# and ours, interleaved, and the ratio of the median slopes.
# Builds the binaries with the feature `zenoh`. Usage: [BASELINE=DIR] scripts/bench-remote.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q --workspace --features stickslip-coordinator/zenoh
bin=target/release
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$dir"' EXIT
now() { date +%s.%N; }
port() { python3 -c "import socket; s=socket.socket(); s.bind(('127.0.0.1',0)); print(s.getsockname()[1])"; }
tiny=(--no-lle --window-start 0 --window-end 0.001 --quiet)
points() { python3 -c "
n=$1
print('K1')
for i in range(n): print(0.5 + 0.5*i/n)" > "$dir/p$1.csv"; }
points 2000; points 10000
if [ -n "${BASELINE:-}" ]; then points 30000; fi

# grid TRANSPORT WORKERS ARGS...: one grid, over iceoryx2 (local workers spawned by the
# coordinator) or zenoh (--workers 0 --listen, and WORKERS `worker serve --connect`).
grid() {
  local transport=$1 n=$2; shift 2
  if [ "$transport" = iceoryx2 ]; then
    "$bin/coordinator" grid "$@" --workers "$n" 2>/dev/null
  else
    local p tok=bench$$ study=zb$$ pids=()
    p=$(port)
    "$bin/coordinator" grid "$@" --workers 0 --listen "tcp/127.0.0.1:$p" --token $tok \
      --study $study 2>/dev/null &
    local c=$!
    for _ in $(seq "$n"); do
      "$bin/worker" serve --connect "tcp/127.0.0.1:$p" --token $tok --study $study 2>/dev/null &
      pids+=($!)
    done
    wait $c
    wait "${pids[@]}" 2>/dev/null || true
  fi
}

# rows FILE N: fails the benchmark unless FILE holds N result rows (a failed grid must not
# count as a fast one).
rows() {
  local got; got=$(($(wc -l < "$1") - 1))
  if [ "$got" -ne "$2" ]; then echo "benchmark aborted: $1 has $got rows, not $2" >&2; kill $$; exit 1; fi
}

best() {  # best wall time of 3 grids: transport, points file, tasks in flight
  local b=999
  for _ in 1 2 3; do
    rm -f "$dir/o.csv"
    local t0; t0=$(now)
    grid "$1" 1 --points "$2" "${tiny[@]}" --max-in-flight "$3" -o "$dir/o.csv"
    local t1; t1=$(now)
    rows "$dir/o.csv" $(($(wc -l < "$2") - 1))
    b=$(python3 -c "print(min($b, $t1 - $t0))")
  done
  echo "$b"
}

if [ -n "${BASELINE:-}" ]; then
  echo "# 1b. per-task overhead over zenoh, these binaries against $BASELINE: 10 rounds, each"
  echo "#     2000 then 30000 tasks with both builds (ABBA order); the median slope of each"
  ours=$bin
  one() {  # wall time of one grid: points file, tasks in flight
    rm -f "$dir/o.csv"
    local t0; t0=$(now)
    grid zenoh 1 --points "$1" "${tiny[@]}" --max-in-flight "$2" -o "$dir/o.csv"
    local t1; t1=$(now)
    rows "$dir/o.csv" $(($(wc -l < "$1") - 1))
    python3 -c "print($t1 - $t0)"
  }
  for inflight in 1 2; do
    so=(); sb=()
    for round in 1 2 3 4 5 6 7 8 9 10; do
      # ABBA order: which build goes first alternates, so that a drift of the machine
      # does not favour one.
      for who in $( [ $((round % 2)) = 1 ] && echo "ours base" || echo "base ours"); do
        if [ "$who" = ours ]; then bin=$ours; else bin=$BASELINE; fi
        a=$(one "$dir/p2000.csv" $inflight); b=$(one "$dir/p30000.csv" $inflight)
        slope=$(python3 -c "print(1e3*($b-$a)/28000)")
        if [ "$who" = ours ]; then so+=("$slope"); else sb+=("$slope"); fi
      done
    done
    bin=$ours
    python3 -c "
import statistics as st
o, b = [$(IFS=,; echo "${so[*]}")], [$(IFS=,; echo "${sb[*]}")]
mo, mb = st.median(o), st.median(b)
print(f'  in flight $inflight: ours {mo:.4f} ms per task (range {min(o):.4f}-{max(o):.4f}), baseline {mb:.4f} ({min(b):.4f}-{max(b):.4f}), ratio {mo/mb:.3f}')"
  done
  exit 0
fi

echo "# 1. per-task overhead, 1 worker (slope between 2000 and 10000 near-empty tasks)"
for transport in iceoryx2 zenoh; do
  for inflight in 1 2; do
    small=$(best $transport "$dir/p2000.csv" $inflight)
    big=$(best $transport "$dir/p10000.csv" $inflight)
    python3 -c "
small, big = $small, $big
print(f'  $transport, in flight $inflight: 2000 tasks {small:.3f} s, 10000 tasks {big:.3f} s -> {1e3*(big-small)/8000:.4f} ms per task')"
  done
done

echo "# 2. grid throughput, LLE at the defaults, 100-point TPLHD over P2's box (best of 3)"
g=(--vary K1=0.5:1.0 --vary K2=0:0.5 --set Omega=0.6 --n 100 --quiet)
wall() {  # best wall time of 3 grids: transport, workers
  local b=999
  for _ in 1 2 3; do
    rm -f "$dir/w$2.csv"
    local t0; t0=$(now)
    grid "$1" "$2" "${g[@]}" -o "$dir/w$2.csv"
    local t1; t1=$(now)
    rows "$dir/w$2.csv" 100
    b=$(python3 -c "print(min($b, $t1 - $t0))")
  done
  echo "$b"
}
for transport in iceoryx2 zenoh; do
  a=$(wall $transport 1)
  b=$(wall $transport 2)
  python3 -c "
a, b = $a, $b
print(f'  $transport: 1 worker {a:.2f} s ({100/a:.1f} points/s), 2 workers {b:.2f} s ({100/b:.1f} points/s), ratio {a/b:.2f}')"
  cut -d, -f1-9 "$dir/w2.csv" | sort > "$dir/$transport.values"
done
if cmp -s "$dir/iceoryx2.values" "$dir/zenoh.values"; then
  echo "  values of the two transports identical"
else
  echo "  values of the two transports DIFFER"
fi

echo "# 3. idle CPU over 5 s: a remote worker connected to a listening coordinator with no work yet"
cpu() { awk '{print $14 + $15}' "/proc/$1/stat"; }
p=$(port)
"$bin/coordinator" grid --points "$dir/p2000.csv" "${tiny[@]}" --workers 0 \
  --listen "tcp/127.0.0.1:$p" --token idle --study zi$$ --worker-wait 30 -o "$dir/idle.csv" 2>/dev/null &
c=$!
sleep 1
a_c=$(cpu $c); sleep 5; b_c=$(cpu $c)
"$bin/worker" serve --connect "tcp/127.0.0.1:$p" --token wrong --study zi$$ 2>/dev/null &
w=$!
sleep 1
a_w=$(cpu $w); sleep 5; b_w=$(cpu $w)
tck=$(getconf CLK_TCK)
python3 -c "
print(f'  listening coordinator, no worker: {100*($b_c-$a_c)/$tck/5:.2f} % of one core; refused worker waiting: {100*($b_w-$a_w)/$tck/5:.2f} % of one core')"
kill -TERM $w $c 2>/dev/null || true
wait $w $c 2>/dev/null || true
