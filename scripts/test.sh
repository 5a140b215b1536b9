#!/usr/bin/env bash
# `make test`: set up (venv, system packages incl. Chromium, PostgreSQL), then lint, type-check and
# run the whole suite: eslint and node's runner for the front end, pytest for everything else.
set -euo pipefail
cd "$(dirname "$0")/.."
WANT_BROWSER=1 scripts/bootstrap.sh
scripts/ensure-postgres.sh

echo "== ruff"
.venv/bin/ruff check backend tests benchmarks
echo "== mypy"
.venv/bin/mypy
if [ -d tests/frontend ] && command -v node >/dev/null; then
    echo "== eslint"
    [ -d node_modules ] || npm ci --no-audit --no-fund  # eslint, from package-lock.json
    npx --no-install eslint .  # eslint.config.js; any problem fails the run
    echo "== node --test"
    node --test tests/frontend/
else
    echo "== node is missing: eslint and node --test skipped" >&2
fi
echo "== pytest"
.venv/bin/pytest -n "${PYTEST_WORKERS:-2}" --dist loadscope "$@"
