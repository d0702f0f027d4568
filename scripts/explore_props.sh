#!/usr/bin/env bash
# Draws new cases for the property tests, many more than the test suite's
# fixed few: random farms, seasons, faults and PX4 settings through the twin,
# and random farms through the planner. A failing case is shrunk, saved to
# tests/*.proptest-regressions (commit it: every later run of the suite
# replays it) and printed with the seed that drew it.
#
#   scripts/explore_props.sh [CASES] [SEED]     (defaults: 100, random)
set -euo pipefail
cd "$(dirname "$0")/.."
cases="${1:-100}"
seed="${2:-$(od -An -N8 -tu8 /dev/urandom | tr -d ' ')}"
echo "explore_props: $cases cases a property, PROPTEST_RNG_SEED=$seed"
PROPTEST_CASES="$cases" PROPTEST_RNG_SEED="$seed" \
  cargo test --release -p guard --test twin_props --test planner_props
