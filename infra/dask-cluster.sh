#!/usr/bin/env bash
# Start a Dask scheduler and N workers on this machine (foreground; Ctrl-C stops them all).
# Each worker is one process with one thread and declares --resources "CPU=C GPU=G", matching
# executor.cpus_per_task / gpus_per_task, so resource-annotated evaluations can be placed.
#   bash infra/dask-cluster.sh [--host 127.0.0.1] [--port 8786] [--workers 2] [--cpus 1] [--gpus 0]
# Attach: t2r run "frog" --executor dask --address tcp://HOST:8786
# Workers on other machines: bash infra/dask-worker.sh tcp://HOST:8786
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
HOST=127.0.0.1
PORT=8786
WORKERS=2
CPUS=1
GPUS=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host) HOST="$2"; shift 2 ;;
    --port) PORT="$2"; shift 2 ;;
    --workers) WORKERS="$2"; shift 2 ;;
    --cpus) CPUS="$2"; shift 2 ;;
    --gpus) GPUS="$2"; shift 2 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "dask-cluster.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
export DASK_CONFIG="${DASK_CONFIG:-$ROOT/infra/clusters/dask.yaml}"
"$BIN/dask" scheduler --host "$HOST" --port "$PORT" --dashboard-address "$HOST:0" &
SCHED=$!
trap 'kill $SCHED 2>/dev/null || true; wait' EXIT INT TERM
bash "$ROOT/infra/dask-worker.sh" "tcp://$HOST:$PORT" --workers "$WORKERS" --cpus "$CPUS" --gpus "$GPUS" &
echo "Dask scheduler: tcp://$HOST:$PORT with $WORKERS worker(s) (CPU=$CPUS GPU=$GPUS each)"
echo "attach with: --executor dask --address tcp://$HOST:$PORT"
wait
