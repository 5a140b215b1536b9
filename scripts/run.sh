#!/usr/bin/env bash
# `make run`: set up, then run the server with the UI, and a simulated robot cell that uploads demo
# scans and carries out the jobs labellers submit. SQLite under ./data; the admin token is printed.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/bootstrap.sh

export PICKGRID_DATA_DIR="${PICKGRID_DATA_DIR:-$PWD/data}"
HOST="${HOST:-127.0.0.1}"
PORT="${PORT:-8000}"
URL="http://$HOST:$PORT"
mkdir -p "$PICKGRID_DATA_DIR"

if [ -z "${PICKGRID_ADMIN_TOKEN:-}" ]; then
    [ -s "$PICKGRID_DATA_DIR/admin-token" ] || .venv/bin/python -c "import secrets; print('pg_admin_' + secrets.token_urlsafe(18))" > "$PICKGRID_DATA_DIR/admin-token"
    PICKGRID_ADMIN_TOKEN="$(cat "$PICKGRID_DATA_DIR/admin-token")"
fi
export PICKGRID_ADMIN_TOKEN

pids=()
cleanup() { for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done; wait || true; }
trap cleanup EXIT INT TERM

.venv/bin/pickgrid serve --host "$HOST" --port "$PORT" &
pids+=($!)
for _ in $(seq 1 120); do
    curl -fs "$URL/api/health" >/dev/null 2>&1 && break
    sleep 0.5
done

if [ ! -s "$PICKGRID_DATA_DIR/robot-token" ]; then
    curl -fs -X POST "$URL/api/tokens" -H "Authorization: Bearer $PICKGRID_ADMIN_TOKEN" \
        -H 'Content-Type: application/json' -d "{\"name\": \"sim-robot-$(date +%s)\", \"role\": \"robot\"}" \
        | .venv/bin/python -c "import json, sys; print(json.load(sys.stdin)['token'])" > "$PICKGRID_DATA_DIR/robot-token"
fi

.venv/bin/pickgrid worker --server "$URL" --token "$(cat "$PICKGRID_DATA_DIR/robot-token")" \
    --robot sim --camera sim --name sim-cell-1 --cell demo-cell --demo-scans 3 &
pids+=($!)

cat <<MSG

  pickgrid is running.
    UI:           $URL/?token=$PICKGRID_ADMIN_TOKEN
    admin token:  $PICKGRID_ADMIN_TOKEN
    API docs:     $URL/docs
  A simulated robot cell (sim-cell-1) uploads demo scans and runs the jobs you submit. Ctrl-C stops all.

MSG
wait -n "${pids[@]}"
