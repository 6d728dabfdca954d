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
# CI builds once, on a disk of unknown size: no incremental state (it only helps rebuilds) and
# no debug info (panics still name file and line). target/ takes 0.27 GB instead of 2.6 GB.
export CARGO_INCREMENTAL=0
export CARGO_PROFILE_DEV_DEBUG=0
# A full disk shows up as a linker bus error; say how much room there was.
df -h . | awk 'NR == 2 {print "disk: " $4 " free in " $6}'

cargo fmt --all -- --check
cargo clippy --all-targets --quiet -- -D warnings
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test --quiet 2>&1 | tee "$log"
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s += $1} END {print s + 0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s += $1} END {print s + 0}')
echo "rust: $passed passed, $failed failed"
df -h . | awk 'NR == 2 {print "disk: " $4 " free after the Rust tests"}'

# Farm engines end to end: openjd run, a single-node Slurm (installed by apt-get when missing), OpenCue via pyoutline.
bash scripts/farm/engines_test.sh

# The viewer in a real browser: Debian's chromium (WebGL through SwiftShader) driven by
# playwright-core from npm (pinned in tests/view/package-lock.json).
if [ ! -x /usr/bin/chromium ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
(cd tests/view && npm ci --no-audit --no-fund --silent)
cargo build --quiet --bin rigidseg
view_log=$(mktemp)
trap 'rm -f "$log" "$view_log"' EXIT
RIGIDSEG="$PWD/target/debug/rigidseg" node tests/view/view.test.mjs 2>&1 | grep -v 'dbus' | tee "$view_log" || true
view_passed=$(grep -Eo '^view: [0-9]+ passed' "$view_log" | grep -Eo '[0-9]+' || echo 0)
view_failed=$(grep -Eo '[0-9]+ failed$' "$view_log" | grep -Eo '[0-9]+' || echo 1)

# One closing line for the whole suite: the Rust tests, the four farm engine runs and the browser checks.
echo "summary: $((passed + 4 + view_passed)) passed, $((failed + view_failed)) failed"
[ "$((failed + view_failed))" -eq 0 ]
