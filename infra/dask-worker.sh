#!/usr/bin/env bash
# Start Dask worker processes that join a scheduler (on this or another machine), each one
# thread, declaring the resources an evaluation asks for (executor.cpus_per_task / gpus_per_task).
#   bash infra/dask-worker.sh tcp://SCHEDULER:8786 [--workers 2] [--cpus 1] [--gpus 0]
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
[[ $# -ge 1 && "$1" != -* ]] || { echo "usage: dask-worker.sh tcp://SCHEDULER:8786 [--workers N] [--cpus C] [--gpus G]" >&2; exit 2; }
ADDR="$1"; shift
WORKERS=2
CPUS=1
GPUS=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --workers) WORKERS="$2"; shift 2 ;;
    --cpus) CPUS="$2"; shift 2 ;;
    --gpus) GPUS="$2"; shift 2 ;;
    *) echo "dask-worker.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
# non-daemonic worker processes: each evaluation runs in a killable child process of its own
export DASK_DISTRIBUTED__WORKER__DAEMON=False
echo "Dask workers: $WORKERS joining $ADDR (resources CPU=$CPUS GPU=$GPUS each)"
exec "$BIN/dask" worker "$ADDR" --nworkers "$WORKERS" --nthreads 1 --resources "CPU=$CPUS GPU=$GPUS"
