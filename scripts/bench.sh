#!/usr/bin/env bash
# One benchmark table for every performance figure the project quotes.
#
#   bash scripts/bench.sh [DATA_DIR]      (default ../shared/data/sumner when it exists)
#
# Builds the release binary, generates what it needs under bench-out/ (Loop-subdivided cats,
# blended PC2 caches, farm partials; several GB, git-ignored) and prints one Markdown table:
# whole-process median time, peak RSS, frames/s and arc updates/s. Env: RUNS (default 5),
# BENCH_ONLY (a regular expression: only the rows whose label it matches, e.g. 'cat|rigid').
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin rigidseg --example bench_tools
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
exec .venv/bin/python scripts/bench_table.py ${1:+--data "$1"} --runs "${RUNS:-5}"
