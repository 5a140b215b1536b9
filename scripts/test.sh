#!/usr/bin/env bash
# `make test`: set up (venv, system packages incl. Chromium, PostgreSQL), then lint, type-check and
# run the whole suite: node's runner for the pure JS modules, pytest for everything else.
set -euo pipefail
cd "$(dirname "$0")/.."
WANT_BROWSER=1 scripts/bootstrap.sh
scripts/ensure-postgres.sh

echo "== ruff"
.venv/bin/ruff check backend tests benchmarks
echo "== mypy"
.venv/bin/mypy
if [ -d tests/frontend ] && command -v node >/dev/null; then
    echo "== node --test"
    node --test tests/frontend/
fi
echo "== pytest"
.venv/bin/pytest -n "${PYTEST_WORKERS:-2}" --dist loadscope "$@"
