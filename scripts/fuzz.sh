#!/usr/bin/env bash
# Longer runs of the in-process mutation fuzzer (tests/fuzz.rs), which CI runs at 2,000 cases per
# parser. Each round uses another FUZZ_SEED, so rounds never repeat cases.
#
#   bash scripts/fuzz.sh [CASES_PER_PARSER] [ROUNDS]     (defaults: 20000, 5)
#
# A failure prints the parser, case number, FUZZ_SEED and the mutation; re-run one case set with
#   FUZZ_SEED=S FUZZ_CASES=N cargo test --release --test fuzz fuzz_<parser>
set -euo pipefail
cd "$(dirname "$0")/.."
cases=${1:-20000}
rounds=${2:-5}
for round in $(seq 1 "$rounds"); do
    echo "fuzz: round $round of $rounds, $cases cases per parser, FUZZ_SEED=$round"
    FUZZ_SEED=$round FUZZ_CASES=$cases cargo test --release --quiet --test fuzz -- --nocapture 2>&1 \
        | grep -E 'fuzz [a-z0-9]+: |panicked|FAILED|test result'
done
