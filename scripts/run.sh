#!/usr/bin/env bash
# `make run`: set up, then `pickgrid demo`: the server with the UI, and a simulated robot cell that
# keeps the labelling queue fed with tray scans and carries out the jobs labellers submit.
# SQLite under ./data; the admin token (kept in data/admin-token) is printed.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/bootstrap.sh

export PICKGRID_DATA_DIR="${PICKGRID_DATA_DIR:-$PWD/data}"
exec .venv/bin/pickgrid demo --host "${HOST:-127.0.0.1}" --port "${PORT:-8000}"
