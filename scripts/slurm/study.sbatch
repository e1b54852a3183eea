#!/usr/bin/env bash
# An adaptive study (or any coordinator command that takes --listen) across the nodes of one
# Slurm allocation: the coordinator runs on the first node and listens over TCP (zenoh);
# `srun` starts one `worker serve --connect` per allocated task (one per core), on every node.
#
# Build first with the network transport:
#   cargo build --release --features stickslip-coordinator/zenoh
# Submit (from the repository):
#   sbatch --nodes=4 --ntasks-per-node=32 scripts/slurm/study.sbatch run \
#          --problem P5 --repeat 5 --out studies/P5-cluster
#   sbatch --nodes=2 --ntasks-per-node=32 scripts/slurm/study.sbatch grid \
#          --vary K1=0.5:1.0 --vary K2=0:0.5 --set Omega=0.6 --n 100000 -o p2-fine.csv
#
# The arguments are the coordinator's (`coordinator run --help`, `coordinator grid --help`).
# A fresh token per job is passed in the environment (STICKSLIP_TOKEN, not on any command
# line); the port is derived from the job id (PORT overrides it). The workers rejoin between
# the coordinator's phases and are stopped (SIGTERM, then SIGKILL after 10 s) when it ends.
# Give the size with --nodes and --ntasks-per-node (or --ntasks): one worker per task. If the job is
# cancelled or times out, resubmit the same command: `run` refuses a started study directory,
# so continue it with `resume DIR` instead; `grid` skips the points its output already has.
#SBATCH --job-name=stickslip-study
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --output=slurm-%j.out
set -euo pipefail
command=${1:?usage: sbatch study.sbatch run|grid|reference|resume [coordinator arguments]}
shift
: "${SLURM_JOB_ID:?submit with sbatch}"
repo=${SLURM_SUBMIT_DIR:-.}
bin=$repo/target/release
# The batch script runs on the allocation's first node: the coordinator's host. It listens on
# every interface of that node (a host name may resolve to a loopback address there); the
# workers connect to the node by name.
host=$(hostname)
port=${PORT:-$((20000 + SLURM_JOB_ID % 20000))}
endpoint="tcp/$host:$port"
study="job${SLURM_JOB_ID}"
STICKSLIP_TOKEN=$(head -c 24 /dev/urandom | od -An -tx1 | tr -d ' \n')
export STICKSLIP_TOKEN

echo "coordinator on $host:$port, ${SLURM_NTASKS:-1} workers, study $study"
"$bin/coordinator" "$command" "$@" --workers 0 --listen "tcp/0.0.0.0:$port" --study "$study" \
    --worker-wait 300 &
coordinator=$!
# One worker per task; they retry the connection until the coordinator listens, and wait
# between the coordinator's phases (studies of --repeat, reference grids, model fits) for as
# long as the job lasts: the end of the job stops them.
srun --kill-on-bad-exit=0 --ntasks="${SLURM_NTASKS:-1}" \
    "$bin/worker" serve --connect "$endpoint" --study "$study" --rejoin \
    --connect-timeout 86400 &
workers=$!
status=0
wait "$coordinator" || status=$?
# The work is done (or failed): the workers are waiting for a next coordinator; srun passes
# SIGTERM on to them and they leave cleanly.
kill -TERM "$workers" 2>/dev/null || true
for _ in $(seq 50); do kill -0 "$workers" 2>/dev/null || break; sleep 0.2; done
kill -KILL "$workers" 2>/dev/null || true
wait "$workers" 2>/dev/null || true
exit "$status"
