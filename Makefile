# The two commands a new user needs. Both set everything up first (scripts/bootstrap.sh).
.PHONY: run test bench

run:  ## server + UI + a simulated robot cell with demo scans, SQLite under ./data
	scripts/run.sh

test:  ## the whole test suite on SQLite and PostgreSQL, browser tests in headless Chromium
	scripts/test.sh

bench:  ## grid and orientation benchmarks against the thesis methods
	.venv/bin/python benchmarks/grid.py
	.venv/bin/python benchmarks/orient.py
