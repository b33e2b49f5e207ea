#!/usr/bin/env bash
# Start a Prefect server (API + UI), its database under PREFECT_HOME (default runs/prefect).
#   bash infra/prefect-server.sh [--host 127.0.0.1] [--port 4200] [--home runs/prefect]
# Attach: export PREFECT_API_URL=http://HOST:PORT/api  (then t2r run / t2r serve / prefect-worker.sh).
# Use --host 0.0.0.0 so that remote Dask/Ray workers can report task runs to it.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
HOST=127.0.0.1
PORT=4200
HOME_DIR="${PREFECT_HOME:-$ROOT/runs/prefect}"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host) HOST="$2"; shift 2 ;;
    --port) PORT="$2"; shift 2 ;;
    --home) HOME_DIR="$2"; shift 2 ;;
    -h|--help) sed -n '2,5p' "$0"; exit 0 ;;
    *) echo "prefect-server.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$HOME_DIR"
export PREFECT_HOME="$HOME_DIR"
export PREFECT_SERVER_ANALYTICS_ENABLED=false
echo "Prefect server: http://$HOST:$PORT  (PREFECT_HOME $HOME_DIR)"
echo "attach with: export PREFECT_API_URL=http://$HOST:$PORT/api"
exec "$BIN/prefect" server start --host "$HOST" --port "$PORT"
