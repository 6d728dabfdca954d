#!/usr/bin/env bash
# The whole test suite, from a fresh machine: Python helpers' packages into ./.venv, then
# formatting, lints, and every Rust and Python test.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
export RIGIDSEG_PYTHON="$PWD/.venv/bin/python"

cargo fmt --all -- --check
cargo clippy --all-targets --quiet -- -D warnings
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --quiet 2>&1 | tee "$log"
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s += $1} END {print s + 0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s += $1} END {print s + 0}')
echo "rust: $passed passed, $failed failed"

# Farm engines end to end: openjd run, a single-node Slurm (installed by apt-get when missing), OpenCue via pyoutline.
bash scripts/farm/engines_test.sh

# One closing line for the whole suite: the Rust tests plus the four farm engine runs.
echo "summary: $((passed + 4)) passed, $failed failed"
