#!/usr/bin/env bash
# Start a local Ray head node (GCS on --port, Ray Client server on --client-port, outside Ray's
# worker-port range 10002-19999), in the background
# as Ray does; stop it with: .venv/bin/ray stop
#   bash infra/ray-head.sh [--host 127.0.0.1] [--port 6379] [--client-port 10001] [--num-cpus N] [--num-gpus N]
# Attach: t2r run "frog" --executor ray --address ray://HOST:10001
# More machines join with: ray start --address HOST:6379 (see infra/clusters/ray-cluster.yaml).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
HOST=127.0.0.1
PORT=6379
CLIENT_PORT=10001
EXTRA=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host) HOST="$2"; shift 2 ;;
    --port) PORT="$2"; shift 2 ;;
    --client-port) CLIENT_PORT="$2"; shift 2 ;;
    --num-cpus) EXTRA+=(--num-cpus "$2"); shift 2 ;;
    --num-gpus) EXTRA+=(--num-gpus "$2"); shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "ray-head.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
export RAY_USAGE_STATS_ENABLED=0
# workers import t2r/flows/tasks from this checkout
export PYTHONPATH="$ROOT${PYTHONPATH:+:$PYTHONPATH}"
"$BIN/ray" start --head --node-ip-address "$HOST" --port "$PORT" --ray-client-server-port "$CLIENT_PORT" \
  --include-dashboard false --disable-usage-stats "${EXTRA[@]}"
echo "Ray head: $HOST:$PORT (Ray Client ray://$HOST:$CLIENT_PORT)"
echo "attach with: --executor ray --address ray://$HOST:$CLIENT_PORT"
