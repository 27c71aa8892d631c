#!/usr/bin/env bash
# Quick start, part 1: install what is missing, build the console (the fulcrum binary and the
# dashboard only: the test programs and benchmarks are test.sh's, and built from scratch they
# are most of the build time), and start the lab console on http://127.0.0.1:8080 with its
# SQLite database in ./data/ (Ctrl-C stops it cleanly).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh --target fulcrum --target web
mkdir -p data
exec build/fulcrum serve --host 127.0.0.1 --port 8080 --db ./data/fulcrum.db --web build/web
