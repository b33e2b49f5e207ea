#!/usr/bin/env bash
# Start a Prefect worker polling a work pool of type "process" (created if missing); it runs the
# flow runs of deployments registered with `t2r serve --pool POOL` (the default `t2r serve`
# serves its deployments itself and needs no worker).
#   bash infra/prefect-worker.sh [--api http://127.0.0.1:4200/api] [--pool t2r-process] [--limit 1] [--run-once]
# (--run-once: take the runs that are due now, run them, exit — for cron jobs and tests)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${T2R_VENV:-$ROOT/.venv}/bin"
API="${PREFECT_API_URL:-http://127.0.0.1:4200/api}"
POOL=t2r-process
LIMIT=1
ONCE=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --api) API="$2"; shift 2 ;;
    --pool) POOL="$2"; shift 2 ;;
    --limit) LIMIT="$2"; shift 2 ;;
    --run-once) ONCE=(--run-once); shift ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "prefect-worker.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
export PREFECT_API_URL="$API"
export PREFECT_SERVER_ANALYTICS_ENABLED=false
cd "$ROOT"  # flow runs import flows.* from the checkout
"$BIN/prefect" work-pool inspect "$POOL" >/dev/null 2>&1 || "$BIN/prefect" work-pool create "$POOL" --type process
echo "Prefect worker on pool $POOL (API $API), at most $LIMIT flow run(s) at once"
echo "register deployments for it with: t2r serve configs/schedules/nightly.yaml --pool $POOL"
exec "$BIN/prefect" worker start --pool "$POOL" --type process --limit "$LIMIT" "${ONCE[@]}"
