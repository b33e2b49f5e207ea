#!/usr/bin/env bash
# Start an MLflow tracking server: SQLite backend + a local artifact root, artifacts served
# through the server (clients need no access to the folder).
#   bash infra/mlflow-server.sh [--host 127.0.0.1] [--port 5000] [--dir runs/mlflow]
# Attach: t2r run "frog" --tracking-uri http://HOST:PORT   (or MLFLOW_TRACKING_URI=http://HOST:PORT)
# Use --host 0.0.0.0 to reach it from other machines (no authentication: keep it on a private network).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
HOST=127.0.0.1
PORT=5000
DIR="$ROOT/runs/mlflow"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host) HOST="$2"; shift 2 ;;
    --port) PORT="$2"; shift 2 ;;
    --dir) DIR="$2"; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "mlflow-server.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$DIR/artifacts"
DIR="$(cd "$DIR" && pwd)"
echo "MLflow tracking server: http://$HOST:$PORT  (backend sqlite:///$DIR/mlflow.db, artifacts $DIR/artifacts)"
echo "attach with: --tracking-uri http://$HOST:$PORT"
exec "$BIN/mlflow" server --host "$HOST" --port "$PORT" \
  --backend-store-uri "sqlite:///$DIR/mlflow.db" \
  --artifacts-destination "$DIR/artifacts" --serve-artifacts
